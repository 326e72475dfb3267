import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.interactions import contact as K


def _collide(k, c, m, v0, dt):
    """RK4 integration of m x'' = -k x - c x' from x=0, x'=v0 until x returns to 0.
    Returns (exit velocity, contact duration); linear interpolation of the crossing."""
    def acc(x, v):
        return (-k * x - c * v) / m

    x, v, t = 0.0, v0, 0.0
    while True:
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, acc(x + dt * k3x, v + dt * k3v)
        xn = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        vn = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if t > 0 and xn <= 0:
            s = x / (x - xn)
            return v + s * (vn - v), t + s * dt
        x, v, t = xn, vn, t + dt


@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_hooke_restitution_and_contact_time(e):
    k, m = 1e3, 1e-6
    c = float(K.hooke_damping_from_restitution(e, k, m))
    np.testing.assert_allclose(K.hooke_restitution(k, c, m), e, rtol=1e-12)
    tc = float(K.hooke_contact_time(k, c, m))
    v_out, t = _collide(k, c, m, 1.0, tc / 4000)
    np.testing.assert_allclose(-v_out, e, rtol=1e-5)
    np.testing.assert_allclose(t, tc, rtol=1e-5)


def test_hertz_force_energy_and_scaling():
    R, E = 5e-6, 1e9
    d = jnp.geomspace(1e-10, 1e-7, 20)
    dU = jax.vmap(jax.grad(K.hertz_energy), (0, None, None))(d, R, E)
    np.testing.assert_allclose(K.hertz_force(d, R, E), dU, rtol=1e-12)
    np.testing.assert_allclose(K.hertz_force(4e-8, R, E) / K.hertz_force(1e-8, R, E), 8.0, rtol=1e-12)


GAMMA, RJ, EJ = 0.05, 5e-6, 1e9


def test_jkr_pull_off_and_zero_load_radius():
    fc = float(K.jkr_critical_force(GAMMA, RJ))
    np.testing.assert_allclose(fc, 3 * np.pi * GAMMA * RJ, rtol=1e-15)
    dc = float(K.jkr_critical_overlap(GAMMA, RJ, EJ))
    d = jnp.linspace(-0.999 * dc, 3 * dc, 20001)
    f = K.jkr_force(d, GAMMA, RJ, EJ)
    # pull-off (load control) is the minimum of F: -3 pi gamma R
    np.testing.assert_allclose(float(jnp.min(f)), -fc, rtol=1e-6)
    # zero load at a = a0 = (9 pi gamma R^2 / E)^(1/3)
    a0 = float(K.jkr_equilibrium_radius(GAMMA, RJ, EJ))
    d0 = float(K.jkr_overlap_from_radius(a0, GAMMA, RJ, EJ))
    np.testing.assert_allclose(K.jkr_force(d0, GAMMA, RJ, EJ), 0.0, atol=1e-12 * fc)
    np.testing.assert_allclose(K.jkr_contact_radius(d0, GAMMA, RJ, EJ), a0, rtol=1e-12)
    # textbook relation a0^3 = 6 pi W R^2 / K with W = 2 gamma, K = 4 E*/3
    np.testing.assert_allclose(a0**3, 6 * np.pi * (2 * GAMMA) * RJ**2 / (4 * EJ / 3), rtol=1e-12)
    # contact broken beyond -delta_C
    assert float(K.jkr_force(-1.01 * dc, GAMMA, RJ, EJ)) == 0.0


def test_jkr_force_is_dU_ddelta_and_tends_to_hertz():
    dc = float(K.jkr_critical_overlap(GAMMA, RJ, EJ))
    d = jnp.linspace(-0.9 * dc, 5 * dc, 17)
    dU = jax.vmap(jax.grad(K.jkr_energy), (0, None, None, None))(d, GAMMA, RJ, EJ)
    np.testing.assert_allclose(dU, K.jkr_force(d, GAMMA, RJ, EJ), rtol=1e-8, atol=1e-10 * float(K.jkr_critical_force(GAMMA, RJ)))
    # a(delta) inverts delta(a)
    a = jnp.linspace(0.6, 3.0, 9) * K.jkr_equilibrium_radius(GAMMA, RJ, EJ)
    np.testing.assert_allclose(K.jkr_contact_radius(K.jkr_overlap_from_radius(a, GAMMA, RJ, EJ), GAMMA, RJ, EJ),
                               a, rtol=1e-12)
    # gamma -> 0: Hertz
    delta = 2e-8
    np.testing.assert_allclose(K.jkr_force(delta, 1e-9, RJ, EJ), K.hertz_force(delta, RJ, EJ), rtol=2e-2)
    # gradient w.r.t. parameters vs finite differences
    g = jax.grad(K.jkr_force, argnums=(1, 2, 3))(3 * dc, GAMMA, RJ, EJ)
    for i, (x, name) in enumerate(((GAMMA, 1), (RJ, 2), (EJ, 3))):
        args = [3 * dc, GAMMA, RJ, EJ]
        hstep = 1e-6 * x
        args[name] = x + hstep
        fp = K.jkr_force(*args)
        args[name] = x - hstep
        fm = K.jkr_force(*args)
        np.testing.assert_allclose(g[i], (fp - fm) / (2 * hstep), rtol=1e-6)


def test_dmt_and_tabor():
    np.testing.assert_allclose(-K.dmt_force(0.0, GAMMA, RJ, EJ), K.dmt_pull_off_force(GAMMA, RJ), rtol=1e-15)
    # DMT / JKR pull-off ratio 4/3 (Henry's perspective)
    np.testing.assert_allclose(K.dmt_pull_off_force(GAMMA, RJ) / K.jkr_pull_off_force(GAMMA, RJ), 4 / 3, rtol=1e-15)
    mu = K.tabor_parameter(RJ, 2 * GAMMA, EJ)
    np.testing.assert_allclose(K.tabor_parameter(8 * RJ, 2 * GAMMA, EJ) / mu, 2.0, rtol=1e-12)
    np.testing.assert_allclose(K.tabor_parameter(RJ, 2 * GAMMA, 8 * EJ) / mu, 0.25, rtol=1e-12)
    assert mu > 1  # soft micron sphere: JKR regime
    assert K.tabor_parameter(50e-9, 0.1, 200e9) < 1  # hard nanoparticle: DMT regime


def test_tangential_spring_stick_and_slide():
    # the Coulomb-limited spring of the DEM contacts (Cundall & Strack 1979), on
    # component tuples as the engine calls it
    from foulingjax.dem.contacts import tangential_spring3

    def vec(x):
        return tuple(jnp.asarray(float(c)) for c in x)

    def arr(t):
        return np.array([float(c) for c in t])

    k, a, mu, fn = 100.0, 0.0, 0.5, 1.0
    xi1, f1 = tangential_spring3(vec([0, 0, 0]), vec([1e-3, 0, 0]), 1.0, k, a, mu, fn)  # |k xi| = 0.1: stick
    np.testing.assert_allclose(arr(f1), -k * arr(xi1), rtol=1e-14)
    xi2, f2 = tangential_spring3(xi1, vec([0, 1e-2, 0]), 1.0, k, a, mu, fn)  # |k xi| = 1.005 > 0.5: slide
    np.testing.assert_allclose(np.linalg.norm(arr(f2)), mu * fn, rtol=1e-12)
    np.testing.assert_allclose(-k * arr(xi2), arr(f2), rtol=1e-12)  # spring consistent with the limited force
    # force opposes the accumulated displacement direction
    assert float(np.dot(arr(f2), arr(xi1) + np.array([0.0, 1e-2, 0.0]))) < 0


