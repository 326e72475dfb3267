"""``foulingjax bench langevin``: Langevin ensemble throughput, a work-precision chart and
a stability map, all measured in one process.

Throughput (the benchmark's contract): particle-steps per second of the Euler-Maruyama step
of the free Langevin equation in 3-D (x += U dt; U += -U/tau dt + K sqrt(dt) N(0,1)) in
JAX, against a straightforward NumPy implementation of the same step in the same
process and dtype, per ensemble size. The JAX fast path draws its normals from the
counter-based generator of :mod:`foulingjax.transport.fastrng` (random numbers dominate
the step); the same step with ``jax.random`` (threefry + erfinv) and the exact
exponential integrator are reported beside it, and a Numba version when Numba is
installed. diffrax's Euler-Maruyama (vmapped diffeqsolve) against the same scheme in one
lax.scan shows diffeqsolve's per-call overhead.

Work-precision: the mean-square displacement per component at t = 2 tau_p of free
particles started in thermal equilibrium, whose exact value is 2 D [t - tau (1 -
e^{-t/tau})], for each solver (exact integrator, Euler-Maruyama by hand and by diffrax,
diffrax SRA1 and ShARK) and step size: relative error vs wall time (PNG and JSON). The
statistical floor (about 1.5/sqrt(3 N) relative) is reported with it.

Stability map: the stationary <U^2> m/kT after many steps for dt/tau_p = 0.1 ... 100 for
each solver; explicit schemes diverge for dt/tau_p >= 2 (Euler-Maruyama's exact
discrete variance is 1/(1 - r/2)), the exponential integrator is exact at every step.
"""

from __future__ import annotations

import platform
import time

import numpy as np


def _numpy_em(x, u, h, tau, kbr, n_steps, rng, dtype):
    a = dtype(1.0 - h / tau)
    s = dtype(kbr * np.sqrt(h))
    hh = dtype(h)
    for _ in range(n_steps):
        z = rng.standard_normal(u.shape, dtype=dtype)
        x = x + u * hh
        u = a * u + s * z
    return x, u


def _numba_em():
    try:
        import numba
    except ImportError:
        return None

    @numba.njit(fastmath=True, parallel=True)
    def run(x, u, h, tau, kbr, n_steps):  # pragma: no cover - only with numba
        a = 1.0 - h / tau
        s = kbr * np.sqrt(h)
        for _ in range(n_steps):
            for i in numba.prange(x.shape[0]):
                for j in range(x.shape[1]):
                    x[i, j] += u[i, j] * h
                    u[i, j] = a * u[i, j] + s * np.random.standard_normal()
        return x, u

    return run


def _time(fn, repeat):
    import jax

    jax.block_until_ready(fn())
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def throughput(sizes, n_steps, repeat, seed, float32):
    """Particle-steps per second of the free 3-D Langevin Euler-Maruyama step, JAX against NumPy.

    The particle is a 1 um sphere of density 1050 kg/m^3 in water at 298.15 K (SI),
    step h = tau_p / 2, started from the thermal velocity distribution.

    Args:
        sizes: ensemble sizes N.
        n_steps: steps per run.
        repeat: timed repetitions of each JAX run (the best is kept; one compile run first).
        seed: seed of the initial velocities and of the fast generator.
        float32: run in float32 (else float64), JAX and NumPy alike.

    Returns:
        A list of dicts, one per size: ``particle_steps_per_s`` (fast JAX path),
        ``numpy_particle_steps_per_s``, ``ratio_vs_numpy``, the ``jax.random`` and exact-
        integrator rates, the final <U^2> m/kT of JAX and NumPy against the Euler-Maruyama
        value 1/(1 - r/2) at r = h/tau_p, and the Numba rate and ratio (None without Numba).
    """
    import jax
    import jax.numpy as jnp

    from ..constants import BOLTZMANN
    from ..transport import langevin as L

    dt = jnp.float32 if float32 else jnp.float64
    npdt = np.float32 if float32 else np.float64
    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    kt_m = BOLTZMANN * p.temperature / float(p.mass)
    kbr = float(np.sqrt(2 * kt_m / tau))
    h = 0.5 * tau
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    fast = jax.jit(lambda x, u: L.euler_maruyama_fast(seed, x, u, zero, h, n_steps, p))
    tf = jax.jit(lambda x, u, k: L.euler_maruyama_scan(k, x, u, zero, h, n_steps, p))
    ex = jax.jit(lambda x, u, k: L.run_exact(k, x, u, zero, h, n_steps, p))
    numba_run = _numba_em()
    out = []
    for n in sizes:
        x0 = jnp.zeros((n, 3), dt)
        u0 = (jnp.sqrt(kt_m) * jax.random.normal(jax.random.PRNGKey(seed), (n, 3))).astype(dt)
        t_fast = _time(lambda: fast(x0, u0), repeat)
        x_fast, u_fast = fast(x0, u0)
        t_tf = _time(lambda: tf(x0, u0, jax.random.PRNGKey(1)), repeat)
        t_ex = _time(lambda: ex(x0, u0, jax.random.PRNGKey(1)), repeat)
        rng = np.random.default_rng(seed)
        un = np.asarray(u0, npdt)
        t0 = time.perf_counter()
        xn, unp = _numpy_em(np.zeros((n, 3), npdt), un, h, tau, kbr, n_steps, rng, npdt)
        t_np = time.perf_counter() - t0
        rec = {"n": n, "dtype": str(jnp.dtype(dt)), "n_steps": n_steps,
               "particle_steps_per_s": n * n_steps / t_fast,
               "numpy_particle_steps_per_s": n * n_steps / t_np,
               "ratio_vs_numpy": t_np / t_fast,
               "jax_random_particle_steps_per_s": n * n_steps / t_tf,
               "exact_integrator_particle_steps_per_s": n * n_steps / t_ex,
               # same physics: the EM velocity variance (1/(1 - r/2) kT/m at r = 1/2)
               "u2_over_kT_m_jax": float(jnp.mean(u_fast.astype(jnp.float64) ** 2)) / kt_m,
               "u2_over_kT_m_numpy": float(np.mean(unp.astype(np.float64) ** 2)) / kt_m,
               "u2_over_kT_m_expected": 1.0 / (1.0 - 0.25)}
        if numba_run is not None:
            xb, ub = np.zeros((n, 3)), np.asarray(u0, np.float64).copy()
            numba_run(xb[:8].copy(), ub[:8].copy(), h, tau, kbr, 2)  # compile
            t0 = time.perf_counter()
            numba_run(xb, ub, h, tau, kbr, n_steps)
            t_nb = time.perf_counter() - t0
            rec["numba_particle_steps_per_s"] = n * n_steps / t_nb
            rec["ratio_vs_numba"] = t_nb / t_fast
        else:
            rec["numba_particle_steps_per_s"] = None
            rec["ratio_vs_numba"] = None
        out.append(rec)
    return out


def work_precision(n=50_000, seed=0, steps_list=(2, 4, 8, 16, 32, 64)):
    """Relative error of the MSD at t = 2 tau vs wall time, per solver and step."""
    import jax
    import jax.numpy as jnp

    from ..constants import BOLTZMANN
    from ..transport import langevin as L

    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    kt_m = BOLTZMANN * p.temperature / float(p.mass)
    t_end = 2.0 * tau
    ref = float(L.msd_exact(t_end, p))
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    x0 = jnp.zeros((n, 3))
    u0 = jnp.sqrt(kt_m) * jax.random.normal(jax.random.PRNGKey(seed + 100), (n, 3))
    keys = jax.random.split(jax.random.PRNGKey(seed + 7), n)
    rows = []
    for steps in steps_list:
        h = t_end / steps
        runs = {
            "exact": lambda: L.run_exact(jax.random.PRNGKey(seed), x0, u0, zero, h, steps, p),
            "euler_maruyama_fast": lambda: L.euler_maruyama_fast(seed, x0, u0, zero, h, steps, p),
        }
        for s in L.DIFFRAX_SOLVERS:
            f = jax.vmap(lambda x, u, k, s=s: L.solve_diffrax(k, x, u, zero, h, steps, p, s))
            runs[f"diffrax_{s}"] = (lambda f=f: f(x0, u0, keys))
        for name, fn in runs.items():
            g = jax.jit(fn)
            jax.block_until_ready(g())
            t0 = time.perf_counter()
            x, _ = jax.block_until_ready(g())
            wall = time.perf_counter() - t0
            msd = float(jnp.mean(x**2))
            rows.append({"solver": name, "dt_over_tau": h / tau, "n_steps": steps, "wall_s": wall,
                         "msd_rel_error": abs(msd / ref - 1.0)})
    floor = float(np.sqrt(2.0 / (3 * n)))  # relative sd of a mean of squares of Gaussians
    return rows, floor


def stability_map(n=4000, seed=0, ratios=(0.1, 0.5, 1.0, 1.9, 2.5, 10.0, 100.0)):
    """Stationary <U^2> m/kT (exact value 1) after many steps, per step ratio dt/tau_p and solver.

    Args:
        n: particles per run (1-D).
        seed: not used (the runs use fixed PRNG keys).
        ratios: the step ratios dt / tau_p.

    Returns:
        A list of dicts, one per ratio: the exact integrator's <U^2> m/kT, the
        Euler-Maruyama exact discrete value 1/(1 - r/2) (None for r >= 2, unstable) and,
        per diffrax solver, its value (None when not finite) and whether it stayed bounded.
    """
    import jax
    import jax.numpy as jnp

    from ..constants import BOLTZMANN
    from ..transport import langevin as L

    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    kt_m = BOLTZMANN * p.temperature / float(p.mass)
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    out = []
    for r in ratios:
        h = r * tau
        steps = int(max(50, min(400, 20 / r)))
        u0 = jnp.sqrt(kt_m) * jax.random.normal(jax.random.PRNGKey(5), (n, 1))
        x0 = jnp.zeros((n, 1))
        _, ue = jax.jit(lambda: L.run_exact(jax.random.PRNGKey(6), x0, u0, zero, h, steps, p))()
        row = {"dt_over_tau": r, "exact_u2_over_kT_m": float(jnp.mean(ue**2)) / kt_m,
               "euler_maruyama_u2_over_kT_m": (1 / (1 - r / 2)) if r < 2 else None,
               "euler_maruyama_stable": r < 2}
        keys = jax.random.split(jax.random.PRNGKey(8), n)
        for s in L.DIFFRAX_SOLVERS:
            f = jax.jit(jax.vmap(lambda x, u, k, s=s: L.solve_diffrax(k, x, u, zero, h, steps, p, s,
                                                                       check=False)))
            _, us = f(x0, u0, keys)
            v = float(jnp.mean(us**2)) / kt_m
            ok = bool(np.isfinite(v) and v < 1e3)  # bounded (EM itself gives 20 at r = 1.9)
            row[f"diffrax_{s}_u2_over_kT_m"] = v if np.isfinite(v) else None
            row[f"diffrax_{s}_stable"] = ok
        out.append(row)
    return out


def plot_work_precision(rows, floor, path):
    """Plot the work-precision chart (relative MSD error vs wall time, log-log) to a PNG.

    Args:
        rows: the rows of :func:`work_precision` (``solver``, ``wall_s``, ``msd_rel_error``).
        floor: the statistical floor of the relative error, drawn as a horizontal line.
        path: output image path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name in dict.fromkeys(r["solver"] for r in rows):
        rr = [r for r in rows if r["solver"] == name]
        ax.loglog([r["wall_s"] for r in rr], [max(r["msd_rel_error"], 1e-6) for r in rr], "o-", label=name)
    ax.axhline(floor, ls=":", c="k", label="statistical floor")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative error of MSD(2 tau_p)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    from ..io import atomic_savefig
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def gradient_cost(n=10_000, n_steps=1000, chunk=50, seed=0):
    """Cost of a gradient through a long Langevin rollout vs the forward run (memory
    and time). Observable: the mean streamwise displacement after
    n_steps exact steps in a linear shear flow u_x = G z (1 um sphere, dt = tau_p),
    differentiated with respect to the particle radius (it sets tau_p and the Brownian
    diffusivity). Three versions: forward only; reverse mode through the plain scan
    (stores every step); reverse mode with ``jax.checkpoint`` on chunks of ``chunk``
    steps (stores one state per chunk and recomputes inside). Memory is XLA's temporary
    buffer size of each compiled program; the gradient is checked against central
    differences of the same compiled forward (same random numbers)."""
    import jax
    import jax.numpy as jnp
    from jax import lax

    from ..transport import langevin as L

    G = 100.0
    key = jax.random.PRNGKey(seed)
    keys = jax.random.split(key, n_steps).reshape(n_steps // chunk, chunk, -1)
    x0 = jnp.zeros((n, 3)).at[:, 2].set(jnp.linspace(1e-6, 20e-6, n))
    u0 = jnp.zeros((n, 3))

    def shear(x):
        return jnp.stack([G * x[:, 2], 0.0 * x[:, 2], 0.0 * x[:, 2]], 1)

    def make(checkpoint):
        def obs(radius):
            p = L.LangevinParams(radius=radius, particle_density=1050.0)
            h = L.relaxation_time(L.LangevinParams(radius=0.5e-6, particle_density=1050.0))

            def one(carry, k):
                x, u = carry
                return L.exact_step(k, x, u, shear(x), h, p), None

            def chunk_fn(carry, ks):
                return lax.scan(one, carry, ks)[0], None

            body = jax.checkpoint(chunk_fn) if checkpoint else chunk_fn
            (x, _), _ = lax.scan(body, (x0, u0), keys)
            return jnp.mean(x[:, 0] - x0[:, 0])
        return obs

    r0 = 0.5e-6
    fwd = jax.jit(make(False))
    g_plain = jax.jit(jax.grad(make(False)))
    g_ckpt = jax.jit(jax.grad(make(True)))

    def mem(f):
        ma = f.lower(r0).compile().memory_analysis()
        return None if ma is None else int(ma.temp_size_in_bytes)

    t_f = _time(lambda: fwd(r0), 2)
    t_p = _time(lambda: g_plain(r0), 2)
    t_c = _time(lambda: g_ckpt(r0), 2)
    d = 1e-4 * r0
    fd = float((fwd(r0 + d) - fwd(r0 - d)) / (2 * d))
    g = float(g_ckpt(r0))
    return {"n": n, "n_steps": n_steps, "chunk": chunk, "forward_s": t_f, "grad_s": t_p,
            "grad_checkpointed_s": t_c, "grad_over_forward": t_p / t_f,
            "grad_checkpointed_over_forward": t_c / t_f, "forward_temp_bytes": mem(fwd),
            "grad_temp_bytes": mem(g_plain), "grad_checkpointed_temp_bytes": mem(g_ckpt),
            "grad": g, "grad_plain": float(g_plain(r0)), "grad_fd": fd}


def run_langevin_bench(sizes=(100_000, 1_000_000), n_steps=100, repeat=2, seed=0, float32=False,
                       work_precision_n=50_000, plot=None, stability_n=4000, diffrax_n=1000,
                       wp_steps=(2, 4, 8, 16, 32, 64), ratios=(0.1, 0.5, 1.0, 1.9, 2.5, 10.0, 100.0),
                       gradient_n=10_000, gradient_steps=1000):
    """Run the whole Langevin benchmark (module docstring) in one process.

    Args:
        sizes: ensemble sizes of the throughput runs.
        n_steps: steps per throughput run (and per diffrax comparison run).
        repeat: timed repetitions per throughput run.
        seed: PRNG seed.
        float32: throughput in float32 (else float64).
        work_precision_n: particles of the work-precision runs (0: skip them).
        plot: PNG path of the work-precision chart (None: no plot).
        stability_n: particles of the stability map.
        diffrax_n: particles of the diffrax-vs-scan Euler-Maruyama comparison.
        wp_steps: step counts over t = 2 tau_p of the work-precision runs.
        ratios: dt / tau_p values of the stability map.
        gradient_n: particles of the gradient-cost run (0: skip it).
        gradient_steps: steps of the gradient-cost run (a multiple of its chunk, 50).

    Returns:
        A dict with ``results`` (:func:`throughput`), the diffrax and hand-written
        Euler-Maruyama rates, ``stability_map``, ``machine``, and where run ``gradient``,
        ``work_precision`` (with its statistical floor) and ``work_precision_plot``.
    """
    import jax
    import jax.numpy as jnp

    from ..transport import langevin as L

    results = throughput(sizes, n_steps, repeat, seed, float32)
    # diffrax Euler-Maruyama (vmapped diffeqsolve) vs the same scheme in one lax.scan
    p = L.LangevinParams(radius=0.5e-6, particle_density=1050.0)
    tau = float(L.relaxation_time(p))
    h = 0.5 * tau
    zero = lambda y: jnp.zeros_like(y)  # noqa: E731
    n = diffrax_n
    keys = jax.random.split(jax.random.PRNGKey(2), n)
    x0, u0 = jnp.zeros((n, 3)), jnp.zeros((n, 3))
    em = jax.jit(jax.vmap(lambda x, u, k: L.euler_maruyama_diffrax(k, x, u, zero, h, n_steps, p)))
    own = jax.jit(lambda x, u, k: L.euler_maruyama_scan(k, x, u, zero, h, n_steps, p))
    t_em = _time(lambda: em(x0, u0, keys), 1)
    t_own = _time(lambda: own(x0, u0, keys[0]), 1)
    out = {"results": results,
           "diffrax_euler_maruyama": {"n": n, "particle_steps_per_s": n * n_steps / t_em},
           "own_scan_euler_maruyama": {"n": n, "particle_steps_per_s": n * n_steps / t_own,
                                       "ratio_vs_diffrax": t_em / t_own},
           "stability_map": stability_map(stability_n, seed, ratios), "n_steps": n_steps,
           "machine": f"{platform.machine()} {platform.processor() or ''} {jax.devices()[0].platform} "
                      f"x{jax.device_count()}".strip()}
    if gradient_n:
        out["gradient"] = gradient_cost(gradient_n, gradient_steps, seed=seed)
    if work_precision_n:
        rows, floor = work_precision(work_precision_n, seed, wp_steps)
        out["work_precision"] = rows
        out["work_precision_statistical_floor"] = floor
        if plot:
            plot_work_precision(rows, floor, plot)
            out["work_precision_plot"] = plot
    return out
