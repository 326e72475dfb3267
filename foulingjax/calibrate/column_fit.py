"""Packed-bed column fits at the attachment level.

Observable for each column condition: the breakthrough plateau

    log10 C/C0 = -(3/2)(1 - f) L alpha eta0 / (d_c ln 10),

with eta0 from Tufenkji-Elimelech (transport, no fitted parameter) and alpha the
rough-surface attachment efficiency E_rough[exp(-E_b/kT)]
(:func:`foulingjax.deposition.attachment_efficiency_rough`). Fitted: R_asp, S_cov, the
Hamaker constant and one scale factor for each measured zeta-potential series (the
zetas measured by the source at each ionic strength, times s_colloid / s_collector),
with Gaussian priors stated in the config.

Secondary-minimum retention (``[model] secondary_minimum = "maxwell"``, with the fitted
parameter ``secondary_retention`` = f_ret): alpha = alpha_p + (1 - alpha_p) f_ret
alpha_sec, alpha_sec the Maxwell capture fraction of the smooth-surface secondary well
(:func:`foulingjax.deposition.secondary_minimum_capture`). Off by default; the results
report the two contributions separately.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..constants import to_kT
from ..deposition import (log_alpha_with_secondary, log_attachment_efficiency_rough,
                          log_secondary_minimum_capture, tufenkji_elimelech_eta0)
from ..interactions.dlvo import find_barrier
from ..interactions.dlvo import DLVOModel, DLVOParams
from ..roughness import RoughDraws, Roughness, count_window, make_draws, mean_asperity_count, poisson_cap
from . import columns
from .datasets import load_dataset, read_config
from .parameters import ParameterSet, parameter_from_spec

__all__ = ["ColumnProblem", "load_column_problem"]

LN10 = math.log(10.0)


@dataclass
class ColumnProblem:
    """A column fit: data, parameters, model choices and numerics (built by :func:`load_column_problem`).

    Attributes:
        name: the fit's name.
        conditions: the fitted column conditions, dicts with ``medium``, ``colloid_um``,
            ``velocity_mday``, ``IS_mM`` (mM), the zeta potentials (mV), ``porosity``,
            ``eta0`` and, with corrected transport, ``eta0_te`` and ``eta0_factor``.
        data: observed log10 alpha per condition, from the log10 C/C0 plateaus.
        sigma: uncertainty of log10 alpha, propagated from the assumed one of log10 C/C0.
        uncertainty_note: how ``sigma`` was obtained.
        pset: the parameters (values, bounds, priors, transforms).
        model: the DLVO laws.
        n_window: minimum number of asperity counts marginalised.
        realizations: surface draws per count.
        points: separations per barrier scan.
        seed: PRNG seed of the master draws.
        provenance: the header lines of the data file.
        config_text: the TOML text the problem was built from.
        predict_conditions: conditions to predict after the fit (completed like ``conditions``).
        secondary_minimum: None or "maxwell" (module docstring).
        transport_factors: (medium, velocity_mday) -> eta0 factor from the favourable
            columns, or None for the Tufenkji & Elimelech (2004) correlation as it stands.
    """

    name: str
    conditions: list          # dicts: medium, colloid_um, velocity_mday, IS_mM, zetas, eta0, ...
    data: np.ndarray          # log10 alpha from the log10 C/C0 plateaus
    sigma: np.ndarray         # uncertainty of log10 alpha (propagated from the assumed one of log10 C/C0)
    uncertainty_note: str
    pset: ParameterSet
    model: DLVOModel
    n_window: int
    realizations: int
    points: int
    seed: int
    provenance: list
    config_text: str
    predict_conditions: list
    secondary_minimum: str | None = None   # None or "maxwell" (module docstring)
    transport_factors: dict | None = None  # (medium, velocity_mday) -> eta0 factor (TRANSPORT_MODELS)
    _master: object = field(default=None, repr=False)

    def draws(self):
        """The master draws, shape (K + 1, M, K) with K from the parameter bounds
        (:meth:`k_max`): every count and slot any fit can visit has its fixed random
        numbers here; :meth:`window` hands out leading sub-blocks of them."""
        if self._master is None:
            k = self.k_max()
            self._master = make_draws(jax.random.PRNGKey(self.seed), (k + 1, self.realizations, max(k, 1)))
        return self._master

    def max_count_mean(self, values, conds=None):
        """Largest Poisson mean asperity count over ``conds`` (default: the fitted
        conditions) at parameter ``values``."""
        conds = self.conditions if conds is None else conds
        rough = Roughness(float(values["asperity_radius"]), float(values["coverage"]))
        return max(float(mean_asperity_count(_params(c, {k: float(x) for k, x in values.items()}), rough))
                   for c in conds)

    def window(self, values, conds=None, margin=4.0):
        """(n_window, lam_covered, draws) for evaluating the observable near ``values``.

        The estimator costs n_window x K barrier scans per condition (K asperity
        slots), so both are sized to the Poisson means the fit is at rather than to
        the widest the bounds allow (which is 10-100x more work): the window holds all
        but 1e-7 of the count mass for any mean up to ``lam_covered = margin * lam_max
        + 1``. The draws are the leading block of the master draws (:meth:`draws`), so
        a count keeps the same random numbers whatever window is used (common random
        numbers across re-sizing). ``numerics.n_window`` in a config is the minimum
        window. :func:`run_column_fit` re-sizes and refits if the optimum leaves the
        covered range."""
        lam_hi = margin * self.max_count_mean(values, conds) + 1.0
        lo, hi = count_window(lam_hi, lam_hi, 1e-7)
        w = max(int(self.n_window), 2 * int(math.ceil(max(lam_hi - lo, hi - lam_hi))) + 2)
        master = self.draws()
        k_master = master.u.shape[0] - 1
        k = min(max(poisson_cap(lam_hi, 1e-7) + 1, int(math.ceil(lam_hi + 0.5 * w)) + 1), k_master)
        w = min(w, k + 1)
        return w, lam_hi, RoughDraws(master.u[: k + 1, :, :k], master.z[: k + 1, :, :k])

    def k_max(self):
        """Slot capacity: the Poisson tail at the largest mean the bounds allow."""
        vals = {p.name: p.value for p in self.pset.parameters}
        r_lo = _bound(self.pset, "asperity_radius", "lower", vals)
        s_hi = _bound(self.pset, "coverage", "upper", vals)
        lam = 0.0
        for c in self.conditions + self.predict_conditions:
            p = _params(c, vals)
            lam = max(lam, float(mean_asperity_count(p, Roughness(r_lo, s_hi))))
        return max(poisson_cap(lam, 1e-7), self.n_window)


def _bound(pset, name, which, vals):
    for p in pset.parameters:
        if p.name == name:
            b = getattr(p, which)
            return vals[name] if (p.fixed or b is None) else b
    raise KeyError(name)


def _params(c, v):
    return DLVOParams(radius=0.5 * c["colloid_um"] * 1e-6, hamaker=v["hamaker"],
                      zeta_particle=1e-3 * c["zeta_colloid_mV"] * v["zeta_colloid_scale"],
                      zeta_surface=1e-3 * c["zeta_collector_mV"] * v["zeta_collector_scale"],
                      ionic_strength=c["IS_mM"], temperature=columns.TEMPERATURE)


SECONDARY_MODELS = ("maxwell",)
# eta0 of a column: the Tufenkji-Elimelech correlation as it stands, or corrected by the
# favourable columns of the same data set (same medium and pore velocity, alpha = 1):
# eta0 = eta0_TE x eta_measured / eta0_TE(favourable column). The correction carries
# TE's error for that bed and flow over to the unfavourable columns (the favourable ones
# use 0.98 um latex, the unfavourable 1.1 um: the size dependence stays TE's).
TRANSPORT_MODELS = ("tufenkji-elimelech", "favourable-columns")


def favourable_transport_factors(ds):
    """{(medium, velocity_mday): eta_measured / eta0_TE} from the favourable columns of
    ``ds`` (plateau with alpha = 1, :func:`log10_c_c0_to_alpha` inverted for eta)."""
    out = {}
    for c in columns.conditions(ds, chemistry="favorable"):
        lg = columns.plateau(ds, c["condition_id"])[0]
        cc = _complete_condition(dict(c, zeta_colloid_mV=0.0, zeta_collector_mV=0.0), None)
        # alpha = 1 there, so the apparent alpha with TE's eta0 is eta_measured / eta0_TE
        out.setdefault((c["medium"], c["velocity_mday"]), []).append(float(log10_c_c0_to_alpha(lg, cc)))
    return {k: float(np.mean(v)) for k, v in out.items()}


def column_log10_alpha(v, c, problem, draws, n_window=None, parts=False):
    """log10 alpha of the rough surface (log-sum-exp: finite for any barrier), with the
    secondary-minimum contribution when the problem has it; ``n_window`` defaults to
    the problem's (see :meth:`ColumnProblem.window`). ``parts=True`` returns (total,
    rough primary-minimum, f_ret x secondary) in log10 (the last -inf without it)."""
    p = _params(c, v)
    rough = Roughness(v["asperity_radius"], v["coverage"])
    w = problem.n_window if n_window is None else n_window
    la = log_attachment_efficiency_rough(p, rough, problem.model, draws, min(w, draws.u.shape[0]),
                                         problem.points)
    if problem.secondary_minimum is None:
        tot = la / LN10
        return (tot, tot, -jnp.inf) if parts else tot
    depth = -to_kT(find_barrier(p, problem.model).secondary_min, p.temperature)
    lsec, lf = log_secondary_minimum_capture(depth), jnp.log(v["secondary_retention"])
    tot = log_alpha_with_secondary(la, lsec, lf)
    return (tot / LN10, la / LN10, (lsec + lf) / LN10) if parts else tot / LN10


def alpha_to_log10_c_c0(alpha, c):
    """Breakthrough plateau log10 C/C0 = -(3/2)(1 - f) L alpha eta0 / (d_c ln 10) (module docstring).

    Args:
        alpha: attachment efficiency.
        c: a completed condition (its ``porosity`` f and ``eta0``); L and d_c are the
            column length and collector diameter of :mod:`foulingjax.calibrate.columns` (m).

    Returns:
        log10 C/C0 of the plateau.
    """
    f = c["porosity"]
    return -1.5 * (1 - f) * columns.COLUMN_LENGTH * alpha * c["eta0"] / (columns.COLLECTOR_DIAMETER * LN10)


def log10_c_c0_to_alpha(lg, c):
    """The attachment efficiency of a breakthrough plateau, the inverse of :func:`alpha_to_log10_c_c0`.

    Args:
        lg: log10 C/C0 of the plateau.
        c: a completed condition (its ``porosity`` and ``eta0``).

    Returns:
        alpha = -lg d_c ln 10 / ((3/2)(1 - f) L eta0).
    """
    f = c["porosity"]
    return -lg * columns.COLLECTOR_DIAMETER * LN10 / (1.5 * (1 - f) * columns.COLUMN_LENGTH * c["eta0"])


def smooth_log10_alpha(v, c, problem):
    """log10 alpha of the smooth surface, log10 exp(-E_b/kT), at parameter values ``v``.

    Args:
        v: parameter values by name (``hamaker`` in J, the zeta scale factors, ...).
        c: a completed condition.
        problem: the column problem (its DLVO ``model``).

    Returns:
        -E_b / (kT ln 10), E_b the smooth-surface barrier of :func:`foulingjax.interactions.dlvo.find_barrier`.
    """
    p = _params(c, v)
    b = find_barrier(p, problem.model)
    return -to_kT(b.barrier, p.temperature) / LN10


def _complete_condition(c, zetas):
    """Add porosity, eta0 and the zetas (given in ``c``, else looked up in the measured
    table ``zetas``, which may then be None)."""
    med = c["medium"]
    if med not in columns.POROSITY:
        raise ValueError(f"medium must be one of {', '.join(columns.POROSITY)}; got {med!r}")
    f = columns.POROSITY[med]
    if "zeta_colloid_mV" in c and "zeta_collector_mV" in c:
        zc, zs = float(c["zeta_colloid_mV"]), float(c["zeta_collector_mV"])
    else:
        row = zetas[np.isclose(zetas["IS_mM"], c["IS_mM"])]
        if len(row) != 1:
            raise ValueError(f"no measured zeta potentials at {c['IS_mM']} mM (source gaps: 1, 3, 10 mM); "
                             "give zeta_colloid_mV and zeta_collector_mV for this condition")
        zc = float(row["zeta_colloid_mV"][0])
        zs = float(row[f"zeta_{med}_mV"][0])
    if not (np.isfinite(zc) and np.isfinite(zs)):
        raise ValueError(f"no measured {med} zeta at {c['IS_mM']} mM in the source")
    eta = tufenkji_elimelech_eta0(c["colloid_um"] * 1e-6, columns.COLLECTOR_DIAMETER, f,
                                  f * c["velocity_mday"] / 86400.0, columns.HAMAKER[med],
                                  columns.PARTICLE_DENSITY, 998.0, columns.VISCOSITY, columns.TEMPERATURE)
    out = dict(c)
    out.update(porosity=f, eta0=float(eta["eta0"]), zeta_colloid_mV=c.get("zeta_colloid_mV", zc),
               zeta_collector_mV=c.get("zeta_collector_mV", zs))
    return out


def _zeta_table(path):
    ds = load_dataset(path, allow_missing=True)
    return {k: v for k, v in ds.columns.items()}


class _Table(dict):
    def __getitem__(self, k):
        if isinstance(k, np.ndarray):
            return _Table({n: v[k] for n, v in self.items()})
        return dict.__getitem__(self, k)

    def __len__(self):
        return len(next(iter(self.values())))


def load_column_problem(config_path, text=None) -> ColumnProblem:
    """Build a fit from a TOML config (see calibration/li_glass.toml); data paths are
    relative to the config's folder. ``text`` overrides the file's content (used by
    ``predict`` to rebuild a fit from its results file)."""
    config_path = Path(config_path)
    cfg, text, base = read_config(config_path, text)
    data_cfg = cfg["data"]
    ds = load_dataset(base / data_cfg["file"])
    zetas = _Table(_zeta_table(base / data_cfg["zeta_file"]))
    sel = data_cfg.get("select", {})
    conds = [c for c in columns.conditions(ds, **sel)
             if c["IS_mM"] in data_cfg.get("ionic_strengths_mM", [c["IS_mM"]])]
    if not conds:
        raise ValueError(f"{config_path}: no column condition matches {sel}")
    conds = sorted((_complete_condition(c, zetas) for c in conds), key=lambda c: c["IS_mM"])
    transport = data_cfg.get("transport", "tufenkji-elimelech")
    if transport not in TRANSPORT_MODELS:
        raise ValueError(f"data.transport must be one of {', '.join(TRANSPORT_MODELS)}; got {transport!r}")
    factors = favourable_transport_factors(ds) if transport == "favourable-columns" else None
    conds = [apply_transport(c, factors) for c in conds]  # eta0 first: the observed alpha uses it
    lg = np.asarray([columns.plateau(ds, c["condition_id"])[0] for c in conds])
    sig_lg = float(data_cfg["sigma_log10"])
    # least squares in log10 alpha (alpha spans decades): alpha is proportional to
    # -log10 C/C0, so sigma(log10 alpha) = sigma(log10 C/C0) / (|log10 C/C0| ln 10)
    alpha_obs = np.asarray([float(log10_c_c0_to_alpha(x, c)) for x, c in zip(lg, conds)])
    vals = np.log10(alpha_obs)
    sig = sig_lg / (np.abs(lg) * LN10)
    pars = [parameter_from_spec(name, spec) for name, spec in cfg["parameters"].items()]
    num = cfg.get("numerics", {})
    mdl = cfg.get("model", {})
    model = DLVOModel(vdw=mdl.get("vdw", "gregory"), edl=mdl.get("edl", "hhf"))
    sec = mdl.get("secondary_minimum")
    if sec is not None and sec not in SECONDARY_MODELS:
        raise ValueError(f"model.secondary_minimum must be one of {', '.join(SECONDARY_MODELS)} (or absent); "
                         f"got {sec!r}")
    names = {p.name for p in pars}
    if sec is not None and "secondary_retention" not in names:
        raise ValueError("model.secondary_minimum needs a [parameters.secondary_retention] (the retained "
                         "fraction f_ret in (0, 1]); got none")
    if sec is None and "secondary_retention" in names:
        raise ValueError("parameters.secondary_retention is given but model.secondary_minimum is not set; "
                         f"set it to one of {', '.join(SECONDARY_MODELS)}")
    for p in pars:
        if p.name == "secondary_retention":
            lo = p.value if p.fixed or p.lower is None else p.lower
            hi = p.value if p.fixed or p.upper is None else p.upper
            if not (0.0 < lo <= hi <= 1.0):
                raise ValueError(f"parameters.secondary_retention must lie in (0, 1]; got bounds [{lo}, {hi}]")
    pred = [apply_transport(_complete_condition(dict(c), zetas), factors)
            for c in cfg.get("predict", {}).get("conditions", [])]
    return ColumnProblem(name=cfg.get("name", config_path.stem), conditions=conds, data=np.asarray(vals),
                         sigma=np.asarray(sig), uncertainty_note=data_cfg.get("sigma_note", ""),
                         pset=ParameterSet(pars), model=model, n_window=int(num.get("n_window", 8)),
                         realizations=int(num.get("realizations", 4)), points=int(num.get("points", 160)),
                         seed=int(num.get("seed", 0)), provenance=ds.provenance, config_text=text,
                         predict_conditions=pred, secondary_minimum=sec, transport_factors=factors)


def apply_transport(c, factors):
    """Condition ``c`` (completed) with eta0 corrected by the favourable-column factor
    of its medium and pore velocity (``factors`` from :func:`favourable_transport_factors`);
    a condition with no favourable column at its medium and velocity is refused."""
    if factors is None:
        return c
    key = (c["medium"], float(c["velocity_mday"]))
    if key not in factors:
        have = ", ".join(f"{m} {v:g} m/day" for m, v in sorted(factors))
        raise ValueError(f"data.transport = favourable-columns: no favourable column at {c['medium']} "
                         f"{c['velocity_mday']:g} m/day to correct eta0 with (have: {have})")
    out = dict(c)
    out.update(eta0_te=c["eta0"], eta0_factor=factors[key], eta0=c["eta0"] * factors[key])
    return out


def make_residual_fn(problem: ColumnProblem, n_window=None):
    """The weighted residuals of the fit as a function of the parameter values.

    Args:
        problem: the column problem.
        n_window: asperity counts marginalised (None: ``problem.n_window``).

    Returns:
        residual_fn(v, draws) -> (model - data) / sigma in log10 alpha, one entry per
        fitted condition; ``v`` the parameter values by name, ``draws`` the surface draws
        (from :meth:`ColumnProblem.window`).
    """
    conds = problem.conditions
    data = jnp.asarray(problem.data)
    sigma = jnp.asarray(problem.sigma)

    def residual_fn(v, draws):
        model = jnp.stack([column_log10_alpha(v, c, problem, draws, n_window) for c in conds])
        return (model - data) / sigma

    return residual_fn


def run_column_fit(problem: ColumnProblem, method="lbfgs", maxiter=60, starts=1, checkpoint=None,
                   max_resizes=4):
    """Fit, then Gauss-Newton intervals. The count window is sized at the start values
    (:meth:`ColumnProblem.window`); if the optimum's mean count lies outside the range
    it covers, the window is re-sized there and the fit continues from the optimum
    (at most ``max_resizes`` times; each round is a separate checkpoint slot, so a
    resumed fit takes the same path). Returns (result, uncertainty, fitted log10
    alpha, smooth-surface log10 alpha, (n_window, draws))."""
    from dataclasses import replace

    from .optimize import fit
    from .uncertainty import gauss_newton

    t0 = time.perf_counter()
    pset = problem.pset
    start_values = pset.values()
    n_eval = 0
    for rnd in range(max_resizes + 1):
        w, lam_cov, draws = problem.window(start_values)
        rfn = make_residual_fn(problem, w)
        if checkpoint is not None:
            checkpoint.tag = f"w{rnd}"
        res = fit(rfn, pset, method=method, maxiter=maxiter, starts=starts if rnd == 0 else 1, data=draws,
                  gtol=1e-6, checkpoint=checkpoint)
        n_eval += res.n_evaluations
        lam_fit = problem.max_count_mean(res.values)
        if lam_fit <= lam_cov or rnd == max_resizes:
            break
        # the optimum moved to more asperities than the window holds: re-size there, go on from it
        start_values = res.values
        pset = ParameterSet([p if p.fixed else replace(p, value=_inside(p, res.values[p.name]))
                             for p in pset.parameters])
    res.n_evaluations = n_eval
    res.resizes = rnd
    unc = gauss_newton(rfn, problem.pset, res.z, data=draws, pinned=res.pinned)
    v = {k: jnp.asarray(x) for k, x in res.values.items()}
    fitted = np.asarray([float(column_log10_alpha(v, c, problem, draws, w)) for c in problem.conditions])
    smooth = np.asarray([float(smooth_log10_alpha(v, c, problem)) for c in problem.conditions])
    res.wall_time_s = time.perf_counter() - t0
    return res, unc, fitted, smooth, (w, draws)


def _inside(p, v):
    """A value strictly inside p's bounds (a start value must be)."""
    lo = -np.inf if p.lower is None else p.lower
    hi = np.inf if p.upper is None else p.upper
    eps = 1e-9 * (hi - lo) if np.isfinite(hi - lo) else 0.0
    return float(min(max(v, lo + eps), hi - eps))


def _log10_alpha_and_sigma(problem, res_z, cov_z, c, window):
    """log10 alpha at condition c and its 1-sigma from the parameter covariance (delta
    method in the unconstrained space); ``window`` = (n_window, draws)."""
    pset = problem.pset
    w, draws = window

    def f(z):
        return column_log10_alpha(pset.unpack(z), c, problem, draws, w)

    z = jnp.asarray(res_z)
    val, g = jax.value_and_grad(f)(z)
    g = np.asarray(g)
    sd = float(np.sqrt(max(g @ np.asarray(cov_z) @ g, 0.0)))
    return float(val), sd


def predict_records(problem, res_z, cov_z, conds):
    """alpha with its 2-sigma interval at new conditions, each evaluated with a count
    window sized for it (the same random numbers as the fit: :meth:`ColumnProblem.window`)."""
    out = []
    values = {k: float(x) for k, x in problem.pset.unpack(jnp.asarray(res_z)).items()}
    for c in conds:
        w, _, draws = problem.window(values, [c])
        m, sd = _log10_alpha_and_sigma(problem, res_z, cov_z, c, (w, draws))
        a = 10.0**m
        out.append({"medium": c["medium"], "colloid_um": c["colloid_um"], "velocity_mday": c["velocity_mday"],
                    "IS_mM": c["IS_mM"], "alpha": a, "alpha_lower": 10.0 ** (m - 2 * sd),
                    "alpha_upper": 10.0 ** (m + 2 * sd), "c_c0_plateau": 10.0 ** float(alpha_to_log10_c_c0(a, c)),
                    "eta0": c["eta0"]})
    return out


def result_tree(problem, res, unc, fitted, smooth, window, config_path):
    """The results of a column fit as a nested dict for :func:`foulingjax.io.write_h5`.

    Args:
        problem: the column problem.
        res: the fit result (:class:`~foulingjax.calibrate.optimize.FitResult`).
        unc: its Gauss-Newton uncertainty (:class:`~foulingjax.calibrate.uncertainty.Uncertainty`).
        fitted: fitted log10 alpha per condition.
        smooth: smooth-surface log10 alpha per condition.
        window: (n_window, draws) of the final fit.
        config_path: the config file (stored resolved).

    Returns:
        A dict with the model level, parameters with their intervals, covariance and
        correlation, fit statistics, the observed and fitted data (with the rough
        primary-minimum and, where modelled, secondary-minimum parts), the predictions at
        ``problem.predict_conditions`` and the provenance.
    """
    preds = predict_records(problem, res.z, unc.cov_z, problem.predict_conditions)
    v = {k: jnp.asarray(x) for k, x in res.values.items()}
    parts = np.asarray([[float(x) for x in column_log10_alpha(v, c, problem, window[1], window[0], parts=True)]
                        for c in problem.conditions])
    level = "attachment (energy balance, rough surface, Henry's perspective"
    level += "; secondary-minimum retention, Maxwell model x f_ret)" if problem.secondary_minimum else ")"
    level += (" + Tufenkji-Elimelech transport corrected by the favourable columns" if problem.transport_factors
              else " + Tufenkji-Elimelech transport")
    params = {}
    for p in problem.pset.parameters:
        if p.fixed:
            params[p.name] = {"value": p.value, "lower": p.value, "upper": p.value, "fixed": 1}
        else:
            lo, hi = unc.intervals[p.name]
            params[p.name] = {"value": res.values[p.name], "lower": lo, "upper": hi, "std": unc.std[p.name],
                              "fixed": 0}
    return {
        "name": problem.name,
        "config_path": str(Path(config_path).resolve()),
        "config_text": problem.config_text,
        "model_level": level,
        "secondary_minimum": problem.secondary_minimum or "none",
        "transport": ("favourable-columns" if problem.transport_factors else "tufenkji-elimelech"),
        "eta0": [c["eta0"] for c in problem.conditions],
        "parameters": params,
        "free_parameters": problem.pset.names,
        "z": np.asarray(res.z),
        "cov_z": np.asarray(unc.cov_z),
        "covariance": np.asarray(unc.cov),
        "correlation": np.asarray(unc.corr),
        "chi2": res.chi2,
        "reduced_chi2": res.reduced_chi2,
        "converged": int(res.converged),
        "message": res.message,
        "n_evaluations": res.n_evaluations,
        "wall_time_s": res.wall_time_s,
        "at_bounds": list(getattr(res, "at_bounds", [])),
        "unidentified": list(unc.unidentified or []),
        "n_window": int(window[0]),
        "asperity_slots": int(window[1].u.shape[-1]),
        "uncertainty_model": problem.uncertainty_note,
        "data": {"condition_id": [c.get("condition_id", "") for c in problem.conditions],
                 "IS_mM": [c["IS_mM"] for c in problem.conditions],
                 "log10_alpha_observed": problem.data, "sigma_log10_alpha": problem.sigma,
                 "log10_alpha_fitted": fitted, "log10_alpha_smooth_surface": smooth,
                 "log10_alpha_rough_primary": parts[:, 1],
                 **({"log10_alpha_secondary_minimum": parts[:, 2]} if problem.secondary_minimum else {})},
        "prediction": preds,
        "provenance": problem.provenance,
    }


def fit_summary_json(tree, result_file):
    """A JSON-serialisable summary of a result tree (parameters, fit statistics, data, predictions).

    Args:
        tree: the dict of :func:`result_tree`.
        result_file: path of the results file, recorded in the summary.

    Returns:
        The summary dict.
    """
    return {"parameters": {k: {kk: v[kk] for kk in ("value", "lower", "upper")} for k, v in tree["parameters"].items()},
            "reduced_chi2": tree["reduced_chi2"], "converged": bool(tree["converged"]),
            "n_evaluations": tree["n_evaluations"], "wall_time_s": tree["wall_time_s"],
            "result_file": result_file, "message": tree["message"], "at_bounds": list(tree.get("at_bounds", [])),
            "unidentified": list(tree.get("unidentified", [])),
            "log10_alpha_observed": list(map(float, tree["data"]["log10_alpha_observed"])),
            "log10_alpha_fitted": list(map(float, tree["data"]["log10_alpha_fitted"])),
            "log10_alpha_smooth_surface": list(map(float, tree["data"]["log10_alpha_smooth_surface"])),
            "log10_alpha_rough_primary": list(map(float, tree["data"]["log10_alpha_rough_primary"])),
            **({"log10_alpha_secondary_minimum": list(map(float, tree["data"]["log10_alpha_secondary_minimum"]))}
               if "log10_alpha_secondary_minimum" in tree["data"] else {}),
            "secondary_minimum": tree.get("secondary_minimum", "none"),
            "prediction": tree["prediction"]}
