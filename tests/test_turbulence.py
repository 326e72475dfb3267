"""Fluid velocity seen in homogeneous turbulence (Henry's perspective Langevin model), exact
integrator: stationary variances, autocorrelation, Taylor dispersion, any step size."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.transport import turbulence as tu


@pytest.mark.parametrize("h_over_t", [0.05, 3.0])
def test_stationary_statistics_and_dispersion_for_any_step(h_over_t):
    p = tu.TurbulenceParams(tau_p=0.02, sigma=0.3, lagrangian_time=0.05, mass=1e-15,
                            temperature=300.0, mean_velocity=1.5)
    h = h_over_t * p.lagrangian_time
    n = 40_000
    # start from the stationary velocity state (draw it by a long burn-in of 40 T_L)
    y0 = jnp.zeros((n, 3, 1)).at[:, 1:, :].set(p.mean_velocity)
    burn = int(np.ceil(40 * p.lagrangian_time / h))
    y = tu.run_turbulent(jax.random.PRNGKey(0), y0, p, h, burn)
    y = y.at[:, 0, :].set(0.0)
    us, u = np.asarray(y[:, 2, 0]), np.asarray(y[:, 1, 0])
    se = np.sqrt(2.0 / n)  # relative standard error of a variance
    assert np.var(us) == pytest.approx(p.sigma**2, rel=5 * se)
    assert np.mean(us) == pytest.approx(p.mean_velocity, abs=5 * p.sigma / np.sqrt(n))
    assert np.var(u) == pytest.approx(tu.stationary_particle_variance(p), rel=5 * se)
    # Taylor: after T >> T_L, tau_p the spread grows like 2 D T with D = sigma^2 T_L + kT tau_p / m
    T = 60 * p.lagrangian_time
    m = int(round(T / h))
    y2 = tu.run_turbulent(jax.random.PRNGKey(1), y, p, h, m)
    dx = np.asarray(y2[:, 0, 0]) - p.mean_velocity * m * h
    t = m * h
    TL, tp = p.lagrangian_time, p.tau_p
    kt_m = 1.380649e-23 * p.temperature / p.mass  # k_B T / m
    # var x(t) = 2 int_0^t (t - s) R(s) ds with the particle velocity autocorrelation
    # R(s) = sigma^2 T (T e^{-s/T} - tau e^{-s/tau}) / (T^2 - tau^2) + (kT/m) e^{-s/tau}:
    # for t >> T, tau it is 2 D t minus the offsets below
    off_f = TL * (TL**2 + TL * tp + tp**2) / (TL + tp)
    expected = 2 * p.sigma**2 * TL * (t - off_f) + 2 * kt_m * tp * (t - tp)
    assert tu.long_time_diffusivity(p) == pytest.approx(p.sigma**2 * TL + kt_m * tp)
    assert np.var(dx) == pytest.approx(expected, rel=6 * se + 0.005)
    assert np.mean(dx) == pytest.approx(0.0, abs=5 * np.sqrt(expected / n))


def test_fluid_velocity_seen_autocorrelation_is_exponential():
    p = tu.TurbulenceParams(tau_p=0.01, sigma=1.0, lagrangian_time=0.1)
    h = 0.05
    n = 50_000
    y0 = jnp.zeros((n, 3, 1)).at[:, 2, 0].set(jax.random.normal(jax.random.PRNGKey(3), (n,)))
    y1 = tu.run_turbulent(jax.random.PRNGKey(4), y0, p, h, 4)  # lag 0.2 = 2 T_L
    r = np.corrcoef(np.asarray(y0[:, 2, 0]), np.asarray(y1[:, 2, 0]))[0, 1]
    assert r == pytest.approx(np.exp(-2.0), abs=4 / np.sqrt(n))
