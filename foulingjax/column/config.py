"""TOML-configured curve fits (``foulingjax fit CONFIG.toml`` with ``kind =
"column_curves"``) and their result files (read back by ``foulingjax predict``)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .curves import load_curves
from .fit import CurveObjective, column_metrics, fit_physical
from .models import OPTIONAL_PARAMETERS, PHYSICAL_PARAMETERS, PhysicalNumerics

#: Every parameter a curve-fit config may name: the shipped model's and the optional terms.
ALL_PARAMETERS = {**PHYSICAL_PARAMETERS, **OPTIONAL_PARAMETERS}

__all__ = ["is_curve_config", "run_curve_fit", "curve_fit_summary", "plot_curve_fit", "curve_fit_extra",
           "ALL_PARAMETERS"]


def is_curve_config(text):
    """True for a config whose top-level ``kind`` is ``column_curves``."""
    try:
        return tomllib.loads(text).get("kind") == "column_curves"
    except tomllib.TOMLDecodeError:
        return False


def _numerics(cfg):
    n = cfg.get("numerics", {})
    checks = (("n_classes", 5, 1, 40), ("realizations", 4, 1, 256), ("points", 80, 20, 5000), ("seed", 0, 0, 2**31 - 1),
              ("k_max", 128, 8, 1024), ("n_window", 16, 1, 1024))
    vals = {}
    for key, default, lo, hi in checks:
        v = n.get(key, default)
        if not (isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi):
            raise ValueError(f"[numerics] {key} must be an integer in [{lo}, {hi}]; got {v!r}")
        vals[key] = v
    if vals["n_window"] > vals["k_max"] + 1:
        raise ValueError(f"[numerics] n_window must be at most k_max + 1 = {vals['k_max'] + 1}; got {vals['n_window']}")
    taper = n.get("taper", 3.0)
    if not (isinstance(taper, (int, float)) and not isinstance(taper, bool) and 0 <= taper <= 0.5 * (vals["n_window"] - 1)):
        raise ValueError(f"[numerics] taper must be a number in [0, (n_window - 1)/2]; got {taper!r}")
    return PhysicalNumerics(taper=float(taper), **vals)


PRECISIONS = ("float64", "float32")


def curve_precision(cfg):
    """The floating-point precision a curve-fit config declares (``[numerics] precision``,
    ``"float64"`` by default; ``"float32"`` halves the cost of an evaluation, for runs
    whose Monte Carlo scatter, a few in chi2, dwarfs single-precision round-off).

    Raises:
        ValueError: naming the allowed values and the value given.
    """
    v = cfg.get("numerics", {}).get("precision", "float64")
    if v not in PRECISIONS:
        raise ValueError(f"[numerics] precision must be one of {', '.join(PRECISIONS)}; got {v!r}")
    return v


def load_curve_fit(config_path, text=None):
    """(objective, numerics, fixed, start, maxiter, cfg) from a config (validated)."""
    text = Path(config_path).read_text() if text is None else text
    cfg = tomllib.loads(text)
    data = cfg.get("data", {})
    path = data.get("file")
    if path is not None:
        p = Path(config_path).parent / path
        path = p if p.is_file() else None   # the packaged copy otherwise
    cols = load_curves(path, **data.get("select", {}))
    if not cols:
        raise ValueError(f"[data] select {data.get('select')} matches no column")
    ob = cfg.get("objective", {})
    sig = {k: float(ob.get(k, d)) for k, d in (("sigma_btec", 0.25), ("sigma_rp", 0.2),
                                                 ("sigma_c0_log10", math.log10(2.0)))}
    for k, v in sig.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"[objective] {k} must be > 0 (log10), got {v!r}")
    curve_precision(cfg)
    n_cells = int(cfg.get("numerics", {}).get("n_cells", 100))
    obj = CurveObjective(cols, sigma_btec=sig["sigma_btec"], sigma_rp=sig["sigma_rp"],
                         sigma_c0=sig["sigma_c0_log10"], n_cells=n_cells)
    fixed, start = _parameters(cfg)
    return obj, _numerics(cfg), fixed, start, int(cfg.get("numerics", {}).get("maxiter", 25)), cfg


def _parameters(cfg):
    """(fixed, start) from the config's [parameters] tables, validated: a name of the
    shipped model or of an optional term (:data:`ALL_PARAMETERS`), a finite ``value``
    inside the parameter's range, ``fixed`` a boolean."""
    fixed, start = {}, {}
    for name, spec in cfg.get("parameters", {}).items():
        if name not in ALL_PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}; known: {', '.join(PHYSICAL_PARAMETERS)} and the "
                             f"optional terms {', '.join(OPTIONAL_PARAMETERS)}")
        if not isinstance(spec, dict):
            raise ValueError(f"[parameters.{name}] must be a table (value = ..., fixed = ...); got {spec!r}")
        if not isinstance(spec.get("fixed", False), bool):
            raise ValueError(f"[parameters.{name}] fixed must be true or false; got {spec['fixed']!r}")
        if spec.get("fixed", False) and "value" not in spec:
            raise ValueError(f"[parameters.{name}] fixed = true needs a value")
        if "value" in spec:
            lo, hi = ALL_PARAMETERS[name][1:3]
            v = spec["value"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= float(v) <= hi):
                raise ValueError(f"[parameters.{name}] value must be a number in [{lo:g}, {hi:g}]; got {v!r}")
            (fixed if spec.get("fixed", False) else start)[name] = float(v)
        elif name in OPTIONAL_PARAMETERS:
            start[name] = float(OPTIONAL_PARAMETERS[name][0])     # named: fitted from its default start
    return fixed, start


def curve_fit_extra(cfg):
    """The optional terms (:data:`~foulingjax.column.models.OPTIONAL_PARAMETERS`) a config
    fits: those it names without ``fixed = true`` (a fixed one is held at its value)."""
    return tuple(k for k, spec in cfg.get("parameters", {}).items()
                 if k in OPTIONAL_PARAMETERS and not (isinstance(spec, dict) and spec.get("fixed", False)))


def curve_fit_free(config_path, text=None):
    """The names of the parameters a curve-fit config leaves free (the candidates of
    ``--profile``), read without building the objective."""
    text = Path(config_path).read_text() if text is None else text
    cfg = tomllib.loads(text)
    held = {k for k, spec in cfg.get("parameters", {}).items() if isinstance(spec, dict) and spec.get("fixed")}
    return [k for k in PHYSICAL_PARAMETERS if k not in held] + list(curve_fit_extra(cfg))


def run_curve_fit(config_path, maxiter=None, text=None, profile=(), profile_points=5, progress=None,
                  profile_maxiter=4):
    """Run the fit a config declares, in the precision it declares (:func:`curve_precision`);
    returns the result tree for :func:`foulingjax.io.write_h5`.

    Args:
        config_path: the TOML config (``kind = "column_curves"``).
        maxiter: Levenberg-Marquardt iterations (None: the config's).
        text: the config's text (None: read from ``config_path``).
        profile: names of free parameters to profile: ``profile_points`` log-spaced
            values over the parameter's range, each a ``profile_maxiter``-iteration
            warm-started refit of the others (:func:`foulingjax.column.fit.profile_physical`;
            fewer iterations give a higher chi2 at a point, hence a wider interval); the 2-sigma
            interval is where chi2 rises by 4 times max(1, reduced chi2) above its
            minimum (:func:`foulingjax.column.fit.profile_interval`), stored in the
            tree's ``profile_intervals``.
        profile_points: points per profile (at least 3).
        progress: optional callback progress(name, value, chi2) after each profile point.
        profile_maxiter: Levenberg-Marquardt iterations per profile point (1 to 50).

    Raises:
        ValueError: a profiled name that is not a free parameter, fewer than 3 points,
            or a precision other than float64 and float32.
    """
    text = Path(config_path).read_text() if text is None else text
    if not (isinstance(profile_maxiter, int) and 1 <= profile_maxiter <= 50):
        raise ValueError(f"profile_maxiter must be an integer in [1, 50]; got {profile_maxiter!r}")
    precision = curve_precision(tomllib.loads(text))
    with jax.enable_x64(precision == "float64"):
        tree = _run_curve_fit(config_path, maxiter, text, profile, profile_points, progress, profile_maxiter)
    tree["precision"] = precision
    return tree


def _run_curve_fit(config_path, maxiter, text, profile, profile_points, progress, profile_maxiter):
    free = curve_fit_free(config_path, text)
    for name in profile:
        if name not in free:
            raise ValueError(f"--profile must name free parameters of the curve fit ({', '.join(free)}); got {name!r}")
    if profile and not (isinstance(profile_points, int) and 3 <= profile_points <= 50):
        raise ValueError(f"profile_points must be an integer in [3, 50]; got {profile_points!r}")
    obj, num, fixed, start, mi, cfg = load_curve_fit(config_path, text)
    extra = curve_fit_extra(cfg)
    res = fit_physical(obj, start=start, fixed=fixed, numerics=num, maxiter=mi if maxiter is None else maxiter,
                       extra=extra)
    tree = run_curve_fit_tree(obj, num, res, fixed, cfg, config_path, text)
    if profile:
        from .fit import profile_interval, profile_physical

        level = 4.0 * max(res["reduced_chi2"], 1.0)
        tree["profile_intervals"] = {}
        for name in profile:
            lo, hi = ALL_PARAMETERS[name][1:3]
            grid = np.geomspace(lo * 1.05, hi / 1.05, profile_points)
            pr = profile_physical(obj, name, grid, res, numerics=num, maxiter=profile_maxiter, fixed=fixed,
                                  progress=progress, extra=extra)
            tree["profile_intervals"][name] = {"values": np.asarray(pr["values"]), "chi2": np.asarray(pr["chi2"]),
                                               "fits": pr["fits"], "level": level}
        # a profile point below the fit: Levenberg-Marquardt stopped in another valley;
        # re-fit once from the best point and read the intervals about the lower minimum
        pts = [(c, f) for p in tree["profile_intervals"].values() for c, f in zip(p["chi2"], p["fits"])
               if f is not None and np.isfinite(c)]
        c_best, f_best = min(pts, key=lambda t: t[0]) if pts else (np.inf, None)
        if c_best < res["chi2"] - 1.0:
            res2 = fit_physical(obj, start={k: x for k, x in f_best.items() if k not in fixed}, fixed=fixed,
                                numerics=num, maxiter=mi if maxiter is None else maxiter, extra=extra)
            if res2["chi2"] < res["chi2"]:
                tree["first_fit"] = {"chi2": res["chi2"], "values": res["values"]}
                profile_only = {k: v for k, v in tree["profile_intervals"].items()}
                tree.update(run_curve_fit_tree(obj, num, res2, fixed, cfg, config_path, text))
                tree["profile_intervals"] = profile_only
                tree["wall_time_s"] += res["wall_time_s"]
                tree["n_evaluations"] += res["n_evaluations"]
                res = res2
        for name, p in tree["profile_intervals"].items():
            lo, hi = ALL_PARAMETERS[name][1:3]
            a, b, a_b, b_b = profile_interval(p["values"], p["chi2"], res["values"][name], res["chi2"], p["level"],
                                              lo, hi)
            p.update(lower=a, upper=b, lower_at_bound=a_b, upper_at_bound=b_b)
            del p["fits"]
    return tree


def run_curve_fit_tree(obj, num, res, fixed, cfg, config_path, text):
    """The result tree of a curve fit ``res`` (:func:`foulingjax.column.fit.fit_physical`):
    parameters with their Gauss-Newton intervals, metrics and curves per column."""
    v = {k: jnp.asarray(x) for k, x in res["values"].items()}
    curves = obj.compiled_curves_physical(num)(v)
    metrics = [column_metrics(obj, i, b, r) for i, (b, r) in enumerate(curves)]
    sd = np.sqrt(np.clip(np.diag(res["covariance_log"]), 0, None))
    params = {}
    for k, name in enumerate(res["free"]):
        val = res["values"][name]
        lo, hi = ALL_PARAMETERS[name][1:3]
        if name in res["not_constrained"]:
            # the data do not see this parameter: the interval is its whole range
            params[name] = {"value": val, "lower": lo, "upper": hi, "unit": ALL_PARAMETERS[name][3],
                            "sd_ln": float("inf"), "identified": False, "fixed": False}
            continue
        if name in res["at_bounds"]:
            # driven onto a bound: no Gauss-Newton interval (the slope of the transform is 0)
            params[name] = {"value": val, "lower": val, "upper": val, "unit": ALL_PARAMETERS[name][3],
                            "sd_ln": float("nan"), "identified": False, "fixed": False, "at_bound": True}
            continue
        # the Gauss-Newton interval, within the parameter's range
        params[name] = {"value": val, "lower": float(max(val * math.exp(-2 * sd[k]), lo)),
                        "upper": float(min(val * math.exp(2 * sd[k]), hi)), "unit": ALL_PARAMETERS[name][3],
                        "sd_ln": float(sd[k]), "identified": bool(sd[k] < math.log(10.0) / 2), "fixed": False}
    for name, val in fixed.items():
        params[name] = {"value": val, "lower": val, "upper": val, "unit": ALL_PARAMETERS[name][3],
                        "sd_ln": 0.0, "identified": False, "fixed": True}
    return {"kind": "column_curves", "name": cfg.get("name", "column_curves"), "config_path": str(config_path),
            "config_text": text, "parameters": params, "values": res["values"], "chi2": res["chi2"],
            "reduced_chi2": res["reduced_chi2"], "n_data": res["n_data"], "converged": res["converged"],
            "n_evaluations": res["n_evaluations"], "iterations": res["iterations"],
            "wall_time_s": res["wall_time_s"], "covariance_log": res["covariance_log"],
            "free": res["free"], "metrics": metrics,
            "curves": {obj.cols[i].column_id: {"btec_pv": np.asarray(obj.arr["pv"][i]),
                                               "btec_model": np.asarray(b), "btec_data": np.asarray(obj.arr["btec"][i]),
                                               "rp_model": np.asarray(r), "rp_data": np.asarray(obj.arr["rp"][i])}
                       for i, (b, r) in enumerate(curves)}}


def curve_fit_summary(tree, result_file):
    """The CLI's JSON summary of a curve fit."""
    return {"parameters": {k: {kk: v[kk] for kk in ("value", "lower", "upper", "unit", "identified", "fixed")}
                           | {"at_bound": bool(v.get("at_bound", False))} for k, v in tree["parameters"].items()},
            "reduced_chi2": tree["reduced_chi2"], "converged": bool(tree["converged"]),
            "n_evaluations": int(tree["n_evaluations"]), "wall_time_s": float(tree["wall_time_s"]),
            "result_file": result_file, "metrics": tree["metrics"],
            "precision": str(tree.get("precision", "float64"))} | (
        {"profile_intervals": {k: {kk: v[kk] for kk in ("lower", "upper", "lower_at_bound", "upper_at_bound")}
                               for k, v in tree["profile_intervals"].items()}}
        if "profile_intervals" in tree else {})


def plot_curve_fit(tree, path):
    """BTEC and RP, data and model, one panel pair per column."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .curves import SEGMENT_MIDS_M

    ids = list(tree["curves"])
    n = len(ids)
    fig, axes = plt.subplots(n, 2, figsize=(8, 1.8 * n), squeeze=False)
    for k, cid in enumerate(ids):
        c = tree["curves"][cid]
        ax = axes[k, 0]
        ax.plot(c["btec_pv"], c["btec_data"], "k.", ms=3)
        ax.plot(c["btec_pv"], c["btec_model"], "C0-")
        ax.set_ylim(-6, 0.3)
        ax.set_ylabel(cid, fontsize=7)
        ax = axes[k, 1]
        ax.plot(SEGMENT_MIDS_M * 100, c["rp_data"], "ko", ms=3)
        ax.plot(SEGMENT_MIDS_M * 100, c["rp_model"], "C0-")
    axes[-1, 0].set_xlabel("pore volumes")
    axes[-1, 1].set_xlabel("depth (cm)")
    axes[0, 0].set_title("log10 C/C0")
    axes[0, 1].set_title("log10 retained per segment")
    fig.tight_layout()
    from ..io import atomic_savefig
    atomic_savefig(fig, path)
    plt.close(fig)
    return path
