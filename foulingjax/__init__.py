"""foulingjax: differentiable simulation of particulate fouling in JAX.

The top level holds the names most scripts start from; every capability is a
subpackage, imported on first access (``fj.transport``, ``fj.dem``, ``fj.column``,
``fj.calibrate``, ``fj.scenes``, ``fj.simulation``, ...):

>>> import foulingjax as fj
>>> p = fj.DLVOParams(radius=0.4e-6, hamaker=1e-20, zeta_particle=-0.03,
...                   zeta_surface=-0.02, ionic_strength=10.0)
>>> b = fj.find_barrier(p, fj.DLVOModel())
"""

import importlib

__version__ = "0.1.0"

from . import constants, interactions, roughness  # noqa: F401
from .citations import citation
from .constants import (BOLTZMANN, ROOM_TEMPERATURE, WATER_PERMITTIVITY, debye_length, debye_length_salt,
                        reduced_potential, to_kT)
from .errors import StabilityError
from .interactions import (Barrier, DLVOModel, DLVOParams, dlvo_components, dlvo_energy, find_barrier)
from .roughness import Roughness, barrier_statistics, expected_over_roughness, sample_barriers

_SUBPACKAGES = ("adhesion", "bench", "calibrate", "cli", "column", "declare", "deposition", "dem", "io",
                "resuspension", "scenes", "simulation", "transport")

__all__ = [
    "__version__", "citation",
    # constants and conversions
    "BOLTZMANN", "ROOM_TEMPERATURE", "WATER_PERMITTIVITY", "debye_length", "debye_length_salt",
    "reduced_potential", "to_kT",
    # DLVO interactions and barriers
    "DLVOParams", "DLVOModel", "dlvo_energy", "dlvo_components", "Barrier", "find_barrier",
    # rough surfaces
    "Roughness", "sample_barriers", "barrier_statistics", "expected_over_roughness",
    "StabilityError",
    # subpackages
    "constants", "interactions", "roughness", *_SUBPACKAGES,
]


def __getattr__(name):
    """Import a subpackage on first access (``fj.dem``, ``fj.transport``, ...)."""
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'foulingjax' has no attribute {name!r}")
