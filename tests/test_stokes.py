"""The Stokes (FCM) resistance solver of foulingjax.dem.stokes against analytic limits:
plane Poiseuille flow, the Stokes drag of an isolated sphere, the momentum balance,
Lorentz reciprocity of the mobility, and the minimum-dissipation bound."""

import math

import numpy as np
import pytest

from foulingjax.dem.stokes import StokesChannel
from foulingjax.scenes.pore_clogging import PoreScene, stokes_pore


def _slit_gradient(n, Y, w=8.0, X=16.0, Z=2.0):
    hy = w / n
    S = StokesChannel((int(n * X / w), int(round(Y / hy)), 4), (X, Y, Z), lambda x, y: np.abs(y - Y / 2) > w / 2)
    u, v, ww, p = S.solve(inlet_velocity=1.0)
    nx = S.shape[0]
    i0, i1 = nx // 2, 3 * nx // 4
    fm = S.fluid_cell[i0]
    return -(p[i1][fm].mean() - p[i0][fm].mean()) / ((i1 - i0) * S.h[0]), S, u


@pytest.mark.parametrize("Y", [12.0, 12.3])  # walls on cell faces, and between them
def test_plane_poiseuille_pressure_gradient_converges_at_second_order(Y):
    """Fully developed flow between plates w apart, flow rate U Y per unit depth:
    dp/dx = 12 mu Q / w^3. The wall-distance friction puts the wall where it is."""
    w = 8.0
    exact = 12.0 * Y / w**3
    g12, _, _ = _slit_gradient(12, Y)
    g24, S, u = _slit_gradient(24, Y)
    e12, e24 = abs(g12 / exact - 1), abs(g24 / exact - 1)
    assert e24 < 7e-3
    assert e12 / e24 > 2.5  # ~4 for second order; 2 would be first order
    # mass: the flux through every x-face is the inlet's (to the round-off of the
    # unpivoted factorisation with the 1e4 penalty: ~3e-6)
    flux = u.sum((1, 2)) * S.h[1] * S.h[2]
    np.testing.assert_allclose(flux, Y * 2.0, rtol=2e-5)


def test_fcm_sphere_drag_tends_to_stokes_and_balances_the_pressure_drop():
    """A fixed FCM sphere (sigma = a / sqrt(pi)) in the plug flow of a channel periodic in
    y and z with period L: its drag is 6 pi mu a U times a lattice correction
    1 + b a/L + c (a/L)^2, which must extrapolate to 1 for L -> infinity; and with no
    walls the pressure drop times the cross-section is exactly the particle's force."""
    drag = {}
    for L in (8.0, 12.0, 16.0):
        X = 3 * L
        S = StokesChannel((int(X / 0.5), int(L / 0.5), int(L / 0.5)), (X, L, L))
        F, p, _, its = S.resistance(np.array([[X / 2 + 0.1, L / 2 + 0.13, L / 2 - 0.07]]), 1.0)
        drag[L] = -F[0, 0] / (6.0 * math.pi)
        assert S.pressure_drop(p) * L * L == pytest.approx(-F[0, 0], rel=1e-3)
        assert abs(F[0, 1]) + abs(F[0, 2]) < 1e-3 * abs(F[0, 0])
    A = np.array([[1.0, 1.0 / L, 1.0 / L**2] for L in drag])
    limit = np.linalg.solve(A, np.array(list(drag.values())))[0]
    assert limit == pytest.approx(1.0, abs=0.03)
    assert drag[8.0] > drag[12.0] > drag[16.0] > 1.0  # periodic images add drag


def test_mobility_is_reciprocal_and_deposit_resistance_only_grows():
    """Lorentz reciprocity: the FCM velocity of particle i due to a force on j equals
    that of j due to i (the discrete operator is symmetric); and by the minimum
    dissipation theorem, holding more particles fixed at a fixed flow rate can only
    raise the pressure drop, most where the flow is fastest (in the pore)."""
    s = PoreScene()
    S = stokes_pore(s, cell=1.0)
    pts = np.array([[15.0, 11.0, 4.0], [19.0, 16.9, 6.5]])
    J = S.fcm_operator(pts, 1.0)
    vol = float(np.prod(S.h))
    M = np.zeros((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        sol = S.solve(S._field(J.T @ e / vol), inlet_velocity=0.0)
        M[:, k] = J @ np.concatenate([c.ravel() for c in sol[:3]])
    np.testing.assert_allclose(M, M.T, atol=1e-6 * np.abs(M).max())
    assert np.all(np.linalg.eigvalsh(0.5 * (M + M.T)) > 0)
    up = np.array([[8.0, 12.48, 5.0]])
    pore = np.array([[24.0, 12.48, 5.0]])
    k_up = S.permeability_ratio(up, 1.0)
    k_pore = S.permeability_ratio(pore, 1.0)
    k_both = S.permeability_ratio(np.concatenate([up, pore]), 1.0)
    assert k_both < min(k_up, k_pore) < max(k_up, k_pore) < 1.0
    assert (1 / k_pore - 1) > 5 * (1 / k_up - 1)


def test_stokes_grid_is_validated():
    with pytest.raises(ValueError, match="stokes_grid"):
        PoreScene(stokes_grid=0.1).validate()
