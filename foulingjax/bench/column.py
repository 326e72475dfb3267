"""Work-precision chart and stability map of the column solvers (``foulingjax bench column``).

Problem: a 3 PV pulse through a column of Peclet number 150 with reversible attachment
(k_att = 1.5 /PV, k_det = 0.05 /PV) and an irreversible site (0.3 /PV), run to 10 PV, the
protocol of the Johnson-lab columns. Error: the largest absolute error in log10 C/C0
over 1.2-10 PV where C/C0 > 1e-6, and in log10 of the retention profile, against the
split scheme on 1600 cells (itself checked against the method of lines).

Stability map: the split scheme integrates advection by an exact shift, dispersion and
exchange by exact exponentials, so it has no step limit; it is run over cell Peclet
numbers v dx / D and cell Damkohler numbers k dx / v spanning 1e-2..1e2 and checked for a
bounded, non-negative, mass-conserving answer. The explicit method of lines (forward
Euler at a fixed step) is run over the same map at Courant numbers 0.5 and 1: it loses
positivity and boundedness (here: "fails") where dt (2 D / dx^2 + v / dx + k_out) exceeds
1, the limit below which every coefficient of its update is non-negative (reported as
``amplification_bound``; 1.3 k is the total outflow rate of the bulk state here).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from ..column.solver import ColumnSystem, make_grid, segment_integrals, solve_mol, solve_split

__all__ = ["work_precision", "stability_map", "run_column_bench"]


def _system(dispersion=1 / 150.0, k_att=1.5, k_det=0.05, k_irr=0.3):
    return ColumnSystem(jnp.array([1.0, 0.0, 0.0]), jnp.asarray(dispersion),
                        jnp.array([[0.0, k_det, 0.0], [k_att, 0.0, 0.0], [k_irr, 0.0, 0.0]]), None)


def _curves(sol, times):
    seg = segment_integrals(jnp.sum(sol.final[1:], axis=0), np.linspace(0, 1, 11))
    return np.asarray(sol.effluent), np.log10(np.asarray(seg))


def _errors(eff, rp, ref_eff, ref_rp):
    m = ref_eff > 1e-6
    e_b = np.max(np.abs(np.log10(np.maximum(eff[m], 1e-300)) - np.log10(ref_eff[m])))
    return float(e_b), float(np.max(np.abs(rp - ref_rp)))


def _timed(fn, repeats):
    out = fn()
    jax.block_until_ready(out)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return out, float(np.median(ts)), float(np.max(ts) - np.min(ts))


def work_precision(split_cells=(25, 50, 100, 200, 400), mol_cells=(25, 50, 100), mol_rtol=(1e-4, 1e-6),
                   ref_cells=1600, repeats=3):
    """Records {scheme, n_cells, rtol, wall_s, spread_s, err_btec_log10, err_rp_log10}."""
    times = jnp.linspace(1.2, 10.0, 89)
    sys = _system()
    ref = solve_split(sys, make_grid(ref_cells, 3.0, 10.0), times=times)
    ref_eff, ref_rp = _curves(ref, times)
    out = []
    for n in split_cells:
        g = make_grid(n, 3.0, 10.0)
        f = jax.jit(lambda s, g=g: solve_split(s, g, times=times, check=False))
        sol, wall, spread = _timed(lambda: f(sys), repeats)
        eb, er = _errors(*_curves(sol, times), ref_eff, ref_rp)
        out.append(dict(scheme="split", n_cells=n, rtol=None, wall_s=wall, spread_s=spread, err_btec_log10=eb,
                        err_rp_log10=er))
    for n in mol_cells:
        for rtol in mol_rtol:
            g = make_grid(n, 3.0, 10.0)
            f = jax.jit(lambda s, g=g, rtol=rtol: solve_mol(s, g, times, rtol=rtol, atol=rtol * 1e-4, check=False))
            sol, wall, spread = _timed(lambda: f(sys), repeats)
            eb, er = _errors(*_curves(sol, times), ref_eff, ref_rp)
            out.append(dict(scheme="mol-kvaerno5", n_cells=n, rtol=rtol, wall_s=wall, spread_s=spread,
                            err_btec_log10=eb, err_rp_log10=er))
    return out


def _explicit_mol(system, grid, courant):
    """Forward Euler method of lines (central dispersion, upwind advection) at a fixed
    step courant x dx: the scheme the map shows failing."""
    n = grid.n_cells
    dx = grid.dx
    dt = courant * dx
    steps = int(round(grid.total_pv / dt))
    d = system.dispersion
    k = system.rates

    def step(c, i):
        t = i * dt
        cin = jnp.where(t < grid.injection_pv, 1.0, 0.0)
        b = c[0]
        up = jnp.concatenate([cin[None], b[:-1]])
        left = jnp.concatenate([b[:1], b[:-1]])
        right = jnp.concatenate([b[1:], b[-1:]])
        db = -(b - up) / dx + d * (left - 2 * b + right) / dx**2
        kk = k * (1 - jnp.eye(k.shape[0]))
        kk = kk - jnp.diag(jnp.sum(kk, axis=0))
        c = c + dt * (kk @ c)
        c = c.at[0].add(dt * db)
        return c, c[0, -1]

    c, outs = jax.lax.scan(step, jnp.zeros((k.shape[0], n)), jnp.arange(steps))
    return c, outs


def stability_map(peclet_cell=(0.01, 0.1, 1.0, 10.0, 100.0), damkohler_cell=(0.01, 0.1, 1.0, 10.0, 100.0),
                  n_cells=50, courants=(0.5, 1.0)):
    """Records {scheme, courant, peclet_cell, damkohler_cell, stable}: stable means a
    finite, non-negative effluent bounded by 1 and (split) mass conserved to 1e-9."""
    out = []
    g = make_grid(n_cells, 1.0, 3.0)
    for pe in peclet_cell:
        for da in damkohler_cell:
            d = g.dx / pe
            k = da / g.dx
            sys = _system(dispersion=d, k_att=k, k_det=0.1 * k, k_irr=0.2 * k)
            sol = solve_split(sys, g)
            eff = np.asarray(sol.effluent)
            mass = float(sol.eluted + jnp.sum(sol.final) * g.dx)
            ok = bool(np.all(np.isfinite(eff)) and eff.min() >= -1e-12 and eff.max() <= 1 + 1e-9
                      and abs(mass - 1.0) < 1e-9)
            out.append(dict(scheme="split", courant=1.0, peclet_cell=pe, damkohler_cell=da, stable=ok))
            for cr in courants:
                c, outs = _explicit_mol(sys, g, cr)
                e = np.asarray(outs)
                ok = bool(np.all(np.isfinite(e)) and e.min() >= -1e-6 and e.max() <= 1 + 1e-6)
                limit = cr * (2.0 / pe + 1.0 + 1.3 * da)
                out.append(dict(scheme="explicit-euler-mol", courant=cr, peclet_cell=pe, damkohler_cell=da,
                                stable=ok, amplification_bound=float(limit)))
    return out


def run_column_bench(repeats=3, plot=None, small=False):
    """Both parts; with ``plot``, a PNG of the chart and the map. ``small`` trims the
    grids for a quick check."""
    import platform

    wp = work_precision(split_cells=(25, 50, 100) if small else (25, 50, 100, 200, 400),
                        mol_cells=(25,) if small else (25, 50, 100), mol_rtol=(1e-5,) if small else (1e-4, 1e-6),
                        ref_cells=400 if small else 1600, repeats=repeats)
    sm = stability_map(peclet_cell=(0.1, 10.0) if small else (0.01, 0.1, 1.0, 10.0, 100.0),
                       damkohler_cell=(0.1, 10.0) if small else (0.01, 0.1, 1.0, 10.0, 100.0))
    res = {"work_precision": wp, "stability": sm,
           "machine": f"{platform.machine()} {platform.processor() or ''} {jax.devices()[0].device_kind}, "
                      f"{__import__('os').cpu_count()} cpu".strip()}
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..io import atomic_savefig

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        for scheme, mk in (("split", "o-"), ("mol-kvaerno5", "s--")):
            for rtol in sorted({r["rtol"] for r in wp if r["scheme"] == scheme}, key=lambda x: x or 0):
                rs = [r for r in wp if r["scheme"] == scheme and r["rtol"] == rtol]
                lab = scheme + ("" if rtol is None else f" rtol {rtol:g}")
                a1.loglog([r["wall_s"] for r in rs], [max(r["err_btec_log10"], 1e-12) for r in rs], mk, label=lab)
        a1.set_xlabel("wall time (s)")
        a1.set_ylabel("max error in log10 C/C0")
        a1.legend(fontsize=8)
        for r in sm:
            x, y = np.log10(r["peclet_cell"]), np.log10(r["damkohler_cell"])
            off = {"split": -0.15, "explicit-euler-mol": 0.0 if r["courant"] == 0.5 else 0.15}[r["scheme"]]
            a2.plot(x + off, y, "o" if r["stable"] else "x", color={"split": "C0", "explicit-euler-mol": "C3"}[
                r["scheme"]], alpha=1.0 if r["courant"] == 1.0 else 0.6)
        a2.set_xlabel("log10 cell Peclet number")
        a2.set_ylabel("log10 cell Damkohler number")
        a2.set_title("o stable, x failed; blue split, red explicit Euler (Cr 0.5 / 1)", fontsize=8)
        fig.tight_layout()
        atomic_savefig(fig, plot)
        plt.close(fig)
    return res
