"""Transport step: Langevin dynamics of the particles."""

from .langevin import *  # noqa: F401,F403
from .brownian import *  # noqa: F401,F403
from . import flows  # noqa: F401
from . import turbulence  # noqa: F401
