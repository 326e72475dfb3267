"""Agbangla et al. (2014) first capture against the Debye length: the pore scene at
phi_0 = 10 %, F_pp = F_pw (units of F_h), for a list of Debye lengths, each with the force
scale F_h refitted to the paper's sec. 4.3 single-particle statement
(:func:`foulingjax.scenes.pore_clogging.fitted_force_scale`: the critical F_pw on the
pore axis is 30 F_h at U = 1.25). The EDL force is cut at 3 Debye lengths (5 % of its
contact value, as the default 12 a for 4 a), or with ``--cut4`` at a 4 a gap with the
force shifted to vanish there (the paper's "the total interaction force vanishes for
distance longer than 4a"). A particle on the axis of the 8 a pore is 3 a from both pore
walls, so a cut-off below 3 a cannot stop it and the fit fails (it says so: Debye 1 a).

The paper gives the Debye length only through "an interaction distance equal to 4a which
is fixed by choosing the Debye length"; this sweep shows what that choice does to the
first capture and to the amount captured. Prints one JSON line per case as it finishes:
the fitted force scale, the first capture, the number attached by V_inj = 0.5 / 1 /
1.5 / 2 / 2.5 / 3, k/k0 at 1 / 2 / 3, the coordination of the deposit and where it sits.
The adhesive reference (F = 0) does not depend on the Debye length and is run once per
draw.

    python calibration/pore_debye.py                          # 1, 1.5, 2, 3 a; 10 F_h; draws 0-2
    python calibration/pore_debye.py --debye 2 --f 10,30 --seeds 0
    python calibration/pore_debye.py --debye 4 --cut4         # the shifted 4 a cut

About 1-1.5 min per repulsive case with Debye lengths up to 3 a on a 2-core CPU (the
default 4 a with its 12 a cut-off: 5-7 min, calibration/pore_repulsion.py).
"""

import argparse
import json


def _summary(r):
    import numpy as np

    v, na, k = r["v_inj"], r["n_attached"], r["k_over_k0"]

    def at(arr, x):
        return arr[min(np.searchsorted(v, x), len(v) - 1)]

    h = np.asarray(r["coordination_histogram"])
    return {"v_inj_first_capture": r["v_inj_first_capture"],
            "attached_by_v_inj": {f"{x:g}": int(at(na, x)) for x in (0.5, 1, 1.5, 2, 2.5, 3, 4, 4.5)
                                  if x <= v[-1] + 1e-9},
            "k_over_k0_at": {f"{x:g}": round(float(at(k, x)), 3) for x in (1, 2, 3, 4, 4.5) if x <= v[-1] + 1e-9},
            "mean_coordination": r["mean_coordination"],
            "share_3_or_more_bonds": round(float(h[3:].sum() / max(h.sum(), 1)), 3),
            "deposit_regions": r["deposit_regions"], "wall_time_s": round(r["wall_time_s"], 1)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--debye", default="1,1.5,2,3", help="comma list of Debye lengths in a (default 1,1.5,2,3)")
    p.add_argument("--f", default="10", help="comma list of F_pp = F_pw in F_h (default 10)")
    p.add_argument("--seeds", default="0,1,2", help="comma list of draws (default 0,1,2)")
    p.add_argument("--v-inj-max", type=float, default=3.0)
    p.add_argument("--fluid", choices=("darcy", "stokes"), default="darcy")
    p.add_argument("--cut4", action="store_true", help="cut the EDL force at a 4 a gap, shifted to vanish there")
    p.add_argument("--no-adhesive", action="store_true", help="skip the adhesive reference runs")
    a = p.parse_args(argv)

    import time

    import jax

    jax.config.update("jax_enable_x64", False)  # as the tests and the CLI's default scene run it
    from foulingjax.scenes.pore_clogging import PoreScene, run_pore_clogging

    seeds = [int(x) for x in a.seeds.split(",")]
    base = dict(volume_fraction=0.1, v_inj_max=a.v_inj_max, snapshots=0, fluid=a.fluid)
    if not a.no_adhesive:
        for seed in seeds:
            r = run_pore_clogging(PoreScene(**base, seed=seed))
            print(json.dumps({"debye_length": None, "f_pp_f_pw": 0.0, "seed": seed, **_summary(r)}), flush=True)
    for dl in (float(x) for x in a.debye.split(",")):
        law = dict(debye_length=dl, edl_range=4.0 if a.cut4 else 3.0 * dl, edl_shift=a.cut4)
        t = time.time()
        try:
            fs = PoreScene(**base, **law).f_h()
        except ValueError as e:  # e.g. a cut-off shorter than the 3 a gap on the pore axis: nothing stops it
            print(json.dumps({"debye_length": dl, **law, "force_scale": None, "fit_error": str(e)}), flush=True)
            continue
        fit_s = time.time() - t
        for f in (float(x) for x in a.f.split(",")):
            for seed in seeds:
                r = run_pore_clogging(PoreScene(**base, **law, f_pp=f, f_pw=f, seed=seed, force_scale=fs))
                print(json.dumps({"debye_length": dl, **law, "force_scale": round(fs, 4), "fit_s": round(fit_s, 1),
                                  "f_pp_f_pw": f, "seed": seed, **_summary(r)}), flush=True)


if __name__ == "__main__":
    main()
