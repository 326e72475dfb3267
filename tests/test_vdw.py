import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.interactions import vdw as V

R, A = 0.4e-6, 1e-20


def _gl(f, a, b, n=400):
    x, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * (b - a) * x + 0.5 * (b + a)
    return 0.5 * (b - a) * np.sum(w * f(t))


@pytest.mark.parametrize("h", [0.3e-9, 2e-9, 20e-9, 0.2e-6, 1e-6, 5e-6])
def test_hamaker_sphere_plate_equals_volume_integration(h):
    # Independent computation: a molecule at distance z from a half-space feels
    # -pi rho C / (6 z^3); with A = pi^2 C rho1 rho2 the sphere-plate energy is
    # -(A / 6 pi) * integral over the sphere of dV / z^3, sliced parallel to the plate.
    def integrand(z):
        s = z - h
        return np.pi * (2 * R * s - s**2) / z**3

    # split the slice integral near the plate where the integrand peaks
    cut = h + min(2 * R, 50 * h)
    ref = -(A / (6 * np.pi)) * (_gl(integrand, h, cut) + _gl(integrand, cut, h + 2 * R))
    np.testing.assert_allclose(V.vdw_hamaker_sphere_plate(h, R, A), ref, rtol=1e-9)


def test_hamaker_derjaguin_limit_and_force():
    h = jnp.array([0.5e-9, 1e-9, 3e-9])
    # the full expression departs from Derjaguin by O((h/R) ln(2R/h))
    rel = V.vdw_hamaker_sphere_plate(h, R, A) / (-A * R / (6 * h)) - 1
    assert np.all(np.abs(rel) < (h / R) * (1 + np.log(2 * R / h)))
    assert np.all(np.abs(rel) > 0.1 * (h / R) * np.log(2 * R / h))
    # Derjaguin: F = 2 pi R W(h), W = -A / (12 pi h^2) per unit area (plate-plate)
    f = -jax.vmap(jax.grad(V.vdw_hamaker_sphere_plate), (0, None, None))(h, R, A)
    np.testing.assert_allclose(f, 2 * np.pi * R * (-A / (12 * np.pi * h**2)), rtol=2e-2)


def test_sphere_sphere_to_sphere_plate():
    h = jnp.geomspace(0.3e-9, 1e-6, 30)
    plate = V.vdw_hamaker_sphere_plate(h, R, A)
    errs = [np.max(np.abs(V.vdw_hamaker_sphere_sphere(h, R, f * R, A) / plate - 1))
            for f in (1e3, 1e4, 1e5)]
    # converges to the plate law at first order in R/R2
    assert errs[2] < 1e-4
    np.testing.assert_allclose(errs[0] / errs[1], 10.0, rtol=0.1)
    np.testing.assert_allclose(errs[1] / errs[2], 10.0, rtol=0.1)


def test_sphere_sphere_symmetric_and_derjaguin():
    h = jnp.array([0.5e-9, 1e-9])
    r2 = 0.1e-6
    np.testing.assert_allclose(V.vdw_hamaker_sphere_sphere(h, R, r2, A),
                               V.vdw_hamaker_sphere_sphere(h, r2, R, A), rtol=1e-13)
    reff = R * r2 / (R + r2)
    rel = V.vdw_hamaker_sphere_sphere(h, R, r2, A) / (-A * reff / (6 * h)) - 1
    assert np.all(np.abs(rel) < (h / reff) * (1 + np.log(2 * reff / h)))


def test_gregory_to_hamaker_as_lambda_to_infinity():
    h = jnp.array([0.3e-9, 1e-9, 3e-9])
    lam = 1e3  # m: effectively no retardation
    np.testing.assert_allclose(V.vdw_gregory_sphere_plate(h, R, A, lam),
                               V.vdw_hamaker_sphere_plate(h, R, A), rtol=5e-2)
    np.testing.assert_allclose(V.vdw_gregory_sphere_plate(h, R, A, lam), -A * R / (6 * h), rtol=1e-6)
    np.testing.assert_allclose(V.vdw_gregory_sphere_sphere(h, R, R, A, lam), -A * R / (12 * h), rtol=1e-6)
    # and retardation always weakens the attraction
    assert np.all(np.abs(V.vdw_gregory_sphere_plate(h, R, A)) < A * R / (6 * h))


def test_seed_gregory_term():
    h = 5e-9
    lam = 100e-9
    textbook = -A * R / (6 * h) / (1 + 14 * h / lam)
    np.testing.assert_allclose(V.vdw_gregory_sphere_plate(h, R, A, perspective_term=False), textbook, rtol=1e-14)
    seed = -A * R / (6 * h) / (1 + 14 * h / lam + 5 * np.pi * h**3 / (4.9 * lam * R**2))
    np.testing.assert_allclose(V.vdw_gregory_sphere_plate(h, R, A), seed, rtol=1e-14)


def test_gregory_czarnecki_switch_and_continuity():
    lam = 100e-9
    hs = lam / (2 * np.pi)
    g = V.vdw_gregory_sphere_plate(hs, R, A, lam)
    c = V.vdw_czarnecki_sphere_plate(hs, R, A, lam)
    # the branches as written do not meet: Czarnecki ~12 % above Gregory
    assert 1.10 < c / g < 1.13
    eps = 1e-6 * hs
    raw_lo = V.vdw_gregory_czarnecki_sphere_plate(hs - eps, R, A, lam, matched=False)
    raw_hi = V.vdw_gregory_czarnecki_sphere_plate(hs + eps, R, A, lam, matched=False)
    np.testing.assert_allclose(raw_hi / raw_lo, c / g, rtol=1e-4)
    lo = V.vdw_gregory_czarnecki_sphere_plate(hs - eps, R, A, lam)
    hi = V.vdw_gregory_czarnecki_sphere_plate(hs + eps, R, A, lam)
    np.testing.assert_allclose(hi, lo, rtol=1e-4)
    # each branch exactly as written on its side
    h_near = jnp.geomspace(0.2e-9, 0.99 * hs, 10)
    h_far = jnp.geomspace(1.01 * hs, 1e-6, 10)
    np.testing.assert_allclose(V.vdw_gregory_czarnecki_sphere_plate(h_near, R, A, lam),
                               V.vdw_gregory_sphere_plate(h_near, R, A, lam), rtol=1e-14)
    np.testing.assert_allclose(V.vdw_gregory_czarnecki_sphere_plate(h_far, R, A, lam, matched=False),
                               V.vdw_czarnecki_sphere_plate(h_far, R, A, lam), rtol=1e-14)
    # gradient finite on both sides (no NaN leaking through jnp.where)
    gr = jax.grad(lambda a, r: V.vdw_gregory_czarnecki_sphere_plate(2 * hs, r, a, lam), (0, 1))(A, R)
    assert all(np.isfinite(x) for x in gr)


def test_czarnecki_is_retarded():
    # at large gaps the retarded law is weaker than non-retarded Hamaker
    h = jnp.geomspace(20e-9, 400e-9, 10)
    assert np.all(np.abs(V.vdw_czarnecki_sphere_plate(h, R, A)) < np.abs(V.vdw_hamaker_sphere_plate(h, R, A)))


def test_feke_schowalter_forces_are_minus_dU_dh():
    h = jnp.geomspace(0.3e-9, 2e-6, 25)
    dsp = jax.vmap(jax.grad(V.vdw_hamaker_sphere_plate), (0, None, None))(h, R, A)
    np.testing.assert_allclose(V.vdw_force_feke_schowalter_sphere_plate(h, R, A), -dsp, rtol=1e-9)
    dss = jax.vmap(jax.grad(V.vdw_hamaker_sphere_sphere), (0, None, None, None))(h, R, R, A)
    np.testing.assert_allclose(V.vdw_force_feke_schowalter_sphere_sphere(h, R, A), -dss, rtol=1e-9)
    assert np.all(V.vdw_force_feke_schowalter_sphere_plate(h, R, A) < 0)  # attractive


@pytest.mark.parametrize("r2", [1e-9, 20e-9, 0.3e-6, 2.0 * R, 1e3 * R])
def test_unequal_sphere_force_is_minus_dU_dh(r2):
    # the closed form against reverse-mode differentiation of the energy from contact to
    # gaps of the smaller radius (beyond, the energy's terms cancel and its derivative
    # loses digits), and against the far-field law dU/dr = (32/3) A R1^3 R2^3 / r^7
    # (U -> -(16/9) A R1^3 R2^3 / r^6, r = h + R1 + R2) at gaps far above both radii
    h = jnp.geomspace(0.2e-9, min(R, r2), 30)
    du = jax.vmap(jax.grad(V.vdw_hamaker_sphere_sphere), (0, None, None, None))(h, R, r2, A)
    f = V.vdw_force_hamaker_sphere_sphere(h, R, r2, A)
    np.testing.assert_allclose(f, -du, rtol=1e-9)
    assert np.all(f < 0)  # attractive
    r = jnp.geomspace(1e3, 1e5, 5) * (R + r2)
    far = -(32.0 / 3.0) * A * R**3 * r2**3 / r**7
    np.testing.assert_allclose(V.vdw_force_hamaker_sphere_sphere(r - R - r2, R, r2, A), far, rtol=1e-2)
    h = jnp.geomspace(0.2e-9, 50e-6, 40)
    # limits: equal radii (Feke-Schowalter), h << R (Derjaguin), R2 -> inf (sphere-plate)
    np.testing.assert_allclose(V.vdw_force_hamaker_sphere_sphere(h, R, R, A),
                               V.vdw_force_feke_schowalter_sphere_sphere(h, R, A), rtol=1e-12)
    near = jnp.array([0.2e-9, 0.5e-9])
    np.testing.assert_allclose(V.vdw_force_hamaker_sphere_sphere(near, R, r2, A),
                               V.vdw_force_hamaker_derjaguin_sphere_sphere(near, R, r2, A),
                               rtol=5 * float(near[-1]) / min(R, r2))
    np.testing.assert_allclose(V.vdw_force_hamaker_sphere_sphere(h, R, 1e9 * R, A),
                               V.vdw_force_feke_schowalter_sphere_plate(h, R, A), rtol=1e-6)


def test_hosseini_tahmasebi_printed_force_form():
    h = jnp.array([1e-9, 10e-9])
    r1, r2 = 2e-6, 3e-6
    der = V.vdw_force_hamaker_derjaguin_sphere_sphere(h, r1, r2, A)
    dU = jax.vmap(jax.grad(lambda x: -A * r1 * r2 / (6 * x * (r1 + r2))))(h)
    np.testing.assert_allclose(der, -dU, rtol=1e-12)
    # as printed, Amir Hosseini & Tahmasebi (2023) eq 6 is the Derjaguin force divided by (r_i + r_j)
    np.testing.assert_allclose(V.vdw_force_hamaker_as_printed(h, r1, r2, A), der / (r1 + r2), rtol=1e-12)


def test_below_contact_is_flat_and_finite():
    h = jnp.array([0.0, 1e-12, 0.1e-9])
    for f in (lambda x: V.vdw_hamaker_sphere_plate(x, R, A), lambda x: V.vdw_gregory_sphere_plate(x, R, A)):
        u = f(h)
        np.testing.assert_allclose(u, f(0.165e-9), rtol=1e-14)
        assert np.all(np.isfinite(jax.vmap(jax.grad(f))(h)))


@pytest.mark.parametrize("fn", [
    lambda h: V.vdw_hamaker_sphere_plate(h, R, A),
    lambda h: V.vdw_hamaker_sphere_sphere(h, R, 0.2e-6, A),
    lambda h: V.vdw_gregory_sphere_plate(h, R, A),
    lambda h: V.vdw_gregory_sphere_sphere(h, R, 0.2e-6, A),
    lambda h: V.vdw_gregory_czarnecki_sphere_plate(h, R, A),
    lambda h: V.vdw_force_feke_schowalter_sphere_plate(h, R, A),
    lambda h: V.vdw_force_feke_schowalter_sphere_sphere(h, R, A),
    lambda h: V.vdw_force_hamaker_sphere_sphere(h, R, 0.2e-6, A),
])
def test_float32_matches_float64(fn):
    h64 = jnp.geomspace(0.2e-9, 0.4e-6, 50)
    h32 = h64.astype(jnp.float32)
    np.testing.assert_allclose(np.asarray(fn(h32), np.float64), fn(h64), rtol=2e-5)
    assert fn(h32).dtype == jnp.float32
