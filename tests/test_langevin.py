import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.constants import BOLTZMANN
from foulingjax.transport import langevin as L

# 1 um polystyrene in water: tau_p ~ 5.9e-8 s, D ~ 4.4e-13 m^2/s
P = L.LangevinParams(radius=0.5e-6, particle_density=1050.0, viscosity=1e-3)
TAU = float(L.relaxation_time(P))
KT_M = BOLTZMANN * P.temperature / float(P.mass)
N = 40000


def _thermal(key, n=N, d=1):
    return jnp.zeros((n, d)), jnp.sqrt(KT_M) * jax.random.normal(key, (n, d))


def test_relaxation_time_and_diffusivity():
    np.testing.assert_allclose(TAU, 1050.0 * (1e-6) ** 2 / (18 * 1e-3), rtol=1e-12)  # rho d^2 / 18 mu
    np.testing.assert_allclose(L.diffusivity(P), KT_M * TAU, rtol=1e-12)           # D = kT tau / m


@pytest.mark.parametrize("ratio", [0.1, 3.0, 1000.0])
def test_exact_integrator_equilibrium_and_msd_for_any_step(ratio):
    h = ratio * TAU
    steps = 20
    x0, u0 = _thermal(jax.random.PRNGKey(1))
    x, u = jax.jit(lambda x0, u0, k: L.run_exact(k, x0, u0, lambda x: jnp.zeros_like(x), h, steps, P))(
        x0, u0, jax.random.PRNGKey(2))
    # velocity stays Maxwellian: <U^2> = kT/m for any h/tau (no discretisation error)
    v2 = float(jnp.mean(u**2))
    assert abs(v2 / KT_M - 1) < 4 * np.sqrt(2 / N)
    msd = float(jnp.mean(x**2))
    ref = float(L.msd_exact(h * steps, P))
    assert abs(msd / ref - 1) < 4 * np.sqrt(2 / N)


def test_brownian_limit_and_mean_drift():
    # h >> tau: increments are those of Brownian dynamics, variance 2 D h, mean (U_s + a tau) h
    pg = P._replace(acceleration=-9.81 * (1050 - 998) / 1050)
    h = 1e4 * TAU
    us = 2e-6
    x0, u0 = _thermal(jax.random.PRNGKey(3))
    x, u = L.exact_step(jax.random.PRNGKey(4), x0, u0, us, h, pg)
    tau = float(L.relaxation_time(pg))
    mean_ref = (us + pg.acceleration * tau) * h
    var_ref = 2 * float(L.diffusivity(pg)) * h
    assert abs(float(jnp.mean(x)) - mean_ref) < 4 * np.sqrt(var_ref / N)
    assert abs(float(jnp.var(x)) / var_ref - 1) < 4 * np.sqrt(2 / N)


def test_deterministic_relaxation_is_exact():
    # zero temperature: U relaxes to U_s exactly as U_s + (U0 - U_s) e^{-t/tau}
    p0 = P._replace(temperature=1e-30)
    x, u = L.exact_step(jax.random.PRNGKey(0), jnp.zeros((1, 1)), jnp.ones((1, 1)), 0.25, 0.7 * TAU, p0)
    np.testing.assert_allclose(u, 0.25 + 0.75 * np.exp(-0.7), rtol=1e-10)
    np.testing.assert_allclose(x, 0.25 * 0.7 * TAU + 0.75 * TAU * (1 - np.exp(-0.7)), rtol=1e-10)


def test_euler_maruyama_weak_convergence_and_stability_limit():
    # diffrax Euler-Maruyama: <U^2> after relaxation has an O(h) bias (stationary
    # variance of the explicit scheme is kT/m / (1 - h/2tau)); halving h halves it
    n = 4000
    keys = jax.random.split(jax.random.PRNGKey(5), n)
    x0, u0 = _thermal(jax.random.PRNGKey(6), n)
    errs = []
    for r in (0.4, 0.2):
        h = r * TAU
        steps = int(round(6 * TAU / h))
        f = jax.jit(jax.vmap(lambda x, u, k: L.euler_maruyama_diffrax(k, x, u, lambda y: jnp.zeros_like(y), h, steps, P)))
        _, u = f(x0, u0, keys)
        v2 = float(jnp.mean(u**2)) / KT_M
        expected = 1 / (1 - r / 2)
        assert abs(v2 - expected) < 5 * np.sqrt(2 / n) * expected
        errs.append(v2 - 1)
    # first-order weak error: halving h roughly halves the bias (exact ratio 2.25 here)
    assert 1.5 < errs[0] / errs[1] < 3.2
    with pytest.raises(L.StabilityError, match="dt = .* exceeds .* 2 tau_p"):
        L.euler_maruyama_diffrax(keys[0], x0[0], u0[0], lambda y: jnp.zeros_like(y), 2.5 * TAU, 10, P)


def test_variance_series_branch_is_continuous():
    r = jnp.array([0.999e-2, 1.001e-2])
    v = L._phi3(r)
    np.testing.assert_allclose(v[1] / v[0], (1.001 / 0.999) ** 3, rtol=1e-3)


SHARD_SCRIPT = r"""
import json, os, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from foulingjax.transport import langevin as L
P = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
tau = float(L.relaxation_time(P))
n = 4096
x0 = jnp.zeros((n, 3)); u0 = jnp.zeros((n, 3))
run = jax.jit(lambda x, u: L.run_exact(jax.random.PRNGKey(3), x, u, lambda y: jnp.zeros_like(y), 0.5 * tau, 40, P))
x1, _ = run(x0, u0)
xs, us = L.shard_ensemble(x0, u0)
x2, _ = run(xs, us)
print(json.dumps({"devices": jax.device_count(), "shards": len(x2.sharding.device_set),
                  "max_diff": float(jnp.max(jnp.abs(x1 - x2))), "msd1": float(jnp.mean(x1**2)),
                  "msd2": float(jnp.mean(x2**2))}))
"""


def test_sharded_ensemble_on_four_host_devices():
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4")
    r = subprocess.run([sys.executable, "-c", SHARD_SCRIPT], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    o = json.loads(r.stdout.strip().splitlines()[-1])
    assert o["devices"] == 4 and o["shards"] == 4
    # same random numbers whatever the sharding: identical trajectories and statistics
    assert o["max_diff"] <= 1e-12 * np.sqrt(o["msd1"])
    np.testing.assert_allclose(o["msd2"], o["msd1"], rtol=1e-12)


def test_own_scan_euler_maruyama_has_the_same_statistics_as_diffrax():
    # the hand-written scan and diffrax's Euler solver implement the same scheme: same
    # stationary <U^2> = (kT/m) / (1 - h/(2 tau)) within Monte Carlo error
    n, r = 4000, 0.4
    h = r * TAU
    steps = int(round(6 * TAU / h))
    x0, u0 = _thermal(jax.random.PRNGKey(8), n)
    _, u = jax.jit(lambda x, u: L.euler_maruyama_scan(jax.random.PRNGKey(9), x, u, lambda y: jnp.zeros_like(y), h, steps, P))(x0, u0)
    v2 = float(jnp.mean(u**2)) / KT_M
    expected = 1 / (1 - r / 2)
    assert abs(v2 - expected) < 5 * np.sqrt(2 / n) * expected
    with pytest.raises(L.StabilityError):
        L.euler_maruyama_scan(jax.random.PRNGKey(0), x0, u0, lambda y: jnp.zeros_like(y), 3 * TAU, 5, P)
