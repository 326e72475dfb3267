"""The counter-based normal generator of the Langevin hot path: moments, tails,
independence across indices, steps and seeds, and the Euler-Maruyama physics run on it
(the discrete stationary variance of EM for the Ornstein-Uhlenbeck velocity)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from foulingjax.transport import langevin as L
from foulingjax.transport.fastrng import normals

N = 400_000


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_moments_and_tails(dtype):
    z = np.asarray(normals(3, 0, (N,), dtype), np.float64)
    se = 1 / math.sqrt(N)
    assert abs(z.mean()) < 4 * se
    assert abs(z.var() - 1) < 4 * math.sqrt(2) * se
    assert abs(stats.skew(z)) < 4 * math.sqrt(6) * se
    assert abs(stats.kurtosis(z)) < 4 * math.sqrt(24) * se
    # tail probabilities at 2, 3 and 4 sigma within 4 binomial standard errors
    for c in (2.0, 3.0, 4.0):
        p = 2 * stats.norm.sf(c)
        assert abs(np.mean(np.abs(z) > c) - p) < 4 * math.sqrt(p / N) + 1 / N
    # Kolmogorov-Smirnov against N(0, 1)
    assert stats.kstest(z[:50_000], "norm").pvalue > 1e-3


def test_independence_between_indices_steps_and_seeds():
    a = np.asarray(normals(3, 0, (N,), jnp.float64))
    b = np.asarray(normals(3, 1, (N,), jnp.float64))
    c = np.asarray(normals(4, 0, (N,), jnp.float64))
    lim = 4 / math.sqrt(N)
    assert abs(np.mean(a * b)) < lim and abs(np.mean(a * c)) < lim
    assert abs(np.mean(a[1:] * a[:-1])) < lim          # neighbouring indices
    assert abs(np.mean(a**2 * b**2) - 1) < 4 * math.sqrt(8 / N)  # no variance coupling


def test_fast_euler_maruyama_stationary_variance():
    """EM on dU = -U/tau dt + K dW has the discrete stationary variance
    (kT/m) / (1 - r/2), r = dt/tau (a known closed form): the fast generator and
    threefry both reproduce it."""
    jax.config.update("jax_enable_x64", True)
    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    kt_m = 1.380649e-23 * p.temperature / float(p.mass)
    r = 0.5
    n = 50_000
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    u0 = jnp.zeros((n, 1))
    _, u = L.euler_maruyama_fast(11, jnp.zeros((n, 1)), u0, zero, r * tau, 60, p)
    _, u2 = L.euler_maruyama_scan(jax.random.PRNGKey(0), jnp.zeros((n, 1)), u0, zero, r * tau, 60, p)
    expect = 1 / (1 - r / 2)
    se = math.sqrt(2 / n) * expect
    assert float(jnp.mean(u**2)) / kt_m == pytest.approx(expect, abs=4 * se)
    assert float(jnp.mean(u2**2)) / kt_m == pytest.approx(expect, abs=4 * se)


def test_fast_euler_maruyama_takes_a_prng_key_first_like_the_other_schemes():
    # a JAX key and the int stream seed it hashes to give the same path; two keys differ
    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    x0, u0 = jnp.zeros((64, 3)), jnp.zeros((64, 3))
    k = jax.random.PRNGKey(3)
    a = L.euler_maruyama_fast(k, x0, u0, zero, 0.5 * tau, 5, p)[1]
    b = L.euler_maruyama_fast(int(jax.random.bits(k, (), jnp.uint32)), x0, u0, zero, 0.5 * tau, 5, p)[1]
    c = L.euler_maruyama_fast(jax.random.PRNGKey(4), x0, u0, zero, 0.5 * tau, 5, p)[1]
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert float(jnp.max(jnp.abs(a - c))) > 0
