"""Invalid physical input never gives a plausible answer: outside jit the DLVO entry
points raise a ValueError naming the parameter, its range and the value; inside jit the
outputs are NaN (never barrier = 0 with attachment efficiency 1)."""

import math

import jax
import numpy as np
import pytest

import foulingjax as fj
from foulingjax.deposition import attachment_efficiency_smooth

P = fj.DLVOParams(radius=0.4e-6, hamaker=1e-20, zeta_particle=-0.03, zeta_surface=-0.02, ionic_strength=10.0)
M = fj.DLVOModel()

BAD = [("ionic_strength", math.nan), ("ionic_strength", 0.0), ("ionic_strength", -10.0),
       ("ionic_strength", math.inf), ("temperature", 0.0), ("temperature", -300.0), ("permittivity", 0.0),
       ("radius", math.nan), ("radius", 0.0), ("radius", -1e-7), ("hamaker", math.nan),
       ("zeta_particle", math.inf), ("zeta_surface", -30.0)]


@pytest.mark.parametrize("name,value", BAD)
def test_find_barrier_refuses_invalid_parameters(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be in .*got {value!r}"):
        fj.find_barrier(P._replace(**{name: value}), M)
    with pytest.raises(ValueError, match=name):
        fj.dlvo_energy(1e-9, P._replace(**{name: value}), M)


def test_inside_jit_invalid_parameters_give_nan_not_a_default():
    f = jax.jit(lambda p: fj.find_barrier(p, M))
    alpha = jax.jit(attachment_efficiency_smooth)
    for name, value in BAD[:6]:
        b = f(P._replace(**{name: value}))
        assert math.isnan(float(b.barrier)) and math.isnan(float(b.secondary_min)) and not bool(b.has_barrier)
        assert math.isnan(float(alpha(P._replace(**{name: value}))))
    # valid input is untouched: a 24-kT-scale barrier, alpha far below 1
    b = f(P)
    assert 50 < float(b.barrier) / float(P.kT) < 500 and float(alpha(P)) < 1e-10


def test_grid_arguments_are_checked():
    for pts in (1, 2):
        with pytest.raises(ValueError, match="points"):
            fj.find_barrier(P, M, points=pts)
    with pytest.raises(ValueError, match="h_max"):
        fj.find_barrier(P, M, h_max=float("nan"))


def test_gradients_still_flow_through_the_guard():
    g = jax.grad(lambda p: fj.find_barrier(p, M).barrier)(P)
    assert np.isfinite(float(g.ionic_strength)) and float(g.ionic_strength) < 0  # salt lowers the barrier
