"""Which terms of the physical column model the Li curves require: each term is switched
off in turn (its parameter held at the value that removes it) and the shared parameters
re-fitted to the breakthrough-elution curves and retention profiles of all 18 columns,
warm-started from the full fit; the loss in fit is then judged by a likelihood-ratio
test and by information criteria.

The objective's chi2 is a weighted sum of squares whose reduced value at the full fit
is above 1 (the error model understates the scatter between replicates), so the
likelihood-ratio statistic is also given scaled by the full fit's reduced chi2 (the
quasi-likelihood form): a term is required when the scaled statistic exceeds 3.84
(chi2, 1 degree of freedom, 5 %; conservative where the held value is a bound, for
which the reference is the 50:50 mixture of chi2_0 and chi2_1, 2.71). AIC = chi2_s + 2 p
and BIC = chi2_s + p ln n on the scaled chi2.

The other way round, ``--extend`` adds each optional term of the model
(``OPTIONAL_PARAMETERS``: terms outside the shipped model) to the full fit in turn and
re-fits (``--extend-maxiter`` iterations, from the full fit and the term's start value);
the gain in fit is judged by the same statistics, and the unfavourable columns' figures
(RP shape, peaks, classification) are stored beside it.

Run:  python calibration/li_columns_terms.py [--maxiter 8] [--terms p_crawl,...]
      [--extend contact_width,...] [--extend-maxiter 25] [--extend-start '{"same_grain": 0.3}']
      [--full results/li_columns_btec_rp.json] [--out results/li_columns_terms.json]
Writes calibration/results/li_columns_terms.json (``--extend`` alone: its
``extensions``, keeping the terms already stored there). A term whose parameter the full fit
holds (a term already dropped) cannot be tested against it: give ``--full`` the results
of a fit with that parameter free.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

from foulingjax.column.curves import load_curves  # noqa: E402
from foulingjax.column.fit import CurveObjective, column_metrics, fit_physical, summarize_metrics  # noqa: E402
from foulingjax.column.models import OPTIONAL_PARAMETERS, PhysicalNumerics  # noqa: E402
from foulingjax.io import write_json  # noqa: E402

# the value of each parameter that switches its term off (its lower bound, where the
# term's rate or width vanishes against the others)
OFF = {
    "contact_threshold": ("depth dependence of holding at grain contacts (every contact holds)", 0.01),
    "p_crawl": ("the crawl state (no slow grain-surface transport)", 1e-6),
    "zeta_spread": ("charge heterogeneity between particles", 0.01),
    "escape_prefactor": ("release from the secondary minimum", 1e-8),
    "coverage": ("surface roughness (nearly smooth collector)", 1e-4),
    "fast_fraction": ("a fast fraction of the colloids that attaches at every collision", 1e-6),
}

HERE = Path(__file__).parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maxiter", type=int, default=8)
    ap.add_argument("--terms", default=None, help=f"comma list of terms to switch off, each in turn (default: "
                    f"{', '.join(OFF)}; none with --extend)")
    ap.add_argument("--extend", default="", help="comma list of optional terms to add to the full fit, each in turn "
                    f"({', '.join(OPTIONAL_PARAMETERS)}); with --extend, --terms defaults to none")
    ap.add_argument("--extend-maxiter", type=int, default=25)
    ap.add_argument("--extend-start", default="{}", help="JSON object of start values of the added terms "
                    "(default: those of OPTIONAL_PARAMETERS)")
    ap.add_argument("--n-cells", type=int, default=100)
    ap.add_argument("--out", default=str(HERE / "results" / "li_columns_terms.json"))
    ap.add_argument("--full", default=str(HERE / "results" / "li_columns_btec_rp.json"),
                    help="results JSON of the full fit the terms are tested against")
    a = ap.parse_args(argv)
    extend = [t for t in a.extend.split(",") if t]
    for name in extend:
        if name not in OPTIONAL_PARAMETERS:
            ap.error(f"--extend: unknown optional term {name!r}; known: {', '.join(OPTIONAL_PARAMETERS)}")
    try:
        starts = json.loads(a.extend_start)
    except json.JSONDecodeError as e:
        ap.error(f"--extend-start must be a JSON object; got {a.extend_start!r} ({e})")
    if not isinstance(starts, dict) or not all(k in extend for k in starts):
        ap.error(f"--extend-start must be a JSON object whose keys are among --extend ({', '.join(extend)}); "
                 f"got {a.extend_start!r}")
    if a.terms is None:
        a.terms = "" if extend else ",".join(OFF)
    terms = [t for t in a.terms.split(",") if t]
    full = json.loads(Path(a.full).read_text())["physical"]
    for name in terms:
        if name not in OFF:
            ap.error(f"--terms: unknown term {name!r}; known: {', '.join(OFF)}")
        if name not in full["free"]:
            ap.error(f"--terms: {name} is held in the full fit of {a.full}; test it against a fit where it is free "
                     "(--full)")
    obj = CurveObjective(load_curves(), n_cells=a.n_cells)
    num = PhysicalNumerics()
    # parameters held fixed in the full fit stay fixed in every constrained fit
    held = {k: x for k, x in full["values"].items() if k not in full["free"]}
    n, p_full = full["n_data"], len(full["free"])
    # the full fit's chi2 at this grid, recomputed so that both sides use the same code
    v = {k: jnp.asarray(x) for k, x in full["values"].items()}
    chi2_full = float(jnp.sum(obj.residuals_physical(v, num) ** 2))
    scale = max(chi2_full / (n - p_full), 1.0)
    rows = []
    out = {"full": {"values": full["values"], "chi2": chi2_full, "n_data": n, "n_parameters": p_full,
                    "reduced_chi2": chi2_full / (n - p_full)}, "terms": rows, "maxiter": a.maxiter}
    if not terms and Path(a.out).is_file():   # --extend alone: keep the stored terms
        old = json.loads(Path(a.out).read_text())
        out.update({k: old[k] for k in ("terms", "maxiter") if k in old})
        rows = out["terms"]
        out.setdefault("extensions", old.get("extensions", []))
    for name in terms:
        what, off = OFF[name]
        t0 = time.perf_counter()
        # the term's parameter held at its off value inside the full fit's free set: one
        # compilation serves every term
        r = fit_physical(obj, start={**{k: x for k, x in full["values"].items() if k not in held}, name: off},
                         fixed=held, hold=(name,), numerics=num, maxiter=a.maxiter,
                         progress=lambda it, c: print(f"{name} off, iteration {it}: chi2 {c:.2f}", file=sys.stderr,
                                                      flush=True))
        d = r["chi2"] - chi2_full
        ds = d / scale
        rows.append({"term": name, "what": what, "held_at": off, "chi2": r["chi2"], "delta_chi2": d,
                     "delta_chi2_scaled": ds, "required": bool(ds > 3.84),
                     "delta_aic": ds - 2.0, "delta_bic": ds - math.log(n), "iterations": r["iterations"],
                     "converged": r["converged"], "values": r["values"], "wall_time_s": time.perf_counter() - t0})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        write_json(a.out, out)
    if extend:
        fav = [c.favourable for c in obj.cols]
        ext = [e for e in out.get("extensions", []) if e["term"] not in extend]
        out["extensions"] = ext
        for name in extend:
            t0 = time.perf_counter()
            first = {k: x for k, x in full["values"].items() if k not in held}
            first.update({k: float(x) for k, x in starts.items() if k == name})
            r = fit_physical(obj, start=first, fixed=held,
                             extra=(name,), numerics=num, maxiter=a.extend_maxiter,
                             progress=lambda it, c: print(f"{name} added, iteration {it}: chi2 {c:.2f}",
                                                          file=sys.stderr, flush=True))
            vv = {k: jnp.asarray(x) for k, x in r["values"].items()}
            curves = obj.compiled_curves_physical(num)(vv)
            summary = summarize_metrics([column_metrics(obj, i, b, rp) for i, (b, rp) in enumerate(curves)], fav)
            d = chi2_full - r["chi2"]
            ds = d / scale
            ext.append({"term": name, "what": OPTIONAL_PARAMETERS[name][4], "value": r["values"][name],
                        "chi2": r["chi2"], "delta_chi2": d, "delta_chi2_scaled": ds, "required": bool(ds > 3.84),
                        "delta_aic": ds - 2.0, "delta_bic": ds - math.log(n), "iterations": r["iterations"],
                        "converged": r["converged"], "at_bounds": r["at_bounds"], "values": r["values"],
                        "unfavourable": summary, "wall_time_s": time.perf_counter() - t0})
            print(json.dumps(ext[-1]), file=sys.stderr, flush=True)
            write_json(a.out, out)
    write_json(a.out, out)
    print(f"{'term':18s} {'delta chi2':>11s} {'scaled':>8s} {'dAIC':>8s} {'dBIC':>8s}  required")
    for row in rows:
        print(f"{row['term']:18s} {row['delta_chi2']:11.1f} {row['delta_chi2_scaled']:8.1f} {row['delta_aic']:8.1f} "
              f"{row['delta_bic']:8.1f}  {'yes' if row['required'] else 'no'}")
    for row in out.get("extensions", []):
        u = row["unfavourable"]
        print(f"+{row['term']:17s} {row['delta_chi2']:11.1f} {row['delta_chi2_scaled']:8.1f} {row['delta_aic']:8.1f} "
              f"{row['delta_bic']:8.1f}  {'yes' if row['required'] else 'no'}  (value {row['value']:.3g}; RP shape "
              f"{u['rp_shape_median']:.3f}/{u['rp_shape_worst']:.3f}, classified {u['classified']}/{u['n_columns']}, "
              f"peaks within 1 cm {len(u['peaks_within_1cm'])}/{u['n_peaked']})")


if __name__ == "__main__":
    main()
