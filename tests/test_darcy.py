"""Mesh-scale Darcy fluid: exact series/parallel limits, the Barros (MSc thesis)
sphere pack against Kozeny-Carman, CIC deposition, gradients through the CG solve."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.dem import darcy


def test_uniform_medium_recovers_darcy_law():
    g = darcy.DarcyGrid((8, 5, 4), (2.0, 1.0, 1.0))
    r = darcy.darcy_solve(jnp.full(g.shape, 3.0), g, viscosity=2.0, dp=5.0)
    assert float(r.permeability) == pytest.approx(3.0, rel=1e-10)
    # u = k dp / (mu L) everywhere, along the flow axis only
    np.testing.assert_allclose(np.asarray(r.velocity[..., 0]), 3.0 * 5.0 / (2.0 * 2.0), rtol=1e-9)
    np.testing.assert_allclose(np.asarray(r.velocity[..., 1:]), 0.0, atol=1e-9)


def test_layers_in_series_and_in_parallel():
    g = darcy.DarcyGrid((6, 4, 4), (1.0, 1.0, 1.0))
    ks = jnp.array([1.0, 4.0, 0.5, 2.0, 8.0, 1.0])
    series = jnp.broadcast_to(ks[:, None, None], g.shape)
    k_ser = float(darcy.darcy_solve(series, g).permeability)
    assert k_ser == pytest.approx(1.0 / float(jnp.mean(1.0 / ks)), rel=1e-8)  # harmonic mean
    kp = jnp.array([1.0, 4.0, 0.5, 2.0])
    par = jnp.broadcast_to(kp[None, :, None], g.shape)
    k_par = float(darcy.darcy_solve(par, g).permeability)
    assert k_par == pytest.approx(float(jnp.mean(kp)), rel=1e-8)  # arithmetic mean


def test_barros_pack_reproduces_kozeny_carman_at_grain_resolution():
    cs, L = darcy.fcc_pack_barros()
    d = 0.01
    eps_exact = 1 - 27 * np.pi / 6 * d**3 / np.prod(L)
    assert eps_exact == pytest.approx(0.539, abs=1e-3)  # Barros (MSc thesis) sec 4.1
    g = darcy.DarcyGrid((3, 3, 3), L)
    phi = darcy.sphere_solid_fraction(cs, d / 2, g, sub=16)
    kc = darcy.kozeny_carman(eps_exact, d)
    perm = darcy.cell_permeability(jnp.asarray(phi), d, k_open=1e3 * kc)
    k = float(darcy.darcy_solve(perm, g).permeability)
    # one cell per grain: the Darcy solve returns Kozeny-Carman of the pack's porosity,
    # up to the cell-porosity sampling error and the k_open series term (0.1 %)
    assert k / kc == pytest.approx(1.0, abs=0.03)
    # the paper's pore-resolved CFD value (sec 5.1.2) is ~3.6x below Kozeny-Carman
    assert 1.12e-7 / kc == pytest.approx(0.274, abs=0.005)


def test_cic_conserves_particle_volume():
    g = darcy.DarcyGrid((5, 4, 3), (5.0, 4.0, 3.0))
    rng = np.random.default_rng(0)
    pos = jnp.asarray(rng.uniform([0.6, 0, 0], [4.4, 4, 3], (50, 3)))
    vol = jnp.asarray(rng.uniform(0.01, 0.05, 50))
    phi = darcy.solid_fraction_cic(pos, vol, g)
    assert float(jnp.sum(phi)) * 1.0 == pytest.approx(float(jnp.sum(vol)), rel=1e-12)


def test_ball_spreading_conserves_volume_and_makes_a_particle_resist_alike_anywhere_on_the_grid():
    """A particle of radius a = h on cells of h: CIC from its centre puts it whole into one
    cell at a cell centre (fraction clipped at 1) and into eight at a corner, so the extra
    resistance it gives a uniform Darcy medium changes several-fold with its position;
    spread over its ball (``radii``) it is the same to a few per cent, of the order of
    Maxwell's dilute impermeable sphere, k0/k - 1 = 1.5 V_p / V, for the ball's reach
    (the spread particle blocks out to ~1.4 a: 2-4x V_p); its volume is conserved,
    and its gradient in position matches central differences."""
    pts = darcy.ball_points()
    assert pts.shape == (32, 3) and np.all(np.sum(pts**2, 1) <= 1.0)
    assert np.allclose(pts.mean(0), 0.0) and np.allclose((pts**2).mean(0), 0.1875)  # ball: 0.2
    L = (24.0, 16.0, 16.0)
    g = darcy.DarcyGrid((24, 16, 16), L, periodic=(False, True, True))
    vol = 4.0 / 3.0 * np.pi

    def extra(p, radii):
        p = jnp.asarray(p, jnp.float64)[None, :]
        phi = darcy.solid_fraction_cic(p, jnp.asarray([vol]), g, radii=radii)
        perm = darcy.cell_permeability(jnp.clip(phi, 0, 1), 2.0, 1.0)
        return darcy.darcy_solve(perm, g, tol=1e-13).flow_rate

    q0 = float(darcy.darcy_solve(jnp.ones(g.shape), g, tol=1e-13).flow_rate)
    maxwell = 1.5 * vol / np.prod(L)
    spots = [(12.5, 8.5, 8.5), (12.75, 8.75, 8.75), (13.0, 9.0, 9.0)]  # cell centre .. corner
    point = np.array([q0 / float(extra(p, None)) - 1.0 for p in spots]) / maxwell
    ball = np.array([q0 / float(extra(p, jnp.ones(1))) - 1.0 for p in spots]) / maxwell
    assert point.max() / point.min() > 4.0
    assert ball.max() / ball.min() < 1.15
    assert np.all((ball > 2.0) & (ball < 4.0))
    for p in spots:  # no cell overfilled (nothing lost to the clip at 1), volume kept
        phi = darcy.solid_fraction_cic(jnp.asarray([p]), jnp.asarray([vol]), g, radii=jnp.ones(1))
        assert float(jnp.sum(phi)) == pytest.approx(vol, rel=1e-12) and float(phi.max()) < 1.0
    assert float(darcy.solid_fraction_cic(jnp.asarray([spots[0]]), jnp.asarray([vol]), g).max()) > 4.0

    def q_of(x):
        return extra(jnp.asarray([x, 8.6, 8.3]), jnp.ones(1))

    x0, hx = 12.3, 1e-5
    assert float(jax.grad(q_of)(x0)) == pytest.approx(float((q_of(x0 + hx) - q_of(x0 - hx)) / (2 * hx)),
                                                      rel=1e-4, abs=1e-10)


def test_permeability_gradient_through_the_solve_matches_finite_differences():
    g = darcy.DarcyGrid((6, 4, 4), (6.0, 4.0, 4.0))
    rng = np.random.default_rng(2)
    pos = jnp.asarray(rng.uniform([1.0, 0, 0], [5.0, 4, 4], (20, 3)))

    def k_of(radius, shift):
        vol = 4.0 / 3.0 * jnp.pi * radius**3 * jnp.ones(20)
        phi = darcy.solid_fraction_cic(pos + jnp.array([shift, 0.0, 0.0])[None, :], vol, g)
        perm = darcy.cell_permeability(phi, 2 * radius, k_open=1.0)
        return darcy.darcy_solve(perm, g, tol=1e-13).permeability

    r0, s0 = 0.45, 0.1
    gr, gs = jax.grad(k_of, argnums=(0, 1))(r0, s0)
    h = 1e-5
    fr = (k_of(r0 + h, s0) - k_of(r0 - h, s0)) / (2 * h)
    fs = (k_of(r0, s0 + h) - k_of(r0, s0 - h)) / (2 * h)
    assert float(gr) == pytest.approx(float(fr), rel=1e-5)
    assert float(gs) == pytest.approx(float(fs), rel=1e-4, abs=1e-9)
    assert float(gr) < 0  # more deposit volume, less permeable
    # finite at the edges: no deposit at all, and a cell filled to the floor
    g0 = jax.grad(k_of)(1e-4, s0)
    g1 = jax.grad(k_of)(1.2, s0)
    assert np.isfinite(float(g0)) and np.isfinite(float(g1))


def test_body_force_drives_darcy_flow_and_superposes_with_the_pressure_drop():
    """u = (k/mu)(f - grad p): a uniform force along the flow axis drives k f / mu with
    no pressure drop, one along a periodic side axis drives k f_y / mu there too; the
    flow rate adds to the pressure-driven one (linearity)."""
    g = darcy.DarcyGrid((6, 5, 4), (3.0, 2.0, 1.0), axis=0, periodic=(False, True, False))
    k, mu = jnp.full(g.shape, 0.7), 2.0
    f = jnp.zeros(g.shape + (3,)).at[..., 0].set(3.0).at[..., 1].set(1.5)
    r = darcy.darcy_solve(k, g, viscosity=mu, dp=0.0, body_force=f, tol=1e-12)
    np.testing.assert_allclose(np.asarray(r.velocity[..., 0]), 0.7 * 3.0 / mu, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(r.velocity[..., 1]), 0.7 * 1.5 / mu, rtol=1e-9)
    np.testing.assert_allclose(np.asarray(r.velocity[..., 2]), 0.0, atol=1e-9)
    assert float(r.flow_rate) == pytest.approx(0.7 * 3.0 / mu * 2.0 * 1.0, rel=1e-9)
    both = darcy.darcy_solve(k, g, viscosity=mu, dp=1.5, body_force=f, tol=1e-12)
    alone = darcy.darcy_solve(k, g, viscosity=mu, dp=1.5, tol=1e-12)
    assert float(both.flow_rate) == pytest.approx(float(alone.flow_rate + r.flow_rate), rel=1e-9)


def test_suspension_flow_momentum_balance():
    """Two-way momentum coupling: particles that move with the fluid leave the flow and
    the pressure drop as they are; particles held in place (one per cell, at the cell
    centres so that CIC is exact) resist it so that the pressure drop grows to
    Q L / A (mu/k + c/eps), c = gamma / V_cell: the pressure force on the fluid
    balances its Darcy resistance plus the drag of the held particles."""
    g = darcy.DarcyGrid((6, 4, 4), (3.0, 2.0, 2.0), axis=0, periodic=(False, True, True))
    h = np.asarray(g.spacing)
    cc = np.stack(np.meshgrid(*[(np.arange(m) + 0.5) * hh for m, hh in zip(g.shape, h)], indexing="ij"), -1)
    pos = jnp.asarray(cc.reshape(-1, 3))
    n = pos.shape[0]
    k, mu, eps, gam, Q = 0.8, 1.5, 0.7, 2.0, 3.0
    perm = jnp.full(g.shape, k)
    por = jnp.full(g.shape, eps)
    A, L = 4.0, 3.0
    ones = jnp.ones(n)
    # clean flow: interstitial u/eps = Q / (A eps)
    u0, cond0, dp0 = darcy.suspension_flow(perm, por, g, pos, gam * ones, jnp.zeros((n, 3)), 0.0 * ones, Q,
                                           viscosity=mu, tol=1e-12)
    assert float(dp0) == pytest.approx(Q * L * mu / (A * k), rel=1e-9)
    v = jnp.zeros((n, 3)).at[:, 0].set(Q / (A * eps))
    u1, cond1, dp1 = darcy.suspension_flow(perm, por, g, pos, gam * ones, v, ones, Q, viscosity=mu, tol=1e-12)
    assert float(dp1) == pytest.approx(float(dp0), rel=1e-9)
    np.testing.assert_allclose(np.asarray(u1), np.asarray(u0), atol=1e-9)
    u2, cond2, dp2 = darcy.suspension_flow(perm, por, g, pos, gam * ones, jnp.zeros((n, 3)), ones, Q,
                                           viscosity=mu, tol=1e-12)
    c = gam / float(np.prod(h))
    assert float(dp2) == pytest.approx(Q * L / A * (mu / k + c / eps), rel=1e-9)
    assert float(cond2 / cond0) == pytest.approx(float(dp0 / dp2), rel=1e-12)
    # the interstitial velocity still carries the imposed flux
    np.testing.assert_allclose(np.asarray(u2[..., 0]) * eps, Q / A, rtol=1e-9)
