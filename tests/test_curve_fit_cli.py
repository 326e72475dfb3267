"""`foulingjax fit` on a column-curves config and `foulingjax predict` on its result, the
way a user runs them (in-process through the console entry point)."""

import json
import math
import re
from pathlib import Path

import pytest

from foulingjax.cli import main
from foulingjax.io import read_h5

ROOT = Path(__file__).resolve().parents[1]

SMALL_CONFIG = """
name = "small_curves"
kind = "column_curves"
[data]
file = "{data}"
select = {{ medium = "glass", velocity_mday = 4.0, chemistry = "{chem}" }}
[objective]
sigma_btec = 0.25
sigma_rp = 0.2
[numerics]
n_cells = 20
n_classes = 3
realizations = 2
points = 60
maxiter = 1
[parameters.peclet]
value = 150.0
fixed = true
"""


def _write_config(tmp_path, chem):
    data = ROOT / "calibration" / "data" / "johnson_columns_li.csv"
    cfg = tmp_path / "small.toml"
    cfg.write_text(SMALL_CONFIG.format(data=data, chem=chem))
    return cfg


# the favourable column alone (glass E) compiles no rough-surface kernel: the small run in
# the default suite; the unfavourable set (L, O, R) is the slow one
@pytest.mark.parametrize("chem, n_cols", [("favorable", 1),
                                          pytest.param("unfavorable", 3, marks=pytest.mark.slow)])
def test_curve_fit_and_predict_commands(tmp_path, capsys, chem, n_cols):
    cfg = _write_config(tmp_path, chem)
    out = tmp_path / "R.h5"
    assert main(["fit", str(cfg), "--out", str(out), "--json", "--profile", "transport_glass"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for k in ("parameters", "reduced_chi2", "converged", "n_evaluations", "wall_time_s", "result_file"):
        assert k in summary
    # the profile interval holds the fitted value (the fit, or its re-fit from a lower
    # profile point, is the minimum the interval is read about)
    pi = summary["profile_intervals"]["transport_glass"]
    assert pi["lower"] <= summary["parameters"]["transport_glass"]["value"] <= pi["upper"]
    assert summary["parameters"]["peclet"]["value"] == 150.0 and summary["parameters"]["peclet"]["fixed"]
    # glass columns only: the quartz transport factor is not seen by the data, so it is
    # not identified and its interval is its whole range (never the zero width of a
    # pseudo-inverse)
    from foulingjax.column.models import PHYSICAL_PARAMETERS
    tq = summary["parameters"]["transport_quartz"]
    assert not tq["identified"] and (tq["lower"], tq["upper"]) == PHYSICAL_PARAMETERS["transport_quartz"][1:3]
    assert all(math.isfinite(p["value"]) for p in summary["parameters"].values())
    assert math.isfinite(summary["reduced_chi2"])
    assert len(summary["metrics"]) == n_cols
    r = read_h5(out)
    assert r["kind"] == "column_curves"
    assert Path(str(out).rsplit(".", 1)[0] + ".png").is_file()

    cond = tmp_path / "c.csv"
    cond.write_text("medium,colloid_um,velocity_mday,IS_mM,C0_per_mL,injection_pv,chemistry\n"
                    "quartz,1.1,4.0,6.0,3.3e6,,favorable\n"
                    "glass,2.0,8.0,20.0,3.0e6,2,favorable\n")
    assert main(["predict", str(out), str(cond), "--json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [x["medium"] for x in recs] == ["quartz", "glass"]
    for x in recs:
        assert x["btec"]["pore_volumes"][0] == 0.0 and x["btec"]["pore_volumes"][-1] == 10.0
        assert len(x["rp"]["depth_m"]) == 10 and len(x["rp"]["log10_retained_per_segment"]) == 10
        assert abs(x["rp"]["depth_m"][0] - 0.01) < 1e-12 and abs(x["rp"]["depth_m"][-1] - 0.19) < 1e-12


@pytest.mark.parametrize("csv_text, match", [
    ("medium,colloid_um,velocity_mday,IS_mM\nglass,1.1,4,6\n", "C0_per_mL"),
    ("medium,colloid_um,velocity_mday,IS_mM,C0_per_mL\nsand,1.1,4,6,3e6\n", "medium"),
    ("medium,colloid_um,velocity_mday,IS_mM,C0_per_mL\nglass,1.1,4,-6,3e6\n", "IS_mM"),
    ("medium,colloid_um,velocity_mday,IS_mM,C0_per_mL,injection_pv\nglass,1.1,4,6,3e6,2.987\n", "injection_pv"),
])
def test_predict_refuses_bad_conditions(tmp_path, capsys, csv_text, match):
    # a result file is needed; a tiny one is written by hand (values only)
    from foulingjax.column.models import PHYSICAL_PARAMETERS
    from foulingjax.io import write_h5

    out = tmp_path / "R.h5"
    write_h5(out, {"kind": "column_curves", "config_path": "x.toml",
                   "config_text": "kind = 'column_curves'\n[numerics]\nn_cells = 20\nn_classes = 3\n"
                                  "realizations = 2\npoints = 60\n",
                   "values": {k: v[0] for k, v in PHYSICAL_PARAMETERS.items()}})
    cond = tmp_path / "c.csv"
    cond.write_text(csv_text)
    assert main(["predict", str(out), str(cond), "--json"]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err


@pytest.mark.slow
def test_shipped_curve_config_fits_and_predicts(tmp_path, capsys):
    out = tmp_path / "R.h5"
    cfg = ROOT / "calibration" / "li_columns_btec_rp.toml"
    assert main(["fit", str(cfg), "--out", str(out), "--json", "--maxiter", "2"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["metrics"]) == 18
    assert all(math.isfinite(p["value"]) for p in summary["parameters"].values())


def test_run_column_curves_refuses_a_result_that_is_not_a_curve_fit(tmp_path, capsys):
    from foulingjax.io import write_h5

    bad = tmp_path / "other.h5"
    write_h5(bad, {"kind": "resuspension"})
    assert main(["run", "column", "--ionic-strength", "6", "--curves", str(bad), "--out", str(tmp_path / "c.h5")]) == 2
    assert "--curves" in capsys.readouterr().err
    assert main(["run", "column", "--ionic-strength", "6", "--curves", str(tmp_path / "missing.h5"),
                 "--out", str(tmp_path / "c.h5")]) == 2
    assert main(["run", "column", "--ionic-strength", "6", "--curves", str(bad), "--c0", "-1",
                 "--out", str(tmp_path / "c.h5")]) == 2


def test_profile_interval_of_a_parabola():
    # chi2 = ((ln x - ln x0) / s)^2: the 2-sigma profile interval is x0 exp(+-2 s); the
    # log-linear interpolation between grid points of a parabola overestimates the
    # crossing by at most (grid step)^2 / 8 in ln x
    import numpy as np

    from foulingjax.column.fit import profile_interval

    x0, s = 3e-8, 0.4
    grid = np.geomspace(1e-9, 1e-6, 41)
    chi2 = ((np.log(grid) - np.log(x0)) / s) ** 2
    lo, hi, lo_b, hi_b = profile_interval(grid, chi2 + 100.0, x0, 100.0, 4.0, 1e-9, 1e-6)
    step = np.log(grid[1] / grid[0])
    assert not lo_b and not hi_b
    assert abs(np.log(lo / (x0 * np.exp(-2 * s)))) < step**2 and abs(np.log(hi / (x0 * np.exp(2 * s)))) < step**2
    # a side the profile never leaves: the interval runs to the bound, and says so
    lo, hi, lo_b, hi_b = profile_interval(grid, np.minimum(chi2, 2.0), x0, 0.0, 4.0, 1e-9, 1e-6)
    assert lo_b and hi_b and lo == 1e-9 and hi == 1e-6
    # a scaled level (quasi-likelihood, reduced chi2 2.5): the interval widens by sqrt(2.5)
    lo, hi, *_ = profile_interval(grid, chi2, x0, 0.0, 4.0 * 2.5, 1e-9, 1e-6)
    assert abs(np.log(hi / x0) - 2 * s * np.sqrt(2.5)) < step**2


def test_curve_fit_profile_names_are_checked_before_fitting(tmp_path, capsys):
    cfg = _write_config(tmp_path, "favorable")
    assert main(["fit", str(cfg), "--out", str(tmp_path / "R.h5"), "--profile", "peclet"]) == 2
    err = capsys.readouterr().err
    assert "--profile must name free parameters" in err and "peclet" in err and "Traceback" not in err
    assert not (tmp_path / "R.h5").exists()


def test_profile_walks_outwards_from_the_fit(monkeypatch):
    # every profile point is warm-started from its neighbour towards the optimum: the
    # values below the fit in decreasing order, then those above in increasing order,
    # the upward walk starting again at the fit
    import foulingjax.column.fit as cf

    calls = []

    def fake_fit(obj, start=None, fixed=None, numerics=None, maxiter=None, hold=(), extra=()):
        # the profiled parameter is held at its grid value inside the fit's free set
        assert hold == ("coverage",) and "coverage" not in fixed
        g = start["coverage"]
        calls.append((g, start["tag"]))
        return {"chi2": float(np.log(g / 0.05) ** 2), "values": {"coverage": g, "tag": g, "peclet": 1.0}}

    import numpy as np
    monkeypatch.setattr(cf, "fit_physical", fake_fit)
    best = {"values": {"coverage": 0.05, "tag": "fit", "peclet": 1.0}}
    grid = [0.3, 0.001, 0.01, 0.1, 0.03]
    pr = cf.profile_physical(None, "coverage", grid, best, numerics=object(), fixed={"peclet": 1.0})
    assert calls == [(0.03, "fit"), (0.01, 0.03), (0.001, 0.01), (0.1, "fit"), (0.3, 0.1)]
    assert pr["values"] == grid and pr["chi2"][0] == pytest.approx(np.log(6.0) ** 2)
    assert [f["coverage"] for f in pr["fits"]] == grid


def _demo_config():
    import tomllib
    from importlib.resources import files

    return tomllib.loads((files("foulingjax") / "data" / "li_columns_demo.toml").read_text())


def test_demo_holds_the_values_of_the_shipped_joint_fit():
    # `fit --demo` frees R_asp and S_cov and holds every other shared parameter at the
    # value of the full joint fit shipped in calibration/results (stated in its header)
    from pathlib import Path

    from foulingjax.column.config import curve_fit_free

    cfg = _demo_config()
    root = Path(__file__).resolve().parents[1]
    full = json.loads((root / "calibration" / "results" / "li_columns_btec_rp.json").read_text())["physical"]
    held = {k: v["value"] for k, v in cfg["parameters"].items() if v.get("fixed")}
    assert set(held) | {"asperity_radius", "coverage"} == set(full["values"])
    for k, v in held.items():
        assert v == pytest.approx(full["values"][k], rel=1e-3), k
    from importlib.resources import files

    free = curve_fit_free(files("foulingjax") / "data" / "li_columns_demo.toml")
    assert free == ["asperity_radius", "coverage"] and cfg["demo"]["profile"] == free
    # the demo starts away from the full fit's optimum (a fit, not a replay)
    for k in free:
        assert abs(math.log(cfg["parameters"][k]["value"] / full["values"][k])) > math.log(2.0), k


def test_curve_fits_refuse_resume(tmp_path, capsys):
    assert main(["fit", "--demo", "--out", str(tmp_path / "R.h5"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "curve fit" in err and "Traceback" not in err
    assert not (tmp_path / "R.h5").exists()


@pytest.mark.slow
def test_demo_fit_runs_as_a_new_user_runs_it(tmp_path):
    """The README's main job as a new user runs it: R_asp and S_cov fitted to the Li
    column curves from the packaged data, from a start a factor 6 and 2 away from the
    full joint fit; the fit converges, the profile intervals of both hold the demo's own
    value and the full joint fit's (an independent fit with every parameter free, on a
    finer grid in double precision); the BTEC and RP plots are written. (Whether the
    intervals are bounded is what the curves say, not a property of the code: with the
    fast fraction in the model they bound neither parameter, docs/validation.md.)"""
    import subprocess
    import sys
    from pathlib import Path

    p = subprocess.run([sys.executable, "-m", "foulingjax.cli", "fit", "--demo", "--json"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    o = json.loads(p.stdout)
    for k in ("parameters", "reduced_chi2", "converged", "n_evaluations", "wall_time_s", "result_file",
              "profile_intervals", "plot"):
        assert k in o
    assert (tmp_path / "demo_fit.h5").is_file() and (tmp_path / "demo_fit.png").read_bytes()[:4] == b"\x89PNG"
    assert o["converged"]
    root = Path(__file__).resolve().parents[1]
    full = json.loads((root / "calibration" / "results" / "li_columns_btec_rp.json").read_text())["physical"]
    for name in ("asperity_radius", "coverage"):
        pr = o["profile_intervals"][name]
        assert pr["lower"] <= full["values"][name] <= pr["upper"], name
        assert pr["lower"] <= o["parameters"][name]["value"] <= pr["upper"], name
    assert o["parameters"]["surface_velocity"]["fixed"] and o["parameters"]["fast_fraction"]["fixed"]


def test_profile_interval_ends_where_the_model_cannot_be_evaluated():
    # a NaN profile point (beyond the draws' asperity capacity) ends the interval at the
    # last point evaluated, flagged like a bound, instead of being walked through
    import numpy as np

    from foulingjax.column.fit import profile_interval

    grid = np.geomspace(1e-8, 1e-7, 9)
    x0 = 3e-8
    chi2 = 8.0 * np.log(grid / x0) ** 2      # rises by 4 at a factor 2.03 either side
    chi2[:2] = np.nan                          # below 1.8e-8, where chi2 is still below 4
    lo, hi, lo_b, hi_b = profile_interval(grid, chi2, x0, 0.0, 4.0, 1e-9, 1e-6)
    assert lo == pytest.approx(grid[2]) and lo_b
    assert not hi_b and x0 < hi < 1e-7


def test_curve_fit_runs_in_the_precision_its_config_declares(tmp_path, capsys):
    """``[numerics] precision = "float32"`` computes the fit in single precision (the
    stored curves are float32, the summary says so) without touching the caller's
    double-precision setting; any other value is refused, naming the allowed ones,
    before anything compiles."""
    import jax
    import numpy as np

    cfg = _write_config(tmp_path, "favorable")
    cfg.write_text(cfg.read_text().replace("[numerics]\n", '[numerics]\nprecision = "float32"\n'))
    out = tmp_path / "R.h5"
    assert main(["fit", str(cfg), "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["precision"] == "float32"
    curves = read_h5(out)["curves"]
    assert all(np.asarray(c["btec_model"]).dtype == np.float32 for c in curves.values())
    assert jax.config.jax_enable_x64          # the command's own double precision is restored
    cfg.write_text(cfg.read_text().replace('precision = "float32"', 'precision = "float16"'))
    assert main(["fit", str(cfg), "--out", str(tmp_path / "S.h5")]) == 2
    err = capsys.readouterr().err
    assert "precision must be one of float64, float32" in err and "float16" in err and "Traceback" not in err
    assert not (tmp_path / "S.h5").exists()


def test_configs_take_the_optional_terms_and_check_their_values(tmp_path):
    """The optional terms of the column model (``OPTIONAL_PARAMETERS``) are named in a
    config like the shipped ones: free (fitted as extensions, from a given or the
    default start) or fixed; a value outside a term's range, a fixed term without a
    value and an unknown name are refused before anything compiles, naming the
    parameter and its range."""
    import tomllib

    from foulingjax.column.config import _parameters, curve_fit_extra, curve_fit_free
    from foulingjax.column.models import OPTIONAL_PARAMETERS

    cfg = tomllib.loads("""
[parameters.contact_width]
value = 1.5
[parameters.same_grain]
[parameters.fast_zeta_ratio]
value = 0.2
fixed = true
""")
    fixed, start = _parameters(cfg)
    assert fixed == {"fast_zeta_ratio": 0.2}
    assert start == {"contact_width": 1.5, "same_grain": OPTIONAL_PARAMETERS["same_grain"][0]}
    assert curve_fit_extra(cfg) == ("contact_width", "same_grain")
    path = tmp_path / "c.toml"
    path.write_text('kind = "column_curves"\n[parameters.contact_width]\nvalue = 2.0\n')
    assert curve_fit_free(path)[-1] == "contact_width"
    lo, hi = OPTIONAL_PARAMETERS["contact_width"][1:3]
    for text, needle in ((f"[parameters.contact_width]\nvalue = {hi * 2}\n", f"[{lo:g}, {hi:g}]"),
                         ("[parameters.contact_width]\nfixed = true\n", "needs a value"),
                         ("[parameters.contact_width]\nvalue = 1.0\nfixed = 1\n", "true or false"),
                         ("[parameters.width]\nvalue = 1.0\n", "contact_width")):
        with pytest.raises(ValueError, match=re.escape(needle)):
            _parameters(tomllib.loads(text))


def test_curve_fit_frees_an_optional_term_named_in_its_config(tmp_path, capsys):
    """A fit whose config names an optional term fits it beside the shipped ones and
    reports it; on the favourable glass column (no barrier: the holding step never
    acts) the data cannot see the step's width, so it is reported not identified,
    with its whole range as interval."""
    from foulingjax.column.models import OPTIONAL_PARAMETERS

    cfg = _write_config(tmp_path, "favorable")
    cfg.write_text(cfg.read_text() + "[parameters.contact_width]\nvalue = 2.0\n")
    out = tmp_path / "R.h5"
    assert main(["fit", str(cfg), "--out", str(out), "--json"]) == 0
    p = json.loads(capsys.readouterr().out)["parameters"]["contact_width"]
    assert not p["fixed"] and not p["identified"]
    assert (p["lower"], p["upper"]) == OPTIONAL_PARAMETERS["contact_width"][1:3]
    assert "contact_width" in read_h5(out)["values"]


def test_predict_carries_an_optional_term_of_the_result(tmp_path, capsys):
    """``predict`` evaluates the model with every value of the result, optional terms
    included: a result with a wide holding step (contact_width 10 kT) predicts a
    different retention profile at 20 mM on glass (secondary well near the holding
    threshold) than the same result without it (1 kT)."""
    from foulingjax.column.models import PHYSICAL_PARAMETERS
    from foulingjax.io import write_h5

    text = "kind = 'column_curves'\n[numerics]\nn_cells = 20\nn_classes = 3\nrealizations = 2\npoints = 60\n"
    base = {k: v[0] for k, v in PHYSICAL_PARAMETERS.items()}
    cond = tmp_path / "c.csv"
    cond.write_text("medium,colloid_um,velocity_mday,IS_mM,C0_per_mL\nglass,1.1,4.0,20.0,3.3e6\n")
    rp = []
    for extra in ({}, {"contact_width": 10.0}):
        out = tmp_path / f"R{len(extra)}.h5"
        write_h5(out, {"kind": "column_curves", "config_path": "x.toml", "config_text": text,
                       "values": {**base, **extra}})
        assert main(["predict", str(out), str(cond), "--json"]) == 0
        rp.append(json.loads(capsys.readouterr().out)[0]["rp"]["log10_retained_per_segment"])
    assert max(abs(a - b) for a, b in zip(*rp)) > 0.01, rp
