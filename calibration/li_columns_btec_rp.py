"""Joint fit of the breakthrough-elution curves and retention profiles of every Li
column (glass and quartz, favourable and unfavourable) with the physical column model
(shared parameters), then the conventional structures fitted column by column with the
same objective; writes the per-column figures as JSON.

Run:  python calibration/li_columns_btec_rp.py [--out results/li_columns_btec_rp.json]
      [--n-cells 100] [--maxiter 25] [--no-structures] [--structures one_site,...]
      [--reuse-physical]

``--reuse-physical`` keeps the physical fit already in ``--out`` and (re)fits only the
structures listed, adding them to the file (and the profiles, with ``--profiles``).

With ``--profiles`` the profile likelihoods follow the fit; where a profile point comes
out more than 1 below the fit (Levenberg-Marquardt stopped in the long curved valley
before the optimum), the fit is restarted once from that point and the profiles are
drawn again about the new optimum; the first fit is kept as ``physical.first_fit``.
"""

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from foulingjax.column.curves import load_curves  # noqa: E402
from foulingjax.column.fit import CurveObjective, column_metrics, fit_physical, fit_structure  # noqa: E402
from foulingjax.column.models import STRUCTURES, PhysicalNumerics  # noqa: E402
from foulingjax.io import write_json  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "li_columns_btec_rp.json"))
    ap.add_argument("--n-cells", type=int, default=100)
    ap.add_argument("--maxiter", type=int, default=25)
    ap.add_argument("--no-structures", action="store_true")
    ap.add_argument("--profiles", default="asperity_radius,coverage",
                    help="comma list of shared parameters to profile ('' for none)")
    ap.add_argument("--profile-points", type=int, default=5)
    ap.add_argument("--start", default=None, help="JSON object of start values")
    ap.add_argument("--fixed", default='{"surface_velocity": 0.05, "p_contact": 1.0, "escape_prefactor": 1e-8}',
                    help="JSON object of parameters held fixed (default: the crawl velocity, 0.05 v, "
                         "p_contact at its upper bound 1, where the free fit puts it, and the escape from the "
                         "secondary well off, 1e-8 /s, which these curves do not require)")
    ap.add_argument("--structures", default=",".join(STRUCTURES),
                    help="comma list of the conventional structures to fit per column")
    ap.add_argument("--reuse-physical", action="store_true",
                    help="keep the physical fit stored in --out; fit only the structures")
    a = ap.parse_args(argv)
    names = [n for n in a.structures.split(",") if n]
    for n in names:
        if n not in STRUCTURES:
            ap.error(f"--structures: unknown structure {n!r}; known: {', '.join(STRUCTURES)}")
    cols = load_curves()
    obj = CurveObjective(cols, n_cells=a.n_cells)
    num = PhysicalNumerics()
    t0 = time.perf_counter()
    import sys

    if a.reuse_physical:
        out = json.loads(Path(a.out).read_text())
        if a.profiles:
            _profiles(obj, num, out["physical"], a, out)
        _fit_structures(obj, cols, names, out, a.out)
        print("total", time.perf_counter() - t0)
        return
    out = _fit_and_store(obj, num, a, json.loads(a.start) if a.start else None)
    if a.profiles:
        _profiles(obj, num, out["physical"], a, out)
        # a profile point below the fit means Levenberg-Marquardt stopped short of the
        # optimum (the valley is long and curved): refit once from the best point, then
        # profile again about the new optimum
        better = _best_profile_point(out)
        if better is not None:
            print(f"a profile point lies {out['physical']['chi2'] - better[0]:.1f} below the fit: refitting from it",
                  file=sys.stderr, flush=True)
            first = {"chi2": out["physical"]["chi2"], "values": out["physical"]["values"]}
            out = _fit_and_store(obj, num, a, {k: x for k, x in better[1].items() if k not in json.loads(a.fixed)})
            out["physical"]["first_fit"] = first
            out.pop("profiles", None)
            _profiles(obj, num, out["physical"], a, out)
    print(json.dumps({k: out["physical"][k] for k in ("values", "chi2", "reduced_chi2", "iterations",
                                                       "wall_time_s")}, indent=1), flush=True)
    if not a.no_structures:
        _fit_structures(obj, cols, names, out, a.out)
    print("total", time.perf_counter() - t0)


def _fit_and_store(obj, num, a, start):
    """Fit the physical model from ``start`` (None: the defaults), add per-column metrics
    and the wall times of one loss and one gradient evaluation, write ``a.out``; returns
    the stored dict."""
    import sys

    res = fit_physical(obj, numerics=num, maxiter=a.maxiter, start=start, fixed=json.loads(a.fixed),
                       progress=lambda it, c: print(f"iteration {it}: chi2 {c:.2f}", file=sys.stderr, flush=True))
    print(json.dumps(res["values"]), file=sys.stderr, flush=True)
    v = {k: jnp.asarray(x) for k, x in res["values"].items()}
    curves = obj.compiled_curves_physical(num)(v)
    metrics = [column_metrics(obj, i, b, r) for i, (b, r) in enumerate(curves)]
    for m, (b, r) in zip(metrics, curves):
        m.update(btec_model=np.asarray(b).tolist(), rp_model=np.asarray(r).tolist())
    out = {"physical": {k: (x.tolist() if isinstance(x, np.ndarray) else x) for k, x in res.items()},
           "physical_metrics": metrics, "n_cells": a.n_cells}
    if Path(a.out).is_file():          # keep the structures of an earlier run
        old = json.loads(Path(a.out).read_text())
        if "structures" in old:
            out["structures"] = old["structures"]
    # forward and gradient wall time of the joint loss
    f = jax.jit(lambda vv: jnp.sum(obj.residuals_physical(vv, num) ** 2))
    g = jax.jit(jax.grad(lambda vv: jnp.sum(obj.residuals_physical(vv, num) ** 2)))
    f(v).block_until_ready(); jax.block_until_ready(g(v))
    ts = time.perf_counter(); f(v).block_until_ready(); out["loss_s"] = time.perf_counter() - ts
    ts = time.perf_counter(); jax.block_until_ready(g(v)); out["grad_s"] = time.perf_counter() - ts
    write_json(a.out, out)
    return out


def _best_profile_point(out, margin=1.0):
    """(chi2, values) of the lowest profile point if it lies more than ``margin`` below
    the fit, else None."""
    best = None
    for prof in out.get("profiles", {}).values():
        for c, vals in zip(prof["chi2"], prof.get("fits", [])):
            if c < out["physical"]["chi2"] - margin and (best is None or c < best[0]):
                best = (c, vals)
    return best


def _profiles(obj, num, best, a, out):
    """Profile likelihoods of the parameters in ``a.profiles`` over their ranges (each
    point re-fits the other free parameters for 4 iterations, warm-started), stored in
    ``out["profiles"]`` and written after each parameter."""
    import sys

    from foulingjax.column.fit import profile_physical
    from foulingjax.column.models import PHYSICAL_PARAMETERS

    held = json.loads(a.fixed)
    out.setdefault("profiles", {})
    for name in a.profiles.split(","):
        lo, hi = PHYSICAL_PARAMETERS[name][1:3]
        grid = np.geomspace(lo * 1.05, hi / 1.05, a.profile_points)
        out["profiles"][name] = profile_physical(
            obj, name, grid, best, numerics=num, maxiter=4, fixed=held,
            progress=lambda n, g, c: print(f"profile {n} = {g:.3g}: chi2 {c:.2f}", file=sys.stderr, flush=True))
        write_json(a.out, out)


def _fit_structures(obj, cols, names, out, path):
    """Fit each structure of ``names`` to every column alone; store them in ``out``
    (written to ``path`` after each structure)."""
    out.setdefault("structures", {})
    for name in names:
        t = time.perf_counter()
        rows = []
        for i in range(len(cols)):
            vals, chi2 = fit_structure(obj, name, i)
            b, r = obj.curves_structure(name, {k: jnp.asarray(x) for k, x in vals.items()}, i)
            m = column_metrics(obj, i, b, r)
            m.update(chi2=chi2, values=vals, btec_model=np.asarray(b).tolist(), rp_model=np.asarray(r).tolist())
            rows.append(m)
        out["structures"][name] = rows
        write_json(path, out)
        print(name, "done", f"{time.perf_counter() - t:.0f} s", flush=True)


if __name__ == "__main__":
    main()
