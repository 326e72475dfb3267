"""Least-squares fits: L-BFGS (optax), Levenberg-Marquardt or Adam; multi-start,
convergence report.

A fit minimises chi2(z) = sum r_i(z)^2 + sum prior_j(z)^2 over the unconstrained
parameters z (:class:`~foulingjax.calibrate.parameters.ParameterSet`), where the
residual function returns weighted residuals (model - data) / sigma (in log space for
data spanning decades: :func:`log_residuals`). Monte Carlo observables must use fixed
keys (common random numbers) so that chi2 is a smooth deterministic function of z.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .parameters import ParameterSet

__all__ = ["FitResult", "fit", "residuals", "log_residuals", "chi2_function", "Checkpoint"]


def residuals(model, data, sigma):
    """(model - data) / sigma."""
    return (model - data) / sigma


def log_residuals(model, data, sigma_log10):
    """(log10 model - log10 data) / sigma_log10: least squares in log space for data
    spanning decades (sigma_log10 the uncertainty of log10 data)."""
    return (jnp.log10(model) - jnp.log10(data)) / sigma_log10


def _call(residual_fn, v, data):
    return residual_fn(v) if data is None else residual_fn(v, data)


def chi2_function(residual_fn, pset: ParameterSet, data=None):
    """z -> chi2 including the Gaussian priors (``data``, if given, is passed as the
    residual function's second argument)."""

    def chi2(z):
        v = pset.unpack(z)
        r = _call(residual_fn, v, data)
        rp = pset.prior_residuals(v)
        return jnp.sum(r**2) + jnp.sum(rp**2)

    return chi2


def lbfgs_step_fn(opt, f):
    """Jitted optax L-BFGS step(z, state, aux) for a loss f(z, aux): ``aux`` (data, a
    held parameter value) is an argument, so one compile serves every value of it."""

    @jax.jit
    def step(z, state, aux):
        fz = lambda zz: f(zz, aux)  # noqa: E731
        value, grad = optax.value_and_grad_from_state(fz)(z, state=state)
        updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=fz)
        return optax.apply_updates(z, updates), state, value, grad

    return step


@functools.lru_cache(maxsize=64)
def _lbfgs_step(residual_fn, params):
    """Jitted L-BFGS step, cached per (residual function, parameter declaration) so that
    repeated fits of new data sets with the same model compile once."""
    pset = ParameterSet(list(params))
    opt = optax.lbfgs()

    def f(z, data):
        return chi2_function(residual_fn, pset, data)(z)

    step = lbfgs_step_fn(opt, f)
    # one compiled value-and-gradient serves both the final value and the final gradient
    # (two separate jits cost a second compile of the model, ~3 s for the Li glass fit)
    vg = jax.jit(jax.value_and_grad(f))

    return opt, (lambda z, d: vg(z, d)[0]), (lambda z, d: vg(z, d)[1]), step


@dataclass
class FitResult:
    """Result of :func:`fit` (the best start).

    Attributes:
        values: fitted values of all parameters (fixed ones included), by name.
        z: the unconstrained optimum of the free parameters.
        chi2: chi2 at the optimum, priors included.
        n_data: number of residuals of the residual function (priors not counted).
        n_free: number of free parameters.
        converged: whether the (projected) gradient met the tolerance.
        message: the convergence report.
        n_evaluations: loss evaluations over all starts (line-search steps included;
            Levenberg-Marquardt: every residual evaluation and every Jacobian).
        iterations: optimiser iterations over all starts.
        wall_time_s: wall time of the fit, s.
        method: "lbfgs", "lm" or "adam".
        starts: one dict per start: ``start`` (its values, None for the declared start),
            ``chi2``, ``converged``, ``message``.
        at_bounds: free parameters pinned at a bound at the optimum ("name (lower|upper)").
        pinned: the same parameters by name alone.
    """

    values: dict
    z: np.ndarray
    chi2: float
    n_data: int
    n_free: int
    converged: bool
    message: str
    n_evaluations: int
    iterations: int
    wall_time_s: float
    method: str
    starts: list = field(default_factory=list)
    #: free parameters pinned at a bound at the optimum ("name (lower|upper)")
    at_bounds: list = field(default_factory=list)
    #: the same parameters by name alone
    pinned: list = field(default_factory=list)

    @property
    def reduced_chi2(self):
        """chi2 / (n_data - n_free), the degrees of freedom floored at 1."""
        dof = max(self.n_data - self.n_free, 1)
        return self.chi2 / dof


def _run_lbfgs_f(f, z0, maxiter, gtol):
    """L-BFGS on a plain function z -> chi2 (not cached; used by profile likelihoods)."""
    opt = optax.lbfgs()
    step = lbfgs_step_fn(opt, lambda z, aux: f(z))
    vg = jax.jit(jax.value_and_grad(f))
    return _lbfgs_loop(opt, lambda z: vg(z)[0], lambda z: vg(z)[1], step, z0, None, maxiter, gtol)


def _run_lbfgs(residual_fn, pset, data, z0, maxiter, gtol, ckpt=None, start=0):
    opt, fval, fgrad, step = _lbfgs_step(residual_fn, tuple(pset.parameters))
    return _lbfgs_loop(opt, lambda z: fval(z, data), lambda z: fgrad(z, data),
                       lambda z, s, d: step(z, s, data), z0, data, maxiter, gtol, ckpt, start, pset)


class Checkpoint:
    """Resumable optimiser state in an HDF5 file: one group per (tag, start) slot with
    the iterate, the flattened optax state, the iteration and evaluation counts, and,
    once a start has finished, its result. Written atomically (write-and-rename) after
    every ``every`` iterations, so an interruption loses at most those iterations and a
    resumed fit continues from the same state (same result)."""

    def __init__(self, path, every=1, tag=""):
        from pathlib import Path

        self.path, self.every, self.tag = Path(path), max(int(every), 1), tag
        self.slots = {}
        if self.path.exists():
            from ..io import read_h5

            self.slots = read_h5(self.path).get("slots", {})
        self._stop_after = None  # tests: simulate an interruption after n saves

    def _key(self, start):
        return f"{self.tag}start{start}"

    def load(self, start):
        """The saved fields of a slot.

        Args:
            start: the start index (or a slot name such as ``"0done"``), prefixed with ``tag``.

        Returns:
            The dict saved for that slot, or None if there is none.
        """
        return self.slots.get(self._key(start))

    def save(self, start, **fields):
        """Store the fields of a slot and rewrite the whole file atomically.

        Args:
            start: the start index (or a slot name), prefixed with ``tag``.
            **fields: arrays, numbers, strings or dicts of them (:func:`foulingjax.io.write_h5`).
        """
        from ..io import write_h5

        self.slots[self._key(start)] = fields
        write_h5(self.path, {"slots": self.slots})
        if self._stop_after is not None:
            self._stop_after -= 1
            if self._stop_after <= 0:
                raise KeyboardInterrupt("simulated interruption (test)")


def _projected_norm(grad, z, pset):
    """|grad| without the components of parameters pinned at a bound (ParameterSet.at_bounds)."""
    g = np.asarray(grad, float)
    if pset is None:
        return float(np.linalg.norm(g)), []
    mask, names = pset.at_bounds(z, g)
    return float(np.linalg.norm(np.where(mask, 0.0, g))), names


def _strong_types(state):
    """optax's L-BFGS init state holds weakly typed scalars (the line-search info) that
    the step returns strongly typed: without this the jitted step traces and compiles
    twice, on its first and its second call (13 s of the Li glass fit on this CPU)."""
    return jax.tree_util.tree_map(lambda l: jnp.array(l, dtype=jnp.asarray(l).dtype), state)


def _lbfgs_loop(opt, fval, fgrad, step, z0, data, maxiter, gtol, ckpt=None, start=0, pset=None):
    state = _strong_types(opt.init(z0))
    z = z0
    n_eval, it, gnorm, value = 0, 0, np.inf, np.inf
    it0 = 0
    if ckpt is not None and (saved := ckpt.load(start)) is not None and "state" in saved:
        leaves, treedef = jax.tree_util.tree_flatten(state)
        got = [jnp.asarray(saved["state"][f"leaf{i:03d}"], dtype=jnp.asarray(l).dtype).reshape(jnp.shape(l))
               for i, l in enumerate(leaves)]
        state = jax.tree_util.tree_unflatten(treedef, got)
        z = jnp.asarray(saved["z"])
        it0, n_eval = int(saved["iteration"]), int(saved["n_eval"])
    for it in range(it0 + 1, maxiter + 1):
        z, state, value, grad = step(z, state, data)
        ls = optax.tree_utils.tree_get(state, "num_linesearch_steps")
        n_eval += 1 + (int(ls) if ls is not None else 0)
        gnorm, _ = _projected_norm(grad, z, pset)
        if not np.isfinite(float(value)):
            return z, float(value), False, it, n_eval, "loss became non-finite"
        if gnorm <= gtol * (1.0 + abs(float(value))):
            break
        if ckpt is not None and it % ckpt.every == 0:
            leaves = jax.tree_util.tree_leaves(state)
            ckpt.save(start, z=np.asarray(z), iteration=it, n_eval=n_eval,
                      state={f"leaf{i:03d}": np.asarray(l) for i, l in enumerate(leaves)})
    value = float(fval(z))
    g, pinned = _projected_norm(fgrad(z), z, pset)
    conv = g <= 10 * gtol * (1.0 + abs(value))
    what = "|projected grad|" if pinned else "|grad|"
    msg = (f"converged: {what} = {g:.2e}" if conv else
           f"not converged after {it} iterations: {what} = {g:.2e} > {gtol:.1e} (1 + chi2)")
    if pinned:
        msg += "; at a bound (the data pull further out): " + ", ".join(pinned)
    return z, value, conv, it, n_eval + 1, msg


@functools.lru_cache(maxsize=64)
def _lm_fns(residual_fn, params):
    """Jitted z, data -> (residuals, Jacobian) of a fit, priors included, cached per
    (residual function, parameter declaration) like :func:`_lbfgs_step`: one
    compilation. The Jacobian is forward-mode, one tangent per free parameter, which for
    a handful of parameters costs about as much as one reverse-mode gradient."""
    pset = ParameterSet(list(params))

    def r(z, data):
        v = pset.unpack(z)
        return jnp.concatenate([jnp.ravel(_call(residual_fn, v, data)), pset.prior_residuals(v)])

    both = jax.jit(jax.jacfwd(lambda z, d: (r(z, d),) * 2, has_aux=True))
    return lambda z, d: both(z, d)[::-1]


#: initial Levenberg-Marquardt damping (relative to diag J^T J) of :func:`fit`: the first
#: steps are short gradient-like steps, as L-BFGS's first line search is, and the damping
#: falls 3x per accepted step towards Gauss-Newton. A nearly undamped first step (1e-2)
#: crosses a ridge in the single-scale resuspension fit into the basin at the R_asp
#: bound (chi2 2505 against the 2225 that L-BFGS and this damping reach)
_LM_DAMPING = 10.0


def _run_lm(residual_fn, pset, data, z0, maxiter, gtol, ckpt=None, start=0):
    """Levenberg-Marquardt on chi2 = |r(z)|^2, priors included
    (:func:`foulingjax.column.fit.levenberg_marquardt`, box trust region), with the
    stopping rule of the L-BFGS loop: the projected gradient meets ``gtol`` (1 + chi2)
    (or no damping lowers chi2 any more). Checkpointed after every ``ckpt.every``
    accepted steps.

    Returns:
        (z, chi2, converged, iterations, evaluations, message); every trial step counts
        one evaluation (it yields residuals and Jacobian together).
    """
    from ..column.fit import levenberg_marquardt

    rj = _lm_fns(residual_fn, tuple(pset.parameters))
    resume = ckpt.load(start) if ckpt is not None else None
    if resume is not None and "lam" not in resume:  # a slot of another method: start afresh
        resume = None

    def save(state):
        if state["iteration"] % ckpt.every == 0:
            ckpt.save(start, **state)

    last = {}

    def stop(z, grad, chi2):
        last.update(z=np.asarray(z), grad=np.asarray(grad))
        return _projected_norm(grad, z, pset)[0] <= gtol * (1.0 + chi2)

    z, chi2, it, n_eval, conv, J = levenberg_marquardt(
        None, jnp.asarray(z0), maxiter=maxiter, lam0=_LM_DAMPING, compiled=lambda zz: rj(zz, data), resume=resume,
        save=save if ckpt is not None else None, stop=stop)
    if not np.isfinite(chi2):
        return z, chi2, False, it, n_eval, "loss became non-finite"
    # the gradient at the final z: the stopping test saw it last (every exit of the loop
    # passes through it at the final iterate), else one more evaluation
    if last and np.array_equal(last["z"], np.asarray(z)):
        grad = last["grad"]
    else:
        r, J = rj(z, data)
        grad = 2.0 * np.asarray(J, float).T @ np.asarray(r, float)
    gnorm, pinned = _projected_norm(grad, z, pset)
    what = "|projected grad|" if pinned else "|grad|"
    msg = (f"converged: {what} = {gnorm:.2e}" if conv else
           f"not converged after {it} iterations: {what} = {gnorm:.2e} > {gtol:.1e} (1 + chi2)")
    if pinned:
        msg += "; at a bound (the data pull further out): " + ", ".join(pinned)
    return z, chi2, conv, it, n_eval, msg


def _run_adam(f, z0, maxiter, gtol, learning_rate, ftol):
    opt = optax.adam(learning_rate)
    vg = jax.value_and_grad(f)

    @jax.jit
    def step(z, state):
        value, grad = vg(z)
        updates, state = opt.update(grad, state, z)
        return optax.apply_updates(z, updates), state, value, grad

    state = opt.init(z0)
    z = z0
    hist = []
    it = 0
    for it in range(1, maxiter + 1):
        z, state, value, grad = step(z, state)
        v = float(value)
        if not np.isfinite(v):
            return z, v, False, it, it, "loss became non-finite"
        hist.append(v)
        gnorm = float(jnp.linalg.norm(grad))
        if gnorm <= gtol * (1.0 + abs(v)):
            break
        if len(hist) > 50 and abs(hist[-50] - v) <= ftol * (1.0 + abs(v)):
            break
    value = float(f(z))
    g = float(jnp.linalg.norm(jax.grad(f)(z)))
    conv = g <= 1e3 * gtol * (1.0 + abs(value)) or (len(hist) > 50 and abs(hist[-50] - hist[-1]) <= ftol * (1 + abs(value)))
    msg = (f"converged: |grad| = {g:.2e}" if conv else
           f"not converged after {it} iterations: |grad| = {g:.2e}")
    return z, value, conv, it, it + 1, msg


def fit(residual_fn, pset: ParameterSet, method="lbfgs", maxiter=500, gtol=1e-8, starts=1,
        design="lhs", seed=0, learning_rate=0.05, ftol=1e-10, data=None,
        checkpoint: Checkpoint | None = None) -> FitResult:
    """Minimise chi2 from the parameters' start values and, with ``starts`` > 1, from
    ``starts - 1`` further points of a Latin-hypercube ("lhs") or Sobol design over the
    bounds; returns the best result, with every start's (chi2, converged) listed.

    ``residual_fn(values)`` or, with ``data``, ``residual_fn(values, data)``: passing the
    data as an argument (a pytree of arrays) lets repeated fits of the same model reuse
    the compiled step. ``checkpoint`` (L-BFGS, Levenberg-Marquardt): a
    :class:`Checkpoint`; finished starts are taken from it and an unfinished one
    continues from its saved state.

    ``method``: "lbfgs" (optax L-BFGS on chi2, reverse-mode gradients), "lm"
    (Levenberg-Marquardt on the residuals, forward-mode Jacobian, one tangent per free
    parameter; a second optimiser for the same objective, to check that a fit's
    minimum does not depend on the path to it) or "adam"."""
    if method not in ("lbfgs", "lm", "adam"):
        raise ValueError(f"method must be 'lbfgs', 'lm' or 'adam'; got {method!r}")
    t0 = time.perf_counter()
    f = chi2_function(residual_fn, pset, data)
    # the residual count from shapes only (an eager evaluation of the model costs seconds)
    n_data = int(np.prod(jax.eval_shape(lambda v, d: jnp.ravel(_call(residual_fn, v, d)), pset.values(),
                                        data).shape))
    points = [None] + (pset.design(starts - 1, design, seed) if starts > 1 else [])
    best, runs, total_eval, total_it = None, [], 0, 0
    for si, start in enumerate(points):
        z0 = pset.z0(start)
        done = checkpoint.load(f"{si}done") if checkpoint is not None else None
        if done is not None:
            z, val, conv, it, ne, msg = (jnp.asarray(done["z"]), float(done["chi2"]), bool(done["converged"]),
                                         int(done["iterations"]), int(done["n_eval"]), str(done["message"]))
        elif method in ("lbfgs", "lm"):
            run = _run_lbfgs if method == "lbfgs" else _run_lm
            z, val, conv, it, ne, msg = run(residual_fn, pset, data, z0, maxiter, gtol, checkpoint, si)
            if checkpoint is not None:
                checkpoint.save(f"{si}done", z=np.asarray(z), chi2=float(val), converged=int(conv),
                                iterations=it, n_eval=ne, message=msg)
        else:
            z, val, conv, it, ne, msg = _run_adam(f, z0, maxiter, gtol, learning_rate, ftol)
        total_eval += ne
        total_it += it
        runs.append({"start": start, "chi2": val, "converged": conv, "message": msg})
        if best is None or (np.isfinite(val) and val < best[1]):
            best = (z, val, conv, msg)
    z, val, conv, msg = best
    values = {k: float(v) for k, v in pset.unpack(z).items()}
    if method == "lbfgs":  # the compiled gradient of the L-BFGS step (cached), not a new compile
        gfin = _lbfgs_step(residual_fn, tuple(pset.parameters))[2](jnp.asarray(z), data)
    elif method == "lm":  # grad chi2 = 2 J^T r from the compiled Jacobian
        rr, JJ = _lm_fns(residual_fn, tuple(pset.parameters))(jnp.asarray(z), data)
        gfin = 2.0 * (JJ.T @ rr)
    else:
        gfin = jax.jit(jax.grad(f))(jnp.asarray(z))
    pmask, pinned = pset.at_bounds(z, gfin)
    return FitResult(values=values, z=np.asarray(z), chi2=float(val), n_data=n_data,
                     n_free=len(pset.free), converged=bool(conv), message=msg,
                     n_evaluations=total_eval, iterations=total_it,
                     wall_time_s=time.perf_counter() - t0, method=method, starts=runs, at_bounds=pinned,
                     pinned=[p.name for p, m in zip(pset.free, pmask) if m])
