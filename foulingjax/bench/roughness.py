"""``foulingjax bench roughness``: rough-surface barrier throughput, JAX vs NumPy.

Both sides compute the same estimator (:func:`foulingjax.roughness.rough_barrier`:
Gregory sphere-plate + HHF plate term, Gregory + HHF sphere-asperity terms, scan
anchored at the first contact, max over the grid) on the same random numbers, in the
same process. The NumPy side is a straightforward vectorised implementation (whole
arrays per chunk of realisations, no Python loop over asperities or separations).

An "evaluation" is one separation of one surface realisation (all its asperities
summed); ``evaluations_per_s`` = realisations x points / wall time of the best of
``repeat`` runs, after compilation (``compile_s`` is timed separately).
"""

from __future__ import annotations

import platform
import time

import numpy as np

BENCH_CASE = dict(radius=0.4e-6, hamaker=1.0e-20, zeta_particle=-0.030, zeta_surface=-0.020,
                  ionic_strength=10.0, asperity_radius=10e-9, coverage=0.05)


# ----------------------------------------------------------------- NumPy side -----

def _np_gregory_sp(h, R, A, lam):
    return -A * R / (6 * h) / (1 + 14 * h / lam + 5 * np.pi * h**3 / (4.9 * lam * R**2))


def _np_gregory_ss(h, R1, R2, A, lam):
    x = 5.32 * h / lam
    return -A * R1 * R2 / (6 * h * (R1 + R2)) * (1 - x * np.log1p(1 / x))


def _np_hhf(h, reff, z1, z2, kappa, eps):
    x = kappa * h
    return np.pi * eps * reff * ((z1 + z2) ** 2 * np.log1p(np.exp(-x))
                                 + (z1 - z2) ** 2 * np.log(-np.expm1(-x)))


def numpy_rough_barriers(u, z, counts, case, points, z0, chunk=128, dtype=np.float64):
    """NumPy implementation of the same estimator; returns barriers in J."""
    from ..constants import (BOLTZMANN, AVOGADRO, ELEMENTARY_CHARGE, ROOM_TEMPERATURE,
                             VACUUM_PERMITTIVITY, WATER_PERMITTIVITY, RETARDATION_WAVELENGTH)

    T, epsr, lam = ROOM_TEMPERATURE, WATER_PERMITTIVITY, RETARDATION_WAVELENGTH
    eps = epsr * VACUUM_PERMITTIVITY
    kappa = np.sqrt(2 * AVOGADRO * ELEMENTARY_CHARGE**2 * case["ionic_strength"]
                    / (eps * BOLTZMANN * T))
    R, A = case["radius"], case["hamaker"]
    zp, zs = case["zeta_particle"], case["zeta_surface"]
    ra, S = case["asperity_radius"], case["coverage"]
    s_eff = 2.5 * np.pi * (2 * R + ra + 10 / kappa) * (ra + 10 / kappa)
    rho_max = np.sqrt(s_eff / np.pi)
    upper = max(30.0 / kappa, 300.0 * z0)
    offsets = (np.exp(np.linspace(np.log(z0), np.log(upper), points)) - z0).astype(dtype)
    n, K = u.shape
    out = np.empty(n, dtype)
    for s in range(0, n, chunk):
        uu, zz, cc = u[s:s + chunk], z[s:s + chunk], counts[s:s + chunk]
        rho = rho_max * np.sqrt(uu)
        ri = ra * np.exp(0.0 * zz)
        mask = np.arange(K)[None, :] < cc[:, None]
        num = (ri + z0) * (2 * R + ri + z0) - rho**2
        with np.errstate(invalid="ignore"):
            ch = np.where(num > 0, num / (np.sqrt(np.abs(num) + R**2) + R), -np.inf)
        ch = np.where(mask, ch, -np.inf)
        hc = np.maximum(z0, ch.max(axis=1))
        hs = hc[:, None] + offsets[None, :]                       # (n, P)
        up = _np_gregory_sp(hs, R, A, lam) + _np_hhf(hs, R, zp, zs, kappa, eps)
        h3 = hs[:, :, None]
        rho3, ri3 = rho[:, None, :], ri[:, None, :]
        d = np.sqrt(rho3**2 + (R + h3) ** 2)
        gap = np.maximum((rho3**2 + h3 * (h3 + 2 * R)) / (d + R) - ri3, z0)
        reff = R * ri3 / (R + ri3)
        ua = _np_gregory_ss(gap, R, ri3, A, lam) + _np_hhf(gap, reff, zp, zs, kappa, eps)
        ua = np.where(mask[:, None, :], ua, 0.0).sum(axis=2)
        out[s:s + chunk] = np.maximum(((1 - S) * up + ua).max(axis=1), 0.0)
    return out


# ------------------------------------------------------------------ JAX side ------

def run_roughness_bench(realizations=10_000, points=200, repeat=3, numpy_realizations=None,
                        seed=0):
    """Time the rough-surface barrier estimator on the case :data:`BENCH_CASE`, JAX against NumPy.

    Both sides use the same Poisson counts and asperity draws; the JAX side is compiled
    first (``compile_s``) and the best of ``repeat`` runs is kept.

    Args:
        realizations: surface realisations of the JAX run.
        points: separations per barrier scan.
        repeat: timed repetitions of the JAX run (the NumPy run is repeated at most twice).
        numpy_realizations: realisations of the NumPy run (None: as many as JAX; capped at
            ``realizations``).
        seed: PRNG seed of the counts and draws.

    Returns:
        A dict with ``evaluations_per_s`` and ``numpy_evaluations_per_s`` (realisations x
        points per second), ``ratio_vs_numpy``, the wall and compile times,
        ``barriers_per_s``, ``max_abs_diff_vs_numpy_kT`` (largest difference of the
        barriers of the two sides, in kT), ``mean_barrier_kT``, the slot count, the mean
        asperity count, the dtype and the machine.
    """
    import jax
    import jax.numpy as jnp

    from ..constants import CONTACT_DISTANCE
    from ..interactions.dlvo import DLVOModel, DLVOParams
    from ..roughness import (Roughness, make_draws, mean_asperity_count, poisson_cap,
                             rough_barrier_batch)

    dtype = jnp.result_type(float)
    c = BENCH_CASE
    p = DLVOParams(radius=c["radius"], hamaker=c["hamaker"], zeta_particle=c["zeta_particle"],
                   zeta_surface=c["zeta_surface"], ionic_strength=c["ionic_strength"])
    p = jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype), p)
    rough = Roughness(jnp.asarray(c["asperity_radius"], dtype), jnp.asarray(c["coverage"], dtype))
    model = DLVOModel()
    lam = float(mean_asperity_count(p, rough))
    k_max = poisson_cap(lam, 1e-9)
    key_c, key_d = jax.random.split(jax.random.PRNGKey(seed))
    counts = jax.random.poisson(key_c, lam, (realizations,))
    draws = make_draws(key_d, (realizations, k_max), dtype)

    f = jax.jit(lambda d, k: rough_barrier_batch(p, rough, model, d, k, points))
    t0 = time.perf_counter()
    compiled = f.lower(draws, counts).compile()
    compile_s = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        b = compiled(draws, counts).block_until_ready()
        best = min(best, time.perf_counter() - t0)

    n_np = realizations if numpy_realizations is None else min(numpy_realizations, realizations)
    u_np = np.asarray(draws.u[:n_np])
    z_np = np.asarray(draws.z[:n_np])
    c_np = np.asarray(counts[:n_np])
    np_dtype = np.float64 if dtype == jnp.float64 else np.float32
    best_np = np.inf
    for _ in range(max(1, min(repeat, 2))):
        t0 = time.perf_counter()
        b_np = numpy_rough_barriers(u_np, z_np, c_np, c, points, CONTACT_DISTANCE, dtype=np_dtype)
        best_np = min(best_np, time.perf_counter() - t0)
    kT = float(p.kT)
    diff = float(np.max(np.abs(np.asarray(b[:n_np]) - b_np)) / kT)
    rate = realizations * points / best
    rate_np = n_np * points / best_np
    return {
        "realizations": realizations, "points": points, "asperity_slots": k_max,
        "mean_asperity_count": lam, "dtype": str(jnp.dtype(dtype)),
        "evaluations_per_s": rate, "numpy_evaluations_per_s": rate_np,
        "ratio_vs_numpy": rate / rate_np, "compile_s": compile_s,
        "jax_wall_s": best, "numpy_wall_s": best_np, "numpy_realizations": n_np,
        "barriers_per_s": realizations / best,
        "max_abs_diff_vs_numpy_kT": diff,
        "mean_barrier_kT": float(jnp.mean(b)) / kT,
        "machine": f"{platform.machine()} {platform.processor() or ''} "
                   f"{jax.devices()[0].platform} x{jax.device_count()}".strip(),
    }
