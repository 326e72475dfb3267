"""``foulingjax bench turbulent``: throughput of the wall-bounded turbulent Lagrangian step,
a stability map and a work-precision chart, measured in one process.

Throughput (the benchmark's contract): particle-steps per second of the default step of
``foulingjax run turbulent-deposition`` (Guingo-Minier near-wall structures for the
wall-normal fluid velocity seen, the DNS Langevin model for the others, Brownian motion,
exact exponential integration, perfect-sink wall with re-injection by copying a core
particle) in JAX against a vectorised NumPy implementation of the same step (same
tables, same arithmetic, NumPy's PCG64 normals) in the same process and dtype. JAX and
NumPy runs alternate over the repeats (the machine is shared); the median ratio and its
spread (min, max) are reported.

Stability map: for tau+ and dt+ on a grid, whether the Euler-Maruyama step (run without
its refusal) and the exponential step stay finite and what V+ they give.

Work-precision: V+ at tau+ = 10 for each scheme and dt+, relative error against the
exponential step at the smallest dt+, against wall time.
"""

from __future__ import annotations

import platform
import time

import numpy as np

from ..transport import wall_turbulence as wt
from ..transport.exponential import PACKED


def _lowbias32(x):
    x = x.astype(np.uint32)
    x ^= x >> np.uint32(16)
    x *= np.uint32(0x7FEB352D)
    x ^= x >> np.uint32(15)
    x *= np.uint32(0x846CA68B)
    return x ^ (x >> np.uint32(16))


def _candidates(u, n, k=8):
    bits = (u.astype(np.float64) * 2.0**32).astype(np.uint32)
    salts = (np.arange(k, dtype=np.uint32) * np.uint32(0x9E3779B9))[None, :]
    return (_lowbias32(bits[:, None] ^ salts) % np.uint32(n)).astype(np.int64)


class _NumpyStep:
    """The same step as :func:`foulingjax.transport.wall_turbulence.step` for
    ``fluid="guingo-minier"``, ``scheme="exponential"``, ``wall="sink"`` in NumPy."""

    def __init__(self, p: wt.WallTransport, dtype):
        from ..transport.channel_flow import FlowPoint, _uniform_table, channel_statistics
        from ..transport.exponential import exponential_table, packed_coefficients

        self.p = p
        self.dtype = dtype
        s = channel_statistics(p.re_tau)
        self.eta_max, table = _uniform_table(s)
        self.fields = np.asarray(table, dtype)
        self.names = FlowPoint._fields
        self.re_tau = s.re_tau
        t = exponential_table(p.tau_plus, p.dt_plus)
        self.s0, self.ds, self.packed = t.s0, t.ds, np.asarray(t.packed, dtype)
        self.horizontal = np.ascontiguousarray(self.packed[:, [PACKED.index(k) for k in wt._HORIZONTAL]])
        # the wall-normal T* of the Guingo-Minier model is t_lag or infinite: two rows
        self.row_frozen = self.packed[0]
        self.row_lag = np.asarray(packed_coefficients(t, np.float64(p.dt_plus / wt.GM.t_lag)), dtype)
        self.br = wt._brownian_cov(p)

    def flow(self, y):
        m = self.fields.shape[0] - 1
        u = np.sqrt(np.clip(y, 0.0, self.eta_max**2)) * (m / self.eta_max)
        i = np.clip(np.floor(u).astype(np.int64), 0, m - 1)
        w = (u - i)[:, None]
        v = self.fields[i] * (1 - w) + self.fields[i + 1] * w
        return {k: v[:, j] for j, k in enumerate(self.names)}

    def lookup(self, table, x):
        u = np.clip((np.log(np.maximum(x, 1e-300)) - self.s0) / self.ds, 0.0, table.shape[0] - 1.000001)
        i = np.floor(u).astype(np.int64)
        w = (u - i)[:, None]
        return table[i] * (1 - w) + table[i + 1] * w

    def coefficients(self, y, up, us, phase):
        p, gm = self.p, wt.GM
        f = self.flow(y)
        k = np.maximum(f["k"], 1e-12)
        eps = np.maximum(f["eps"], 1e-12)
        tl = k / ((0.5 + 0.75 * p.c0) * eps)
        ur = up - us
        ur2 = np.sum(ur**2, -1)
        sq = p.beta**2 * ur2 / np.maximum(2 * k / 3, 1e-30)
        bpar, bperp = np.sqrt(1 + sq), np.sqrt(1 + 4 * sq)
        cos2 = ur**2 / np.maximum(ur2, 1e-30)[:, None]
        b = bperp[:, None] + (bpar - bperp)[:, None] * cos2
        tstar = tl[:, None] / b
        zeros = np.zeros_like(y)
        mean = np.stack([f["U"], zeros, zeros], -1)
        vv = np.maximum(f["vv"], 1e-12)
        var = np.stack([np.maximum(f["uu"], 1e-12), vv, np.maximum(f["ww"], 1e-12)], -1)
        bsq = 2 * var / tstar
        p11 = -2 * f["uv"] * f["dUdy"]
        bsq[:, 0] = np.maximum(bsq[:, 0] - p11, 0.1 * bsq[:, 0])
        shear = (up[:, 1] - us[:, 1]) * f["dUdy"]
        wm = 0.5 * f["dvvdy"] * (1 + us[:, 1] ** 2 / vv)
        extra = np.stack([1.0 / self.re_tau + f["d2Udy2"] + shear, wm, zeros], -1)
        target = mean + tstar * extra
        bdiff = np.sqrt(np.maximum(bsq, 0))
        # Guingo-Minier wall-normal
        frozen = (phase == wt.SWEEP) | (phase == wt.EJECTION)
        inner = phase == wt.INNER
        a = np.pi * np.minimum(y, gm.y_ramp) / gm.y_ramp
        kin = gm.k_inner * 0.5 * (1 - np.cos(a))
        dk = np.where(y < gm.y_ramp, gm.k_inner * 0.5 * np.pi / gm.y_ramp * np.sin(a), 0.0)
        dk2 = 2 * kin * dk
        s2 = np.maximum(kin**2 * gm.t_lag / 2, 1e-14)
        c_in = gm.t_lag * 0.25 * gm.t_lag * dk2 * (1 + us[:, 1] ** 2 / s2)
        tstar[:, 1] = np.where(frozen, 1e30, gm.t_lag)
        target[:, 1] = np.where(frozen, us[:, 1], np.where(inner, c_in, 0.0))
        bdiff[:, 1] = np.where(frozen, 0.0, np.where(inner, kin, gm.k_diff))
        return tstar, target, bdiff

    def __call__(self, state, rng):
        n = state[0].shape[0]
        z = rng.standard_normal((n, wt.N_NORMAL), dtype=self.dtype)
        uni = rng.random((n, wt.N_UNIFORM), dtype=self.dtype)
        return self.advance(state, z, uni)

    def advance(self, state, z, uni):
        """One step with normals z (n, 12) and uniforms uni (n, 4): (new state, hits)."""
        p, gm, dt = self.p, wt.GM, self.p.dt_plus
        y, up, us, phase, interface = state
        n = y.shape[0]
        tstar, target, bdiff = self.coefficients(y, up, us, phase)
        v = target + np.asarray(p.gravity_plus, self.dtype)[None, :] * p.tau_plus
        dp, ds = up - v, us - target
        x = dt / tstar
        up_n, us_n = np.empty_like(up), np.empty_like(us)
        for i in (0, 2):
            phi_pp, phi_ps, phi_ss, m_pp, m_sp, m_ss = self.lookup(self.horizontal, x[:, i]).T
            up_n[:, i] = v[:, i] + phi_pp * dp[:, i] + phi_ps * ds[:, i] + bdiff[:, i] * (m_pp * z[:, i])
            us_n[:, i] = target[:, i] + phi_ss * ds[:, i] + bdiff[:, i] * (m_sp * z[:, i] + m_ss * z[:, 3 + i])
        frozen = (phase == wt.SWEEP) | (phase == wt.EJECTION)
        c = np.where(frozen[:, None], self.row_frozen, self.row_lag)
        col = {name: c[:, j] for j, name in enumerate(PACKED)}
        z1, z2, z3 = z[:, 1], z[:, 4], z[:, 6]
        b1, dp1, ds1 = bdiff[:, 1], dp[:, 1], ds[:, 1]
        up_n[:, 1] = v[:, 1] + col["phi_pp"] * dp1 + col["phi_ps"] * ds1 + b1 * (col["l_px"] * z3 + col["l_pp"] * z1)
        us_n[:, 1] = (target[:, 1] + col["phi_ss"] * ds1
                      + b1 * (col["l_sx"] * z3 + col["l_sp"] * z1 + col["l_ss"] * z2))
        dy = v[:, 1] * dt + col["phi_xp"] * dp1 + col["phi_xs"] * ds1 + b1 * col["l_xx"] * z3
        if p.diffusivity_plus > 0:
            l11, l21, l22 = self.br
            lu = np.sqrt(l21**2 + l22**2)
            dy = dy + l11 * z[:, 10]
            up_n[:, 0] += lu * z[:, 7]
            up_n[:, 1] += l21 * z[:, 10] + l22 * z[:, 8]
            up_n[:, 2] += lu * z[:, 9]
        y_n = y + dy
        # structures
        below = y_n < interface
        structure = (phase == wt.SWEEP) | (phase == wt.EJECTION)
        rp = np.sqrt(np.pi / 2)
        leave = (phase == wt.INNER) & ~below
        s_in = structure & below
        s_end = structure & ~below & (uni[:, 0] < dt / gm.t_struc)
        d_in = (phase == wt.DIFFUSION) & below
        d_end = (phase == wt.DIFFUSION) & ~below & (uni[:, 0] < dt / gm.t_diff)
        new_struct = np.where(uni[:, 1] < 0.5, wt.SWEEP, wt.EJECTION)
        vs = us_n[:, 1].copy()
        vs = np.where(leave, gm.sigma_diff * rp, vs)
        vs = np.where(s_in & (phase == wt.SWEEP), gm.v_struc, vs)
        vs = np.where(d_in, -gm.sigma_inner * rp, vs)
        vs = np.where(s_end, gm.sigma_diff * z[:, 11], vs)
        vs = np.where(d_end, np.where(new_struct == wt.SWEEP, -gm.v_struc, gm.v_struc), vs)
        ph = np.where(leave, wt.DIFFUSION, phase)
        ph = np.where(s_in | d_in, wt.INNER, ph)
        ph = np.where(s_end, wt.DIFFUSION, ph)
        ph = np.where(d_end, new_struct, ph)
        us_n[:, 1] = vs
        over = y_n > p.y_top
        y_n = np.where(over, 2 * p.y_top - y_n, y_n)
        up_n[over, 1] *= -1
        us_n[over, 1] *= -1
        mirror = np.where(ph == wt.SWEEP, wt.EJECTION, np.where(ph == wt.EJECTION, wt.SWEEP, ph))
        ph = np.where(over, mirror, ph)
        hit = y_n <= p.radius_plus
        rows = np.nonzero(hit)[0]
        if rows.size:
            cand = _candidates(uni[rows, 3], n)
            ok = y_n[cand] >= p.y_ref
            j = cand[np.arange(rows.size), np.argmax(ok, axis=1)]
            y_n[rows], us_n[rows], up_n[rows], ph[rows] = y_n[j], us_n[j], up_n[j], ph[j]
            interface = interface.copy()
            interface[rows] = gm.y_int_min + (gm.y_int_max - gm.y_int_min) * uni[rows, 2]
        y_n = np.clip(y_n, p.radius_plus, p.y_top)
        return (y_n, up_n, us_n, ph, interface), int(np.sum(hit))


def throughput(n=20000, n_steps=200, repeat=5, float32=False, seed=0):
    """Particle-steps per second, JAX against NumPy, interleaved over ``repeat`` runs of
    ``n_steps`` steps of ``n`` particles (tau+ = 10, Sc = 1e4, Re_tau 590, dt+ = 0.1).

    Returns a dict: ``particle_steps_per_s`` and ``numpy_particle_steps_per_s`` (medians),
    ``ratio_vs_numpy`` (median of the per-repeat ratios) with ``ratio_min``,
    ``ratio_max``, ``n``, ``n_steps``, ``dtype``, ``compile_s``, ``repeat``."""
    import jax
    import jax.numpy as jnp

    dt = jnp.float32 if float32 else jnp.float64
    npdt = np.float32 if float32 else np.float64
    p = wt.WallTransport(tau_plus=10.0, diffusivity_plus=1e-4, radius_plus=0.1, dt_plus=0.1,
                         fluid="guingo-minier", re_tau=590)
    run = wt._cached_runner(p, n, 16, jnp.dtype(dt).name, "fast")
    state = wt.init_state(jax.random.PRNGKey(seed), p, n, dt)
    key = jnp.asarray(seed, jnp.uint32)
    one = jnp.asarray(1.0, dt)
    t0 = time.perf_counter()
    jax.block_until_ready(run(state, jnp.arange(n_steps, dtype=jnp.uint32), one, key, True))
    compile_s = time.perf_counter() - t0
    nps = _NumpyStep(p, npdt)
    nstate = tuple(np.asarray(x) for x in (state.y, state.up, state.us, state.phase, state.interface))
    nstate = (nstate[0].astype(npdt), nstate[1].astype(npdt), nstate[2].astype(npdt), nstate[3], nstate[4].astype(npdt))
    rng = np.random.default_rng(seed)
    tj, tn = [], []
    counter = n_steps
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = run(state, jnp.arange(counter, counter + n_steps, dtype=jnp.uint32), one, key, True)
        jax.block_until_ready(out)
        tj.append(time.perf_counter() - t0)
        state = out[0]
        counter += n_steps
        t0 = time.perf_counter()
        for _ in range(n_steps):
            nstate, _ = nps(nstate, rng)
        tn.append(time.perf_counter() - t0)
    tj, tn = np.array(tj), np.array(tn)
    ratios = tn / tj
    return {"n": n, "n_steps": n_steps, "dtype": str(jnp.dtype(dt)), "repeat": repeat, "compile_s": compile_s,
            "particle_steps_per_s": float(n * n_steps / np.median(tj)),
            "numpy_particle_steps_per_s": float(n * n_steps / np.median(tn)),
            "ratio_vs_numpy": float(np.median(ratios)), "ratio_min": float(ratios.min()),
            "ratio_max": float(ratios.max()),
            # same physics: the two ensembles keep the same distribution of heights
            "mean_y_plus_jax": float(np.mean(np.asarray(state.y))), "mean_y_plus_numpy": float(np.mean(nstate[0]))}


def _v_plus(tau_plus, dt_plus, scheme, n, time_plus, seed=0):
    import jax.numpy as jnp

    p = wt.WallTransport(tau_plus=tau_plus, dt_plus=dt_plus, fluid="guingo-minier", scheme=scheme, re_tau=590)
    t0 = time.perf_counter()
    # the Euler step runs without its refusal here (that is what the map shows)
    st, state = wt.run_deposition(seed, p, n, int(round(0.3 * time_plus / dt_plus)), int(round(time_plus / dt_plus)),
                                  dtype=jnp.float64, check_stability=False)
    v, se = (float(x) for x in wt.deposition_velocity(st, p))
    finite = bool(np.all(np.isfinite(np.asarray(state.up))) and np.isfinite(v))
    return v, se, finite, time.perf_counter() - t0


def stability_map(taus=(0.3, 3.0, 30.0), dts=(0.05, 0.2, 0.8, 3.2), n=400, time_plus=400.0):
    """Per scheme, tau+ and dt+: finite or not, and V+ (a coarse run)."""
    out = []
    for scheme in ("exponential", "euler"):
        for tp in taus:
            for d in dts:
                v, se, finite, wall = _v_plus(tp, d, scheme, n, time_plus)
                out.append({"scheme": scheme, "tau_plus": tp, "dt_plus": d, "dt_over_tau_p": d / tp,
                            "finite": finite, "v_plus": v if finite else None, "wall_time_s": wall})
    return out


def work_precision(tau_plus=10.0, dts=(0.8, 0.4, 0.2, 0.1), ref_dt=0.05, n=1000, time_plus=2000.0):
    """V+ error against wall time per scheme and step; reference: exponential at ref_dt
    (its standard error is the floor of every error)."""
    vref, se_ref, _, _ = _v_plus(tau_plus, ref_dt, "exponential", n, time_plus, seed=1)
    out = {"tau_plus": tau_plus, "reference_dt_plus": ref_dt, "reference_v_plus": vref,
           "reference_v_plus_se": se_ref, "points": []}
    for scheme in ("exponential", "euler"):
        for d in dts:
            v, se, finite, wall = _v_plus(tau_plus, d, scheme, n, time_plus)
            out["points"].append({"scheme": scheme, "dt_plus": d, "v_plus": v if finite else None,
                                  "v_plus_se": se if finite else None,
                                  "relative_error": abs(v / vref - 1.0) if finite else None, "wall_time_s": wall})
    return out


def plot(result, path):
    """Work-precision chart (PNG)."""
    from ..io import atomic_savefig
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wp = result["work_precision"]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for scheme, m in (("exponential", "o-"), ("euler", "s--")):
        pts = [q for q in wp["points"] if q["scheme"] == scheme and q["relative_error"] is not None]
        if pts:
            ax.plot([q["wall_time_s"] for q in pts], [max(q["relative_error"], 1e-4) for q in pts], m, label=scheme)
            for q in pts:
                ax.annotate(f"dt+={q['dt_plus']:g}", (q["wall_time_s"], max(q["relative_error"], 1e-4)), fontsize=7)
    ax.axhline(wp["reference_v_plus_se"] / wp["reference_v_plus"], color="k", lw=0.8, ls=":",
               label="statistical floor")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(f"relative error of V+ at tau+ = {wp['tau_plus']:g}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)
    return path


def run_turbulent_bench(n=20000, n_steps=200, repeat=5, float32=False, small=False, maps=True):
    """The whole benchmark: ``throughput`` (the contract keys at top level too),
    ``stability_map``, ``work_precision`` (``maps=False`` skips both) and ``machine``."""
    import jax

    tp = throughput(n=2000 if small else n, n_steps=50 if small else n_steps, repeat=3 if small else repeat,
                    float32=float32)
    res = dict(tp)
    res["throughput"] = tp
    if maps:
        res["stability_map"] = stability_map(n=200 if small else 400, time_plus=100.0 if small else 400.0)
        res["work_precision"] = (work_precision(n=200, time_plus=200.0, dts=(0.4, 0.2), ref_dt=0.1) if small
                                 else work_precision())
    res["machine"] = (f"{platform.machine()} {platform.processor() or ''} {jax.devices()[0].platform}, "
                      f"{__import__('os').cpu_count()} CPUs, python {platform.python_version()}, jax {jax.__version__}")
    return res
