"""Joint fits of breakthrough-elution curves and retention profiles.

Objective (one for every model): weighted log residuals

- BTEC, log10 C/C0 after the front (PV > 1.2), standard deviation ``sigma_btec``, on
  the floored scale log10(C/C0 + QL) for model and data alike, QL = 1e-5 the
  quantification limit: below it a curve carries no information (favourable columns
  elute at 1e-4-1e-5 where the model's tail is many decades lower), and the floor keeps
  those points from outweighing the curve. Non-detects, stored at QL / 2, enter the same
  way (a model below QL then costs almost nothing: the censoring);
- RP, log10 colloids per segment, standard deviation ``sigma_rp``, with one level offset
  delta per column for the influent concentration (known to about a factor of 2: a
  Gaussian prior of ``sigma_c0`` = log10 2 on delta). delta enters linearly, so it is
  profiled out in closed form at every evaluation (variable projection: the gradient
  and Gauss-Newton matrix are those of the profiled objective).

Parameters are mapped to an unconstrained vector by a logit of their log between the
bounds; the fit is Levenberg-Marquardt on the Jacobian from forward-mode differentiation
(a handful of parameters and thousands of residuals: forward mode costs a few
evaluations and no stored trajectory).
"""

from __future__ import annotations

import math
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..checks import check_output
from .curves import (COLUMN_AREA, COLUMN_LENGTH, LOG10_QUANTIFICATION_LIMIT, SEGMENT_EDGES, SEGMENT_MIDS_M,
                     peaked)
from .models import (OPTIONAL_PARAMETERS, PHYSICAL_PARAMETERS, PHYSICAL_RETAINED, STRUCTURES, PhysicalNumerics, physical_systems_batch,
                     conditions_of, physical_systems, structure_systems)
from .solver import make_grid, segment_integrals, solve_split

__all__ = ["CurveObjective", "batched_physical_curves", "levenberg_marquardt", "fit_physical", "fit_structure", "column_metrics", "summarize_metrics",
           "predict_curves", "profile_physical", "floored"]

LOG10_FLOOR = 1e-12


class Bounded:
    """log-logit transform of named parameters between bounds: z = logit((ln p - ln lo) / (ln hi - ln lo)).

    Args:
        spec: name -> (start, lower, upper, ...) with positive bounds (the layout of
            ``PHYSICAL_PARAMETERS`` and ``STRUCTURES``).
    """

    def __init__(self, spec):
        self.names = list(spec)
        self.lo = np.log(np.array([spec[k][1] for k in self.names], float))
        self.hi = np.log(np.array([spec[k][2] for k in self.names], float))

    def to_z(self, values):
        """Unconstrained vector of named values (positions clipped to [1e-6, 1 - 1e-6] of the range).

        Args:
            values: name -> positive value, for every name of the spec.

        Returns:
            z, one entry per name in spec order.
        """
        u = (np.log(np.array([values[k] for k in self.names], float)) - self.lo) / (self.hi - self.lo)
        u = np.clip(u, 1e-6, 1 - 1e-6)
        return jnp.asarray(np.log(u / (1 - u)))

    def from_z(self, z):
        """Named values of an unconstrained vector.

        Args:
            z: one entry per name in spec order.

        Returns:
            name -> value, inside the bounds.
        """
        u = jax.nn.sigmoid(z)
        return {k: jnp.exp(self.lo[i] + (self.hi[i] - self.lo[i]) * u[i]) for i, k in enumerate(self.names)}

    def dlogp_dz(self, z):
        """Slope d ln p / dz = (ln hi - ln lo) sigmoid(z) (1 - sigmoid(z)) of each parameter.

        Args:
            z: one entry per name in spec order.

        Returns:
            The slopes, same shape as ``z``.
        """
        u = jax.nn.sigmoid(z)
        return (self.hi - self.lo) * u * (1 - u)


def _curve_arrays(cols):
    return dict(
        pv=[jnp.asarray(c.btec_pv) for c in cols],
        btec=[jnp.asarray(c.btec_log10) for c in cols],
        scored=[np.asarray(c.scored) for c in cols],
        censored=[np.asarray(c.btec_censored) for c in cols],
        rp=[jnp.asarray(c.rp_log10) for c in cols],
        log10_scale=[math.log10(c.c0_per_ml * 1e6 * conditions_of(c.medium, c.colloid_um, c.velocity_mday, c.IS_mM,
                                                                   c.favourable)["porosity"]
                                * COLUMN_AREA * COLUMN_LENGTH) for c in cols],
    )


def batched_physical_curves(v, conditions, grid, numerics, times=None):
    """The physical model for several columns on one grid: every column's systems (and
    every unfavourable column's attachment step, :func:`~foulingjax.column.models.physical_systems_batch`)
    solved in one vmapped call, so that one compiled copy serves any number of columns.

    Args:
        v: shared parameter values by name.
        conditions: the columns' conditions.
        grid: the column grid (:func:`~foulingjax.column.solver.make_grid`).
        numerics: the model's :class:`~foulingjax.column.models.PhysicalNumerics`.
        times: optional pore volumes at which to give the effluent (None: the step midpoints).

    Returns:
        (times in PV, C/C0 of shape (n_columns, n_times), retained colloids per segment
        of ``SEGMENT_EDGES`` per unit of the inlet concentration, (n_columns, n_segments)).
    """
    batch, w = physical_systems_batch(v, conditions, numerics)
    sols = jax.vmap(lambda s: solve_split(s, grid, times=times, check=False))(batch)
    w = jnp.asarray(w, sols.effluent.dtype)
    retained = w @ jnp.sum(sols.final[:, np.asarray(PHYSICAL_RETAINED)], axis=1)
    return sols.times[0], w @ sols.effluent, segment_integrals(retained, SEGMENT_EDGES)


def model_curves(systems, weights, grid, pv, log10_scale, retained=None):
    """(log10 C/C0 at ``pv``, log10 colloids per segment) of a weighted set of systems;
    ``retained``: the states the retention profile counts (default every state but the
    bulk)."""
    sols = [solve_split(s, grid, times=pv, check=False) for s in systems]
    eff = sum(w * s.effluent for w, s in zip(weights, sols))
    sl = slice(1, None) if retained is None else np.asarray(retained)
    ret = sum(w * jnp.sum(s.final[sl], axis=0) for w, s in zip(weights, sols))
    seg = segment_integrals(ret, SEGMENT_EDGES)
    return jnp.log10(jnp.maximum(eff, LOG10_FLOOR)), jnp.log10(jnp.maximum(seg, LOG10_FLOOR)) + log10_scale


def floored(log10_c):
    """log10(C/C0 + QL) from log10 C/C0 (the BTEC residual scale, module docstring)."""
    return jnp.logaddexp(jnp.asarray(log10_c) * math.log(10.0), LOG10_QUANTIFICATION_LIMIT * math.log(10.0)) / \
        math.log(10.0)


class CurveObjective:
    """The profiled objective over a list of columns (module docstring).

    Args:
        cols: :class:`~foulingjax.column.curves.ColumnCurves`.
        sigma_btec: standard deviation of the log10 BTEC points.
        sigma_rp: standard deviation of the log10 RP points.
        sigma_c0: prior standard deviation of the RP level offset (log10).
        n_cells: cells of the column grid (steps per pore volume).
        total_pv: duration of the run, pore volumes.
        injection_pv: duration of the colloid injection, pore volumes.
    """

    def __init__(self, cols, sigma_btec=0.25, sigma_rp=0.2, sigma_c0=math.log10(2.0), n_cells=100,
                 total_pv=10.0, injection_pv=3.0):
        self.cols = list(cols)
        self.sigma_btec, self.sigma_rp, self.sigma_c0 = sigma_btec, sigma_rp, sigma_c0
        self.grid = make_grid(n_cells, injection_pv, total_pv)
        self.arr = _curve_arrays(self.cols)
        self.conds = [conditions_of(c.medium, c.colloid_um, c.velocity_mday, c.IS_mM, c.favourable)
                      for c in self.cols]

    def offset(self, rp_model, i):
        """Profiled level offset delta of column i (closed form)."""
        d = self.arr["rp"][i] - rp_model
        n = d.shape[0]
        return jnp.sum(d) / self.sigma_rp**2 / (n / self.sigma_rp**2 + 1.0 / self.sigma_c0**2)

    def column_residuals(self, i, btec_model, rp_model):
        """Weighted residuals of column i (module docstring): scored BTEC points on the
        floored scale, RP points with the profiled level offset, and the offset's prior.

        Args:
            i: the column's index in ``cols``.
            btec_model: model log10 C/C0 at the column's pore volumes.
            rp_model: model log10 colloids per segment.

        Returns:
            The residual vector (scored BTEC points, ten RP points, one prior term).
        """
        a = self.arr
        sc = a["scored"][i]
        rb = (floored(btec_model) - floored(a["btec"][i])) / self.sigma_btec
        rb = rb[np.where(sc)[0]]
        delta = self.offset(rp_model, i)
        rr = (rp_model + delta - a["rp"][i]) / self.sigma_rp
        return jnp.concatenate([rb, rr, jnp.reshape(delta / self.sigma_c0, (1,))])

    def curves_physical(self, v, numerics, i):
        """Model curves of the physical model for column i alone.

        Args:
            v: shared parameter values by name (``PHYSICAL_PARAMETERS``).
            numerics: the model's :class:`~foulingjax.column.models.PhysicalNumerics`.
            i: the column's index.

        Returns:
            (log10 C/C0 at the data's pore volumes, log10 colloids per segment).
        """
        systems, weights = physical_systems(v, self.conds[i], self.grid.n_cells, numerics)
        return model_curves(systems, weights, self.grid, self.arr["pv"][i], self.arr["log10_scale"][i],
                            PHYSICAL_RETAINED)

    def all_curves_physical(self, v, numerics):
        """(log10 BTEC at the data's PV, log10 RP) of every column, all systems solved
        in one vmapped call (one compilation for any number of columns)."""
        times, effluent, segments = batched_physical_curves(v, self.conds, self.grid, numerics)
        out = []
        for i in range(len(self.conds)):
            b = jnp.interp(self.arr["pv"][i], times, effluent[i])
            seg = segments[i]
            out.append((jnp.log10(jnp.maximum(b, LOG10_FLOOR)),
                        jnp.log10(jnp.maximum(seg, LOG10_FLOOR)) + self.arr["log10_scale"][i]))
        return out

    def compiled_curves_physical(self, numerics):
        """:meth:`all_curves_physical` compiled for ``numerics`` (one compilation per
        objective and numerics, cached): a function of the parameter dict ``v``."""
        cache = self.__dict__.setdefault("_compiled_curves", {})
        if id(numerics) not in cache:
            cache[id(numerics)] = (numerics, jax.jit(lambda v: self.all_curves_physical(v, numerics)))
        return cache[id(numerics)][1]

    def residuals_physical(self, v, numerics):
        """Weighted residuals of the physical model over every column, concatenated.

        Args:
            v: shared parameter values by name.
            numerics: the model's :class:`~foulingjax.column.models.PhysicalNumerics`.

        Returns:
            The residual vector (:meth:`column_residuals` of each column in turn).
        """
        curves = self.all_curves_physical(v, numerics)
        return jnp.concatenate([self.column_residuals(i, b, r) for i, (b, r) in enumerate(curves)])

    def curves_structure(self, name, v, i):
        """Model curves of a conventional structure for column i.

        Args:
            name: the structure, a key of ``STRUCTURES``.
            v: its parameter values by name, with ``peclet`` (dispersion 1 / peclet, in
                column lengths and pore volumes).
            i: the column's index.

        Returns:
            (log10 C/C0 at the data's pore volumes, log10 colloids per segment).
        """
        systems, weights = structure_systems(name, v, 1.0 / v["peclet"], self.grid.n_cells)
        return model_curves(systems, weights, self.grid, self.arr["pv"][i], self.arr["log10_scale"][i])


def levenberg_marquardt(res_fn, z0, maxiter=40, tol=1e-5, lam0=1e-2, progress=None, compiled=None, mask=None,
                        max_step=2.0, resume=None, save=None, stop=None):
    """Minimise sum(res_fn(z)^2) by Levenberg-Marquardt with a forward-mode Jacobian.

    Converged when the undamped Gauss-Newton step predicts a further decrease of chi2
    below ``tol`` relative (1e-5 of a chi2 of a thousand is 0.01, far below the 1 that
    moves an interval), when three accepted steps in a row each gain less than ``tol``
    relative, or when no damping finds a lower value (but not converged when every
    damped trial gave NaN: the fit stops there and says so). One step that gains little does
    not by itself stop the fit: in a long curved valley a damped step may creep and the
    next one stride. ``progress(iteration,
    chi2)`` is called after each accepted step.
    Returns (z, chi2, iterations, n_evaluations, converged, J at z).

    ``compiled``: optional compiled functions of z (then ``res_fn`` is not used), so
    that repeated fits of one objective, the points of a profile likelihood, compile
    once: either a pair (residuals, Jacobian), or one function returning (residuals,
    Jacobian) together (one compilation instead of two; every trial step then also
    yields the Jacobian an accepted step needs).

    ``mask``: optional booleans, one per component of z; only the True components move
    (the others stay at ``z0``: a profile point held inside the same compilation).

    ``max_step``: the largest change of any component of z in one step (a box trust
    region, each component clipped on its own: where the residuals hardly feel a
    parameter, the Gauss-Newton step is huge and would throw a bounded parameter onto its
    bound, where the transform is flat and the fit creeps back for many iterations; and
    clipping the components one by one, rather than scaling the whole step, keeps such a
    parameter from shrinking every other component's step to nothing).

    ``save``: optional callback save(state) after each accepted step, ``state`` a dict
    (``z``, ``lam``, ``iteration``, ``n_eval``, ``small``); ``resume``: such a dict to
    continue from (an interrupted fit then reaches the uninterrupted result).

    ``stop``: optional test stop(z, grad, chi2) -> bool (``grad`` = 2 J^T r, the gradient
    of chi2 in z) that replaces the two relative-gain rules above: converged when it
    returns True (e.g. a gradient tolerance with the components pinned at a bound left
    out) or when no damping lowers chi2 any more.

    Raises:
        ValueError: if the residuals are not finite at ``z0`` (no step could be judged
            against a NaN, and the fit would report its start as converged).
    """
    if resume is not None:
        z0, lam0 = resume["z"], float(resume["lam"])
    fj = None
    if compiled is None:
        f = jax.jit(res_fn)
        jf = jax.jit(jax.jacfwd(res_fn))
    elif callable(compiled):
        fj = compiled
    else:
        f, jf = compiled

    def trial(zz):
        return fj(zz) if fj is not None else (f(zz), None)

    z = jnp.asarray(z0, float)
    idx = np.arange(z.shape[0]) if mask is None else np.flatnonzero(np.asarray(mask, bool))
    r, J = trial(z)
    chi2 = float(jnp.sum(r**2))
    if not np.isfinite(chi2):
        bad = int(np.sum(~np.isfinite(np.asarray(r))))
        raise ValueError(f"the fit's residuals are not finite at the start values ({bad} of {r.size} residuals "
                         "are NaN or infinite); check the start values and the data")
    lam, n_eval, conv, it = lam0, 1, False, 0
    it0, small = 0, 0
    if resume is not None:
        it0, n_eval, small = int(resume["iteration"]), int(resume["n_eval"]) + 1, int(resume["small"])
    J = jf(z) if J is None else J
    if idx.size == 0:
        return z, chi2, 0, n_eval, True, J

    def predicted(Js, g):
        # chi2 decrease of the undamped Gauss-Newton step, g^T (J^T J)^+ g
        Jn = np.nan_to_num(np.asarray(Js))
        gn = np.asarray(g)
        return float(gn @ np.linalg.pinv(Jn.T @ Jn, rcond=1e-12) @ gn)

    for it in range(it0 + 1, maxiter + 1):
        Js = J[:, idx]
        g = Js.T @ r
        A = Js.T @ Js
        if stop is not None:
            if stop(z, 2.0 * (J.T @ r), chi2):
                conv, it = True, it - 1
                break
        elif predicted(Js, g) < max(tol * chi2, 1e-12):
            conv, it = True, it - 1
            break
        improved = finite = False
        for _ in range(12):
            step = -jnp.linalg.solve(A + lam * jnp.diag(jnp.diag(A) + 1e-12), g)
            step = jnp.clip(step, -max_step, max_step)     # the box trust region (docstring)
            zn = z.at[idx].add(step)
            rn, Jn = trial(zn)
            n_eval += 1
            cn = float(jnp.sum(rn**2))
            finite = finite or bool(np.isfinite(cn))
            if np.isfinite(cn) and cn < chi2:
                improved = True
                break
            lam *= 10.0
        if not improved:
            # no damping lowers chi2: a minimum to the step's resolution, unless every
            # trial was NaN (the model cannot be evaluated around z: not converged)
            conv = finite
            break
        small = small + 1 if chi2 - cn < tol * chi2 else 0
        z, r, chi2 = zn, rn, cn
        if progress is not None:
            progress(it, chi2)
        lam = max(lam / 3.0, 1e-9)
        J = jf(z) if Jn is None else Jn
        if save is not None:
            save(dict(z=np.asarray(z), lam=lam, iteration=it, n_eval=n_eval, small=small))
        if small >= 3 and stop is None:
            conv = True
            break
    else:
        Js = J[:, idx]
        conv = (bool(stop(z, 2.0 * (J.T @ r), chi2)) if stop is not None else
                predicted(Js, Js.T @ r) < max(tol * chi2, 1e-12))
    return z, chi2, it, n_eval, conv, J


def _compiled_physical(obj, numerics, free, held_names, combined=False):
    """Compiled residuals and forward-mode Jacobian of the physical objective in the
    unconstrained vector of the ``free`` parameters, with the values of ``held_names``
    as a traced argument: one compilation serves every fit of ``obj`` with the same
    free set, whatever the held values (cached on ``obj``). Returns the pair (residuals,
    Jacobian), or with ``combined`` one function returning both (one compilation; the
    choice for a few free parameters, where the Jacobian costs little more than the
    residuals)."""
    cache = obj.__dict__.setdefault("_compiled", {})
    key = (id(numerics), free, held_names, bool(combined))
    if key not in cache:
        table = {**PHYSICAL_PARAMETERS, **OPTIONAL_PARAMETERS}
        tr = Bounded({k: table[k] for k in free})

        def res(z, held):
            v = dict(tr.from_z(z))
            v.update({k: held[i] for i, k in enumerate(held_names)})
            return obj.residuals_physical(v, numerics)

        if combined:
            both = jax.jit(jax.jacfwd(lambda z, held: (res(z, held),) * 2, has_aux=True))
            cache[key] = (numerics, lambda z, held: both(z, held)[::-1])
        else:
            cache[key] = (numerics, jax.jit(res), jax.jit(jax.jacfwd(res)))
    return cache[key][1:] if not combined else cache[key][1]


def fit_physical(obj: CurveObjective, start=None, fixed=None, numerics=None, maxiter=40, progress=None, hold=(),
                 combined=None, extra=()):
    """Fit the shared parameters of the physical model to every column of ``obj``.

    Args:
        obj: the objective over the columns.
        start: optional start values (dict); defaults from ``PHYSICAL_PARAMETERS``.
        fixed: optional {name: value} held fixed.
        numerics: the model's :class:`~foulingjax.column.models.PhysicalNumerics` (None: defaults).
        maxiter: Levenberg-Marquardt iterations at most.
        progress: optional callback progress(iteration, chi2) after each accepted step.
        hold: names of parameters held at their start values inside the compilation of
            the free set (the points of a profile likelihood: no new compilation).
        combined: compile residuals and Jacobian as one function (None: when at most
            three parameters are free, where the Jacobian costs little more than the
            residuals and one compilation instead of two saves most of a short fit).
        extra: names of ``OPTIONAL_PARAMETERS`` fitted as well (terms outside the
            shipped model; start values from that table unless ``start`` gives them).

    Returns:
        dict with ``values``, ``chi2``, ``n_data``, ``iterations``, ``n_evaluations``,
        ``converged``, ``wall_time_s``, ``covariance_log`` (Gauss-Newton covariance of
        the natural logs of the free parameters, scaled by the reduced chi2 when it
        exceeds 1; finite, from the pseudo-inverse), ``free``, ``at_bounds`` (free
        parameters driven onto a bound) and ``not_constrained`` (free parameters the
        data do not constrain at all: their variance is infinite, not the 0 of the
        pseudo-inverse).
    """
    numerics = PhysicalNumerics() if numerics is None else numerics
    fixed = dict(fixed or {})
    unknown = [k for k in extra if k not in OPTIONAL_PARAMETERS]
    if unknown:
        raise ValueError(f"extra must name optional terms ({', '.join(OPTIONAL_PARAMETERS)}); got {', '.join(unknown)}")
    table = {**PHYSICAL_PARAMETERS, **{k: OPTIONAL_PARAMETERS[k] for k in extra}}
    spec = {k: v for k, v in table.items() if k not in fixed}
    bad = [k for k in hold if k not in spec]
    if bad:
        raise ValueError(f"hold must name free parameters ({', '.join(spec)}); got {', '.join(bad)}")
    tr = Bounded(spec)
    vals = {k: v[0] for k, v in spec.items()}
    vals.update({k: x for k, x in (start or {}).items() if k in spec})
    from .models import check_capacity

    check_capacity({**{k: v[0] for k, v in PHYSICAL_PARAMETERS.items()}, **vals, **fixed}, obj.conds, numerics)
    combined = len(spec) <= 3 if combined is None else bool(combined)
    held = jnp.asarray([float(x) for x in fixed.values()], float)
    if combined:
        fj = _compiled_physical(obj, numerics, tuple(spec), tuple(fixed), combined=True)
        compiled = lambda z: fj(z, held)  # noqa: E731
    else:
        f, jf = _compiled_physical(obj, numerics, tuple(spec), tuple(fixed))
        compiled = (lambda z: f(z, held), lambda z: jf(z, held))
    move = np.array([k not in hold for k in spec], bool)

    t0 = time.perf_counter()
    z, chi2, it, ne, conv, J = levenberg_marquardt(None, tr.to_z(vals), maxiter=maxiter, progress=progress,
                                                   compiled=compiled, mask=move)
    wall = time.perf_counter() - t0
    v = {k: float(x) for k, x in tr.from_z(z).items()}
    v.update(fixed)
    # the covariance and the bounds concern the parameters that moved
    J = np.asarray(J)[:, move]
    z_all = z
    z = np.asarray(z)[move]
    spec = {k: s for k, s in spec.items() if k not in hold}
    tr = Bounded(spec)
    n_data = int(J.shape[0]) - len(obj.cols)  # the offset priors are not data
    dof = max(n_data - len(spec), 1)
    # Gauss-Newton covariance in z, mapped to ln(parameter) by the transform's slope; a
    # parameter driven onto a bound (slope ~ 0) gets sd 0 and is reported as at its bound
    Jz = np.nan_to_num(np.asarray(J))
    if Jz.shape[1] == 0:         # every free parameter held: a likelihood evaluation
        return dict(values=v, chi2=chi2, n_data=n_data, reduced_chi2=chi2 / dof, iterations=it, n_evaluations=ne,
                    converged=conv, wall_time_s=wall, covariance_log=np.zeros((0, 0)), free=[],
                    z=np.asarray(z_all), at_bounds=[], not_constrained=[])
    cov_z = np.linalg.pinv(Jz.T @ Jz, rcond=1e-12)
    # a free parameter with weight on a direction the data do not see (an eigenvalue of
    # J^T J below 1e-12 of the largest: e.g. the quartz transport factor in a fit to glass
    # columns only) has no finite variance; the pseudo-inverse would give it variance 0
    lam, vec = np.linalg.eigh(Jz.T @ Jz)
    null = lam <= 1e-12 * max(float(lam.max()), 1e-300)
    unseen = [k for k, w in zip(spec, (vec[:, null] ** 2).sum(axis=1)) if w > 1e-6]
    dz = np.asarray(tr.dlogp_dz(z))
    cov = cov_z * dz[:, None] * dz[None, :]
    red = chi2 / dof
    cov_scaled = cov * max(red, 1.0)
    at_bound = [k for k, d in zip(spec, dz) if d < 1e-6 * (tr.hi - tr.lo).max()]
    return dict(values=v, chi2=chi2, n_data=n_data, reduced_chi2=red, iterations=it, n_evaluations=ne,
                converged=conv, wall_time_s=wall, covariance_log=cov_scaled, free=list(spec), z=np.asarray(z_all),
                at_bounds=at_bound, not_constrained=[k for k in unseen if k not in at_bound])


def fit_structure(obj: CurveObjective, name, i, peclet=150.0, maxiter=40):
    """Fit the conventional structure ``name`` to column ``i`` of ``obj`` alone (its own
    parameters; the Peclet number held at ``peclet``). Returns (values, chi2)."""
    spec = STRUCTURES[name]
    tr = Bounded(spec)

    def res(z):
        v = dict(tr.from_z(z))
        v["peclet"] = jnp.asarray(peclet)
        b, r = obj.curves_structure(name, v, i)
        return obj.column_residuals(i, b, r)

    best = None
    compiled = (jax.jit(res), jax.jit(jax.jacfwd(res)))     # one compilation for the three starts
    for scale in (1.0, 0.1, 10.0):
        start = {k: min(max(s[0] * scale, s[1] * 1.01), s[2] * 0.99) for k, s in spec.items()}
        z, chi2, *_ = levenberg_marquardt(res, tr.to_z(start), maxiter=maxiter, compiled=compiled)
        if best is None or chi2 < best[1]:
            best = (z, chi2)
    v = {k: float(x) for k, x in tr.from_z(best[0]).items()}
    v["peclet"] = peclet
    return v, best[1]


def column_metrics(obj: CurveObjective, i, btec_model, rp_model, rp_fine=None):
    """Fit quality of column i: BTEC RMS (scored points, log10 of C/C0 + QL), RP RMS with
    the fitted level offset and without it (the C0 as stated), the level offset, the RP
    shape RMS (after removing the mean residual), peaked flags and peak depths (m)."""
    a = obj.arr
    sc = a["scored"][i]
    eb = np.asarray(floored(btec_model))[sc] - np.asarray(floored(a["btec"][i]))[sc]
    er = np.asarray(rp_model) - np.asarray(a["rp"][i])
    data_peak = bool(peaked(a["rp"][i]))
    model_peak = bool(peaked(rp_model))
    depth = SEGMENT_MIDS_M
    prof = np.asarray(rp_model if rp_fine is None else rp_fine[1])
    pdepth = (depth if rp_fine is None else rp_fine[0])[int(np.argmax(prof))]
    return dict(column_id=obj.cols[i].column_id, btec_rms=float(np.sqrt(np.mean(eb**2))),
                rp_rms_raw=float(np.sqrt(np.mean(er**2))), rp_level_offset=float(-np.mean(er)),
                rp_shape_rms=float(np.sqrt(np.mean((er - er.mean()) ** 2))),
                peaked_data=data_peak, peaked_model=model_peak,
                peak_depth_data_m=float(depth[int(np.argmax(np.asarray(a["rp"][i])))]),
                peak_depth_model_m=float(pdepth))


def summarize_metrics(metrics, favourable):
    """The figures of the unfavourable columns that the validation page reports, from
    :func:`column_metrics` of every column.

    Args:
        metrics: list of :func:`column_metrics` dicts, one per column.
        favourable: list of bools, one per column (favourable columns are skipped).

    Returns:
        dict: ``rp_shape_median``, ``rp_shape_worst``, ``rp_level_rms``,
        ``rp_raw_median``, ``rp_raw_worst``, ``btec_median``, ``btec_worst`` (log10),
        ``classified`` (peaked / non-peaked agreeing with the data) of ``n_columns``,
        ``peaks_within_1cm`` (column ids whose model peak is the data's segment) of
        ``n_peaked``.
    """
    unf = [m for m, f in zip(metrics, favourable) if not f]
    shape = [m["rp_shape_rms"] for m in unf]
    raw = [m["rp_rms_raw"] for m in unf]
    bt = [m["btec_rms"] for m in unf]
    within = [m["column_id"] for m in unf if m["peaked_data"] and m["peaked_model"]
              and abs(m["peak_depth_data_m"] - m["peak_depth_model_m"]) <= 0.01 + 1e-9]
    return {"rp_shape_median": float(np.median(shape)), "rp_shape_worst": float(np.max(shape)),
            "rp_level_rms": float(np.sqrt(np.mean([m["rp_level_offset"] ** 2 for m in unf]))),
            "rp_raw_median": float(np.median(raw)), "rp_raw_worst": float(np.max(raw)),
            "btec_median": float(np.median(bt)), "btec_worst": float(np.max(bt)),
            "classified": int(sum(m["peaked_data"] == m["peaked_model"] for m in unf)), "n_columns": len(unf),
            "peaks_within_1cm": within, "n_peaked": int(sum(m["peaked_data"] for m in unf))}


def predict_curves(values, conditions, n_cells=100, numerics=None, n_points=201, injection_pv=3.0,
                   total_pv=10.0):
    """The physical model at new conditions: needs nothing from a column but its
    conditions and C0.

    Args:
        values: fitted shared parameters (dict).
        conditions: dicts with ``medium``, ``colloid_um``, ``velocity_mday``, ``IS_mM``,
            ``C0_per_mL`` and optionally ``injection_pv``, ``zeta_colloid_mV``,
            ``zeta_collector_mV``, ``chemistry``.
        n_cells: cells of the column grid.
        numerics: the model's :class:`~foulingjax.column.models.PhysicalNumerics` (None: defaults).
        n_points: output points over 0 to ``total_pv`` pore volumes.
        injection_pv: injection duration (pore volumes) where a condition gives none.
        total_pv: duration of the run, pore volumes.

    Returns:
        one record per condition: its fields plus ``btec`` {``pore_volumes``,
        ``log10_c_c0``} on 0 to ``total_pv`` PV (None below the floor) and ``rp`` {``depth_m``,
        ``log10_retained_per_segment``}.

    Raises:
        ValueError: if a condition's ``C0_per_mL`` is not a finite positive number, or
            (naming the condition) if the model's effluent exceeds C0 or a curve is NaN.
    """
    numerics = PhysicalNumerics() if numerics is None else numerics
    from .models import check_capacity

    # every row validated before anything compiles
    rows = []
    for row in conditions:
        c = conditions_of(row["medium"], float(row["colloid_um"]), float(row["velocity_mday"]), float(row["IS_mM"]),
                          row.get("chemistry", "unfavorable") == "favorable", row.get("zeta_colloid_mV"),
                          row.get("zeta_collector_mV"))
        c0 = float(row["C0_per_mL"])
        if not (math.isfinite(c0) and c0 > 0):
            raise ValueError(f"C0_per_mL must be a finite number > 0 (colloids per mL), got {c0!r}")
        check_capacity(values, [c], numerics)
        rows.append((row, c, float(row.get("injection_pv", injection_pv)),
                     math.log10(c0 * 1e6 * c["porosity"] * COLUMN_AREA * COLUMN_LENGTH)))
    v = {k: jnp.asarray(x) for k, x in values.items()}
    pv = jnp.linspace(0.0, total_pv, n_points)
    curves = [None] * len(rows)
    # the rows of one injection duration share a grid: one compiled, batched solve
    for inj in dict.fromkeys(r[2] for r in rows):
        idx = [k for k, r in enumerate(rows) if r[2] == inj]
        grid = make_grid(n_cells, inj, total_pv)
        conds = [rows[k][1] for k in idx]

        _, eff, seg = jax.jit(lambda v: batched_physical_curves(v, conds, grid, numerics, times=pv))(v)
        for j, k in enumerate(idx):
            curves[k] = (jnp.log10(jnp.maximum(eff[j], LOG10_FLOOR)),
                         jnp.log10(jnp.maximum(seg[j], LOG10_FLOOR)) + rows[k][3])
    out = []
    for (row, c, _, _), (b, r) in zip(rows, curves):
        # outputs checked before they are returned: the effluent of a column fed at C0
        # never exceeds C0 (its response is a non-negative kernel of mass fraction <= 1
        # convolved with the inlet; 1e-3 in log10 allows for the solver's rounding), and
        # no curve may be NaN
        where = f"condition {len(out) + 1} ({row['medium']}, {row['IS_mM']} mM, {row['velocity_mday']} m/day)"
        check_output("log10 C/C0 of the effluent", np.asarray(b), "[-inf, 0.001]",
                     hint=f"{where}: the column solver gave a non-physical effluent")
        check_output("log10 retained colloids per segment", np.asarray(r), "[-inf, inf)",
                     hint=f"{where}: the column solver gave a non-finite retention profile")
        rec = dict(row)
        rec["btec"] = {"pore_volumes": np.asarray(pv).tolist(),
                       "log10_c_c0": [None if x <= math.log10(LOG10_FLOOR) + 1e-9 else float(x) for x in np.asarray(b)]}
        rec["rp"] = {"depth_m": SEGMENT_MIDS_M.tolist(), "log10_retained_per_segment": np.asarray(r).tolist()}
        out.append(rec)
    return out


def profile_interval(grid, chi2, best_value, best_chi2, level, lower_bound, upper_bound):
    """A likelihood-ratio interval from a profile drawn on a grid.

    The fitted point (``best_value``, ``best_chi2``) is merged with the profile points;
    on each side of the minimum the interval ends where chi2 - chi2_min first exceeds
    ``level``, found by linear interpolation in ln(value) between the last point inside
    and the first outside. A side on which the profile never exceeds ``level`` extends to
    the parameter's bound: the data do not bound the parameter on that side. A side that
    reaches a point whose chi2 is NaN (the model could not be evaluated there, e.g. beyond
    the draws' asperity capacity) ends at the last point evaluated, also flagged.

    Args:
        grid: profile values of the parameter (any order), positive.
        chi2: the profile's chi2 at each grid value.
        best_value: the fitted value.
        best_chi2: the fit's chi2.
        level: the chi2 rise that bounds the interval (4 for 2 sigma; times the reduced
            chi2 for the quasi-likelihood form).
        lower_bound: the parameter's lower bound.
        upper_bound: the parameter's upper bound.

    Returns:
        (lower, upper, lower_at_bound, upper_at_bound).
    """
    pts = sorted(zip([float(g) for g in grid] + [float(best_value)], [float(c) for c in chi2] + [float(best_chi2)]))
    x = np.log([p[0] for p in pts])
    c = np.array([p[1] for p in pts])
    i0 = int(np.nanargmin(c))
    d = c - c[i0]

    def side(step, bound):
        i = i0
        while 0 <= i + step < len(c):
            j = i + step
            if np.isnan(d[j]):
                # a point the model cannot evaluate (beyond the draws' capacity): the
                # interval ends at the last point evaluated, flagged like a bound
                return float(np.exp(x[i])), True
            if d[j] > level:
                t = (level - d[i]) / (d[j] - d[i])
                return float(np.exp(x[i] + t * (x[j] - x[i]))), False
            i = j
        return float(bound), True

    lo, lo_b = side(-1, lower_bound)
    hi, hi_b = side(+1, upper_bound)
    return lo, hi, lo_b, hi_b


def _within_capacity(obj, start, fixed, numerics, held):
    """``start`` with its coverage lowered (when free and not the held parameter) so that
    the mean asperity count of every column stays within the draws' capacity: a profile
    point at a small radius then starts on the feasible side instead of failing."""
    from .models import mean_count

    if "coverage" in fixed or held == "coverage" or "coverage" not in start:
        return start
    v = {**{k: x[0] for k, x in PHYSICAL_PARAMETERS.items()}, **start, **fixed}
    lam = max((float(mean_count(v, c)) for c in obj.conds if not c["favourable"]), default=0.0)
    if lam <= numerics.capacity:
        return start
    return {**start, "coverage": max(float(start["coverage"]) * 0.9 * numerics.capacity / lam,
                                     PHYSICAL_PARAMETERS["coverage"][1] * 1.01)}


def profile_physical(obj: CurveObjective, name, grid, best, numerics=None, maxiter=6, progress=None, fixed=None,
                     extra=()):
    """Profile likelihood of one shared parameter: at each value of ``grid`` the
    parameter is held and the others re-fitted by Levenberg-Marquardt (``fixed``:
    parameters held throughout, as in the fit; ``extra``: the optional terms the fit
    freed, :func:`fit_physical`). The profile walks outwards from the fit
    ``best`` (the :func:`fit_physical` result): the grid values below the fitted value
    in decreasing order, then those above in increasing order, each point warm-started
    from its neighbour towards the optimum, so that every point starts in the valley.
    Every point shares the fit's compilation (the profiled parameter is held inside the
    fit's free set).

    Returns:
        {``values``, ``chi2``, ``fits``}, in the order of ``grid`` (``fits``: the
        re-fitted values of all parameters at each point; a point the model cannot
        evaluate, beyond the draws' capacity, has chi2 NaN and fits None). Each chi2 is an upper bound
        of the profile (``maxiter`` iterations). The 2-sigma interval is where chi2 -
        chi2_min < 4 (:func:`profile_interval`); chi2_min is the lower of the fit and
        the profile: a profile point below the fit means the fit stopped short of the
        optimum, and ``fits`` holds a better start.
    """
    numerics = PhysicalNumerics() if numerics is None else numerics
    fixed = dict(fixed or {})
    grid = [float(g) for g in grid]
    b = float(best["values"][name])
    order = sorted([i for i, g in enumerate(grid) if g < b], key=lambda i: -grid[i]) + \
        sorted([i for i, g in enumerate(grid) if g >= b], key=lambda i: grid[i])
    out, fits = [None] * len(grid), [None] * len(grid)
    first = {k: v for k, v in best["values"].items() if k != name and k not in fixed}
    start = first
    for n, i in enumerate(order):
        if n > 0 and (grid[i] >= b) != (grid[order[n - 1]] >= b):
            start = first                      # the upward walk starts again at the fit
        try:
            r = fit_physical(obj, start=_within_capacity(obj, {**start, name: grid[i]}, fixed, numerics, name),
                             fixed=fixed, numerics=numerics, maxiter=maxiter, hold=(name,), extra=extra)
        except ValueError as e:
            # beyond what the model can evaluate (check_capacity): no chi2 there
            out[i], fits[i] = float("nan"), None
            if progress is not None:
                progress(name, grid[i], float("nan"))
            print(f"profile {name} = {grid[i]:.3g}: {e}", file=sys.stderr, flush=True)
            continue
        out[i] = r["chi2"]
        fits[i] = {k: float(v) for k, v in r["values"].items()}
        start = {k: v for k, v in r["values"].items() if k != name and k not in fixed}
        if progress is not None:
            progress(name, grid[i], r["chi2"])
    return {"values": grid, "chi2": out, "fits": fits}
