"""Perfect-sink deposition by Brownian dynamics against the analytic transport limits
: Leveque in a parallel-plate chamber, Levich-Happel in a packed bed."""

import math

import jax
import numpy as np
import pytest

from foulingjax.constants import BOLTZMANN
from foulingjax.deposition import happel_parameter
from foulingjax.transport.sink import happel_sink_bd, leveque_mean_flux, levich_happel_eta, shear_sink_bd


def test_perfect_sink_flux_in_shear_matches_leveque():
    # 0.8 um polystyrene (D = kT / 6 pi mu a), wall shear 15 1/s, first mm of the chamber
    D = BOLTZMANN * 298.15 / (6 * math.pi * 8.9e-4 * 0.4e-6)
    G, L = 15.0, 1e-3
    r = shear_sink_bd(jax.random.PRNGKey(0), 20000, D, G, L)
    assert r.in_flight == 0
    ratio = r.value / leveque_mean_flux(D, 1.0, G, L)
    # a wrong Gamma(4/3) (12 %), a 6 for the 9 (14 %) or a local-for-mean flux (50 %) fails
    assert abs(ratio - 1.0) < 3.0 * r.value_se / r.value + 0.01, (ratio, r.value_se / r.value)
    # local flux ~ x^(-1/3): the first half of the wall takes (1/2)^(2/3) = 0.63 of the deposit
    xc = r.position[r.captured]
    share, se = np.mean(xc < 0.5 * L), math.sqrt(0.63 * 0.37 / xc.size)
    assert abs(share - 0.5 ** (2 / 3)) < 3 * se, (share, se)


def test_single_collector_efficiency_matches_levich_happel_asymptote():
    # 1 um latex, 510 um glass beads, porosity 0.375, 4 m/day pore velocity (Pe = 1.8e4):
    # diffusion only (no interception, no gravity) -> eta_D = 4.04 A_s^(1/3) Pe^(-2/3)
    ap, ac, f = 0.5e-6, 2.55e-4, 0.375
    U = f * 4.0 / 86400
    D = BOLTZMANN * 298.15 / (6 * math.pi * 8.9e-4 * ap)
    delta = ac * (float(happel_parameter(f)) * U * 2 * ac / D) ** (-1 / 3)
    r = happel_sink_bd(jax.random.PRNGKey(3), 40000, ap, ac, f, U, interception=False,
                       dt=(0.15 * delta) ** 2 / (2 * D), chunk=200)
    assert r.in_flight == 0
    ratio = r.value / levich_happel_eta(ap, ac, f, U)
    # boundary-layer asymptote, finite-Pe correction of a few per cent; a Pe built on
    # the collector radius instead of the diameter would give 1.59, a missing A_s^(1/3) 3.6
    assert 0.85 < ratio < 1.05, (ratio, r.value_se / r.value)
    # captures on the upstream side dominate (the layer is thinnest at the front)
    assert np.mean(r.position[r.captured] > math.pi / 2) > 0.5


def test_sink_steps_that_do_not_resolve_the_layer_are_refused():
    D = 5e-13
    with pytest.raises(ValueError, match="dt must resolve the diffusion layer"):
        shear_sink_bd(jax.random.PRNGKey(0), 10, D, 15.0, 1e-3, dt=100.0)
    with pytest.raises(ValueError, match="dt must resolve the diffusion layer"):
        happel_sink_bd(jax.random.PRNGKey(0), 10, 0.5e-6, 2.55e-4, 0.375, 1.7e-5, dt=50.0)
    with pytest.raises(ValueError, match="porosity must be in"):
        happel_sink_bd(jax.random.PRNGKey(0), 10, 0.5e-6, 2.55e-4, 1.2, 1.7e-5)


@pytest.mark.parametrize("kappa", [0.3, 3.0])
def test_robin_wall_uptake_matches_the_half_line_solution(kappa):
    # D c_y = kappa c at the wall, uniform c0 on a half-line: the uptake by time t is
    # (D/kappa)[exp(b^2) erfc(b) - 1 + 2b/sqrt(pi)], b = kappa sqrt(t/D). Dropping the
    # sqrt(pi) of the reaction probability lowers the uptake by 38 % (kappa 0.3) and
    # 17 % (kappa 3), 14 and 12 standard errors; at dt = 1e-3 the first-order bias is
    # +2 to +4 %, at the 2.5e-4 used here within the statistics.
    from foulingjax.transport.sink import half_line_robin_bd, half_line_robin_uptake

    q, se = half_line_robin_bd(jax.random.PRNGKey(1), 40000, 1.0, 1.0, 2.5e-4, kappa=kappa)
    ex = half_line_robin_uptake(kappa, 1.0, 1.0)
    assert abs(q - ex) < 3 * se + 0.005 * ex, (q, ex, se)
    # limits of the analytic form: perfect sink 2 sqrt(D t / pi), slow reaction kappa t
    assert half_line_robin_uptake(1e6, 1.0, 1.0) == pytest.approx(2 / math.sqrt(math.pi), rel=1e-5)
    assert half_line_robin_uptake(1e-3, 1.0, 1.0) == pytest.approx(1e-3, rel=2e-3)


def test_energy_balance_wall_per_arrival_equals_its_expectation_and_is_bounded():
    # 0.8 um polystyrene in the chamber of the Leveque test, the wall reacting by the
    # energy balance: each arrival draws its local barrier from a pool (8-11 kT, the 0/1
    # event against the local realisation) or every arrival uses the pool-mean rate (the
    # expected-probability form). Same flux within statistics; the flux is below both the
    # transport limit (Leveque) and the reaction limit kappa c0.
    from foulingjax.transport.sink import energy_balance_kappa

    D = BOLTZMANN * 298.15 / (6 * math.pi * 8.9e-4 * 0.4e-6)
    G, L = 15.0, 1e-3
    m = 1050.0 * 4.0 / 3.0 * math.pi * 0.4e-6**3
    pool = np.linspace(8.0, 11.0, 64)
    # kappa = exp(-E_b) sqrt(kT / 2 pi m): check the thermal speed by hand
    vth = math.sqrt(BOLTZMANN * 298.15 / (2 * math.pi * m))
    assert float(energy_balance_kappa(0.0, m)) == pytest.approx(vth, rel=1e-12)
    assert float(energy_balance_kappa(10.0, m)) == pytest.approx(vth * math.exp(-10.0), rel=1e-12)
    kap = float(np.mean(np.asarray(energy_balance_kappa(pool, m))))
    a = shear_sink_bd(jax.random.PRNGKey(0), 20000, D, G, L, barriers_kT=pool, mass=m)
    b = shear_sink_bd(jax.random.PRNGKey(0), 20000, D, G, L, kappa=kap)
    assert a.in_flight == 0 and b.in_flight == 0
    assert abs(a.value - b.value) < 3 * math.hypot(a.value_se, b.value_se), (a.value, b.value)
    lev = leveque_mean_flux(D, 1.0, G, L)
    for r in (a, b):
        assert r.value < min(lev, kap) - 3 * r.value_se
        # resistances in series bracket it from below within a factor 1.5 (mixed regime, Da ~ 2)
        assert r.value > 1.0 / (1.0 / lev + 1.0 / kap) / 1.5
    # a barrier-free wall reacts at the thermal speed: far beyond what a BD step can resolve
    with pytest.raises(ValueError, match="dt too large for the reaction"):
        shear_sink_bd(jax.random.PRNGKey(0), 10, D, G, L, barriers_kT=[0.0], mass=m)
    with pytest.raises(ValueError, match="needs the particle mass"):
        shear_sink_bd(jax.random.PRNGKey(0), 10, D, G, L, barriers_kT=[10.0])


def test_energy_balance_grain_in_the_happel_cell():
    # the same energy-balance wall on a collector grain (1 um latex, 510 um glass beads,
    # 4 m/day, diffusion only): per-arrival local barriers and the pool-mean rate give
    # the same efficiency; it lies below the perfect sink (transport limit) and below
    # the reaction limit eta_RL = 4 kappa / U (c = c0 all over the grain)
    from foulingjax.transport.sink import energy_balance_kappa

    ap, ac, f = 0.5e-6, 2.55e-4, 0.375
    U = f * 4.0 / 86400
    D = BOLTZMANN * 298.15 / (6 * math.pi * 8.9e-4 * ap)
    delta = ac * (float(happel_parameter(f)) * U * 2 * ac / D) ** (-1 / 3)
    m = 1055.0 * 4.0 / 3.0 * math.pi * ap**3
    pool = np.linspace(9.0, 10.5, 32)  # eta_RL ~ the perfect sink: the mixed regime
    kap = float(np.mean(np.asarray(energy_balance_kappa(pool, m))))
    kw = dict(interception=False, dt=(0.15 * delta) ** 2 / (2 * D), chunk=200)
    perfect = happel_sink_bd(jax.random.PRNGKey(3), 20000, ap, ac, f, U, **kw)
    a = happel_sink_bd(jax.random.PRNGKey(3), 20000, ap, ac, f, U, barriers_kT=pool, mass=m, **kw)
    b = happel_sink_bd(jax.random.PRNGKey(3), 20000, ap, ac, f, U, kappa=kap, **kw)
    assert a.in_flight == 0 and b.in_flight == 0
    assert abs(a.value - b.value) < 3 * math.hypot(a.value_se, b.value_se), (a.value, b.value)
    for r in (a, b):
        assert r.value < min(perfect.value, 4 * kap / U) - 2 * r.value_se, (r.value, perfect.value, 4 * kap / U)
        assert r.value > 0.2 * min(perfect.value, 4 * kap / U)
