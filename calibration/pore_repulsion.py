"""Agbangla et al. (2014) repulsion series: the pore scene at phi_0 = 10 % for a list of
F_pp = F_pw (units of F_h), with the adaptive step (default) or a fixed one, in float32 as
the tests run it. Prints one JSON line per case, as it finishes: the number attached at
V_inj = 0.5 / 1 / 1.5 / 2 / 3, the first capture, k/k0 at the end, the capped share of the
free particle-steps, the smallest step and the mean step over each half volume, and the
wall time.

    python calibration/pore_repulsion.py                     # 0, 10, 30 F_h to V_inj = 3
    python calibration/pore_repulsion.py --f 30 --fixed-dt 0.01 --v-inj-max 2

Minutes per case on a 2-core CPU (adaptive, 10 and 30 F_h: 6-7 min to V_inj = 3).
"""

import argparse
import json


def case(f, v_inj_max, fixed_dt=None, seed=0, n_max=0):
    import numpy as np

    from foulingjax.scenes.pore_clogging import PoreScene, run_pore_clogging

    kw = dict(f_pp=f, f_pw=f, v_inj_max=v_inj_max, seed=seed, n_max=n_max, snapshots=0)
    if fixed_dt is not None:
        kw.update(adaptive_dt=False, dt=fixed_dt)
    r = run_pore_clogging(PoreScene(**kw))
    v, na, dt = r["v_inj"], r["n_attached"], r["dt"]
    at = {f"{x:g}": int(na[min(np.searchsorted(v, x), len(v) - 1)]) for x in (0.5, 1, 1.5, 2, 3)
          if x <= v[-1] + 1e-9}
    mean_dt = {f"{x:g}": float(np.mean(dt[(v > x - 0.5) & (v <= x)]))
               for x in np.arange(0.5, v[-1] + 1e-9, 0.5)}
    return {"f_pp_f_pw": f, "fixed_dt": fixed_dt, "seed": seed, "attached_by_v_inj": at,
            "v_inj_first_capture": r["v_inj_first_capture"], "k_over_k0_end": float(r["k_over_k0"][-1]),
            "n_injected": int(r["n_injected"][-1]), "capped_fraction": r["capped_fraction"],
            "rejected_blocks": r["rejected_blocks"], "dt_min": r["dt_min"], "mean_dt_by_v_inj": mean_dt,
            "mean_coordination": r["mean_coordination"], "wall_time_s": round(r["wall_time_s"], 1)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--f", default="0,10,30", help="comma list of F_pp = F_pw in F_h (default 0,10,30)")
    p.add_argument("--v-inj-max", type=float, default=3.0)
    p.add_argument("--fixed-dt", type=float, default=None, help="a fixed step instead of the adaptive one")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-max", type=int, default=0)
    a = p.parse_args(argv)
    for f in (float(x) for x in a.f.split(",")):
        print(json.dumps(case(f, a.v_inj_max, a.fixed_dt, a.seed, a.n_max)), flush=True)


if __name__ == "__main__":
    main()
