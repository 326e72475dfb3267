"""Synthetic recovery study: N random truths (R_asp, S_cov), each turned
into a noisy synthetic column series (log10 alpha at 10, 20, 35, 50 mM, noise 0.1), fitted,
and checked against the reported 2-sigma intervals of two kinds: Gauss-Newton (quadratic
at the optimum) and profile likelihood (chi2 + 4 along the valley, which follows the
curved R_asp-S_cov trade-off).

    python calibration/synthetic_recovery.py [N]        # default N = 20

Prints one JSON object: the truths, both kinds of intervals, and the coverage fractions
(joint: both parameters inside; for two independent 2-sigma intervals 0.954^2 = 0.91). Each run is
also appended to synthetic_recovery_runs.jsonl as it finishes, so a crash keeps what
was done; compiled code is dropped between fits (jax.clear_caches), which otherwise
grows with every fit until compilation runs out of memory (seen at the 18th fit).
"""

import json
import sys


def main(n=20, seed=0, log="synthetic_recovery_runs.jsonl"):
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from foulingjax.calibrate.column_fit import make_residual_fn, run_column_fit
    from foulingjax.calibrate.demo import demo_problem
    from foulingjax.calibrate.uncertainty import profile_intervals

    rng = np.random.default_rng(seed)
    rows, inside, inside_pl = [], 0, 0
    for k in range(n):
        truth = {"asperity_radius": float(rng.uniform(15e-9, 40e-9)), "coverage": float(rng.uniform(0.01, 0.05))}
        prob, truth = demo_problem(truth=truth, seed=k)
        res, unc, fitted, smooth, (w, draws) = run_column_fit(prob, maxiter=200)
        sz = np.sqrt(np.clip(np.diag(unc.cov_z), 0, None))
        pl = profile_intervals(make_residual_fn(prob, w), prob.pset, res.z, sigma_z=sz, data=draws)
        ok = all(unc.intervals[p][0] <= v <= unc.intervals[p][1] for p, v in truth.items())
        ok_pl = all(pl[p][0] <= v <= pl[p][1] for p, v in truth.items())
        inside += ok
        inside_pl += ok_pl
        rows.append({"truth": truth, "fit": {p: res.values[p] for p in truth}, "intervals": {p: unc.intervals[p] for p in truth},
                     "profile_intervals": {p: pl[p] for p in truth}, "inside_2sigma": ok,
                     "inside_2sigma_profile": ok_pl,
                     "inside_each": {p: bool(unc.intervals[p][0] <= v <= unc.intervals[p][1]) for p, v in truth.items()},
                     "inside_each_profile": {p: bool(pl[p][0] <= v <= pl[p][1]) for p, v in truth.items()},
                     "reduced_chi2": res.reduced_chi2, "converged": res.converged, "message": res.message})
        with open(log, "a") as fh:
            fh.write(json.dumps(rows[-1], default=float) + "\n")
        jax.clear_caches()
        print(f"{k + 1}/{n}: inside GN={ok} profile={ok_pl} chi2_red={res.reduced_chi2:.2f}", file=sys.stderr)
    out = {"n": n, "coverage_2sigma": inside / n, "coverage_2sigma_profile": inside_pl / n,
           "expected_joint_coverage_2sigma": 0.954**2, "runs": rows}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
