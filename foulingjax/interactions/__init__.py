"""Interaction kernels: van der Waals, double layer, short-range repulsion, DLVO
totals and barriers, contact laws. Every public kernel is re-exported here."""

from . import contact, dlvo, edl, shortrange, vdw
from .contact import *  # noqa: F401,F403
from .dlvo import *  # noqa: F401,F403
from .edl import *  # noqa: F401,F403
from .shortrange import *  # noqa: F401,F403
from .vdw import *  # noqa: F401,F403

__all__ = ["vdw", "edl", "shortrange", "dlvo", "contact",
           *vdw.__all__, *edl.__all__, *shortrange.__all__, *dlvo.__all__, *contact.__all__]
