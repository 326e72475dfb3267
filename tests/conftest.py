"""Strict test configuration (diffrax style): float64, no implicit rank promotion.

A persistent JAX compilation cache under .pytest_cache/ is shared by the two xdist
workers and by the processes they start (CLI runs, notebook kernels, which inherit the
environment), so a computation compiled in one of them is loaded, not recompiled, in the
others (compilations of 1 s or more). It starts empty in a clean checkout; the cache key covers the program, the
options, the jax/jaxlib versions and the backend, so a hit is the same executable.
"""

import os
from pathlib import Path

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax-compilation-cache"))
# only compilations of a second or more are written: writing every small one (the
# eager primitives, the short jits) cost more than it saved (tests/test_dlvo.py and
# test_edl.py cold: 64-73 s with a 1 s floor against 71-83 s with none, on a 2-core CPU)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")

import jax  # noqa: E402
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

# dtype-dependent tolerances (jax-md style)
TOL = {"float32": 2e-5, "float64": 1e-10}


@pytest.fixture
def smooth_params():
    from foulingjax import DLVOParams

    # 0.4 um radius particle, A = 1e-20 J, -30/-20 mV, 10 mM 1:1 electrolyte
    return DLVOParams(radius=0.4e-6, hamaker=1e-20, zeta_particle=-0.030,
                      zeta_surface=-0.020, ionic_strength=10.0)
