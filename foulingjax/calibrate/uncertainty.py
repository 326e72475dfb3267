"""Uncertainty of fitted parameters: Gauss-Newton (Fisher) covariance and profile
likelihoods.

With weighted residuals r(z) (priors included as extra residuals), the Fisher matrix in
the unconstrained space is F = J^T J, J = dr/dz, and cov_z = F^-1 (times the reduced
chi-square when the residual weights are only relative: ``scale_by_chi2``). Intervals
are mapped back through the transforms, z_hat +- k sigma_z -> v, so they respect the
bounds and are asymmetric for log/logit parameters; the natural-space covariance uses
the delta method, cov_v = D cov_z D with D = dv/dz.

A parameter the residuals do not feel (F_ii < 1e-12: moving it by one unit in z moves no
residual by more than 1e-6 sigma, as for roughness when another mechanism carries the
attachment) is reported *unidentified*: its interval is its whole range (the bounds;
+-inf if unbounded), its std inf, and it is left out of the inversion (its rows of
cov_z are 0, so it propagates nothing: it changes no prediction either). A plain
pseudo-inverse would instead give it a zero-width interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

import optax

from .optimize import _call, _lbfgs_loop, _run_lbfgs_f, chi2_function, lbfgs_step_fn
from .parameters import ParameterSet

__all__ = ["Uncertainty", "gauss_newton", "profile_likelihood", "profile_intervals"]


@dataclass
class Uncertainty:
    """Gauss-Newton uncertainty of a fit (:func:`gauss_newton`, module docstring).

    Attributes:
        names: the free parameters, in the order of z.
        cov_z: covariance in the unconstrained space (rows and columns of unidentified parameters 0).
        cov: covariance of the values (delta method, D cov_z D).
        corr: correlation matrix of the values.
        std: standard deviation of each value, by name (inf when unidentified).
        intervals: name -> (lower, upper), z_hat +- k sigma_z mapped back through the transform
            (the whole range when unidentified).
        reduced_chi2: sum of squared residuals (priors included) / (residual count - free parameters).
        unidentified: names the data do not constrain (module docstring), pinned ones excluded.
    """

    names: list
    cov_z: np.ndarray
    cov: np.ndarray
    corr: np.ndarray
    std: dict
    intervals: dict  # name -> (lower, upper) at +-2 sigma in z
    reduced_chi2: float
    unidentified: list = None  # names the data do not constrain (module docstring)


def _all_residuals(residual_fn, pset, data=None):
    def r(z):
        v = pset.unpack(z)
        return jnp.concatenate([jnp.ravel(_call(residual_fn, v, data)), pset.prior_residuals(v)])

    return r


def gauss_newton(residual_fn, pset: ParameterSet, z_hat, scale_by_chi2=False, k=2.0,
                 data=None, pinned=()) -> Uncertainty:
    """Gauss-Newton covariance at the optimum ``z_hat`` (forward-mode Jacobian: the
    number of parameters is small). ``pinned``: names of parameters the fit left at a
    bound (``FitResult.pinned``); their Jacobian also vanishes there, and they are
    reported at their bound rather than as unidentified (same whole-range interval)."""
    z_hat = jnp.asarray(z_hat)

    def rz(z, d):
        return _all_residuals(residual_fn, pset, d)(z)

    # compiled (data an argument): 5 s instead of 13 s eager for the Li glass fit on this CPU
    J, res = jax.jit(lambda z, d: (jax.jacfwd(rz)(z, d), rz(z, d)))(z_hat, data)
    n, p = J.shape
    # the definition of FitResult.reduced_chi2: chi2 (priors included) over the data
    # residuals (priors not counted) less the free parameters, floored at 1
    n_prior = int(np.size(pset.prior_residuals(pset.unpack(z_hat))))
    red = float(jnp.sum(res**2)) / max(n - n_prior - p, 1)
    F = np.asarray(J.T @ J)
    ident = np.diag(F) >= 1e-12
    cov_z = np.zeros_like(F)
    if ident.any():
        cov_z[np.ix_(ident, ident)] = np.linalg.pinv(F[np.ix_(ident, ident)])
    if scale_by_chi2:
        cov_z = cov_z * red
    D = np.asarray(pset.jacobian_diag(z_hat))
    cov = D[:, None] * cov_z * D[None, :]
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    sdz = np.sqrt(np.clip(np.diag(cov_z), 0, None))
    corr = cov / np.outer(np.where(sd > 0, sd, 1), np.where(sd > 0, sd, 1))
    intervals = {}
    for i, prm in enumerate(pset.free):
        if not ident[i]:
            sd[i] = np.inf
            intervals[prm.name] = (-np.inf if prm.lower is None else float(prm.lower),
                                   np.inf if prm.upper is None else float(prm.upper))
            continue
        lo = float(prm.from_z(z_hat[i] - k * sdz[i]))
        hi = float(prm.from_z(z_hat[i] + k * sdz[i]))
        intervals[prm.name] = (min(lo, hi), max(lo, hi))
    return Uncertainty(names=pset.names, cov_z=cov_z, cov=cov, corr=corr,
                       std={nm: float(s) for nm, s in zip(pset.names, sd)},
                       intervals=intervals, reduced_chi2=red,
                       unidentified=[prm.name for i, prm in enumerate(pset.free)
                                     if not ident[i] and prm.name not in pinned])


def profile_likelihood(residual_fn, pset: ParameterSet, name, grid, z_hat, maxiter=200, gtol=1e-8,
                       data=None):
    """chi2 minimised over the other free parameters with ``name`` fixed at each value
    of ``grid``; returns (grid, chi2_profile, other_values list). A flat valley shows
    a non-identifiable combination (R_asp and S_cov trade off)."""
    from dataclasses import replace

    idx = pset.names.index(name)
    z_hat = np.asarray(z_hat)
    z_other = np.delete(z_hat, idx)
    out, others = [], []
    for g in grid:
        params = [replace(p, value=float(g), fixed=True) if p.name == name else p for p in pset.parameters]
        sub = ParameterSet(params)
        f = chi2_function(residual_fn, sub, data)
        if len(sub.free) == 0:
            out.append(float(f(jnp.zeros((0,)))))
            others.append({})
            continue
        z, val, *_ = _run_lbfgs_f(f, jnp.asarray(z_other), maxiter, gtol)
        z_other = np.asarray(z)  # warm start along the profile
        out.append(float(val))
        others.append({k: float(v) for k, v in sub.unpack(z).items() if k != name})
    return np.asarray(grid), np.asarray(out), others


def _profile_runner(residual_fn, pset: ParameterSet, idx, data):
    """One compiled L-BFGS step for chi2 with free parameter ``idx`` held at an
    unconstrained value t passed as an argument (so every point of a profile reuses
    it, instead of compiling a new fixed-parameter problem per point)."""
    chi2 = chi2_function(residual_fn, pset, None) if data is None else None
    opt = optax.lbfgs()

    def f(zo, aux):
        t, d = aux
        z = jnp.concatenate([zo[:idx], jnp.reshape(t, (1,)).astype(zo.dtype), zo[idx:]])
        return chi2(z) if data is None else chi2_function(residual_fn, pset, d)(z)

    step = lbfgs_step_fn(opt, f)
    fv, fg = jax.jit(f), jax.jit(jax.grad(f))
    others = ParameterSet([p for i, p in enumerate(pset.free) if i != idx])

    def run(zo0, t, maxiter, gtol):
        aux = (jnp.asarray(t, float), data)
        if zo0.size == 0:
            return zo0, float(fv(zo0, aux))
        z, val, *_ = _lbfgs_loop(opt, lambda z: fv(z, aux), lambda z: fg(z, aux),
                                 lambda z, st, d: step(z, st, aux), zo0, None, maxiter, gtol, pset=others)
        return z, float(val)

    return run


def profile_intervals(residual_fn, pset: ParameterSet, z_hat, names=None, delta=4.0, sigma_z=None,
                      data=None, maxiter=100, gtol=1e-8, n_bisect=10, z_limit=12.0):
    """Profile-likelihood intervals {name: (lower, upper)}: the range of each parameter
    over which chi2 minimised over all the others stays within ``delta`` of the
    minimum (delta = 4: the 2-sigma interval of one parameter, by Wilks' theorem).

    Unlike the Gauss-Newton interval (a quadratic approximation at the optimum) this
    follows the curved valley of a non-linear model, as R_asp and S_cov trade off.
    Each side is bracketed outward from the optimum in steps of the Gauss-Newton
    sigma_z (``sigma_z``, or computed) doubling each time, then bisected in the
    unconstrained variable. A side on which chi2 stays below the threshold out to
    |z| = ``z_limit`` (a bounded parameter within ~1e-5 of its bound) reports the
    bound: the data do not limit the parameter there."""
    z_hat = jnp.asarray(z_hat)
    names = pset.names if names is None else names
    chi_min = float(chi2_function(residual_fn, pset, data)(z_hat))
    target = chi_min + delta
    if sigma_z is None:
        sigma_z = np.sqrt(np.clip(np.diag(gauss_newton(residual_fn, pset, z_hat, data=data).cov_z), 0, None))
    out = {}
    for name in names:
        idx = pset.names.index(name)
        prm = pset.free[idx]
        run = _profile_runner(residual_fn, pset, idx, data)
        t0 = float(z_hat[idx])
        zo_hat = jnp.concatenate([z_hat[:idx], z_hat[idx + 1:]])
        # the first step: the Gauss-Newton sigma, kept within [1e-3, 2] in z (at a bound the
        # Gauss-Newton sigma means nothing: dv/dz -> 0 there)
        sz = float(sigma_z[idx]) if np.isfinite(sigma_z[idx]) and sigma_z[idx] > 0 else 1.0
        step = min(max(sz, 1e-3), 2.0)
        ends = []
        for side in (-1.0, 1.0):
            if prm.bounded and side * t0 >= z_limit:  # pinned at this bound: the data do not limit it
                ends.append(float(prm.from_z(jnp.asarray(t0))))
                continue
            t_in, zo_in, c_in = t0, zo_hat, chi_min
            t_out = None
            k = 0
            while True:
                t = t0 + side * step * 2.0**k
                bounded_end = prm.bounded and side * t >= z_limit
                if bounded_end:
                    t = float(side * z_limit)
                zo, c = run(zo_in, t, maxiter, gtol)
                if c >= target:
                    t_out, c_out = t, c
                    break
                t_in, zo_in, c_in = t, zo, c
                if bounded_end or k >= 40:
                    break
                k += 1
            if t_out is None:  # not limited by the data on this side
                ends.append(float(prm.from_z(jnp.asarray(t_in))))
                continue
            for _ in range(n_bisect):
                tm = 0.5 * (t_in + t_out)
                zo, c = run(zo_in, tm, maxiter, gtol)
                if c >= target:
                    t_out, c_out = tm, c
                else:
                    t_in, zo_in, c_in = tm, zo, c
            # linear interpolation of chi2 on the last bracket
            w = (target - c_in) / max(c_out - c_in, 1e-300)
            ends.append(float(prm.from_z(jnp.asarray(t_in + w * (t_out - t_in)))))
        out[name] = (min(ends), max(ends))
    return out
