"""``foulingjax bench calibration``: cost of the calibration loss, of its gradient, their
ratio, and the wall time of the demo fit, measured in one process.

The loss is the demo's (``foulingjax fit --demo``: the Li glass-bead columns from the
packaged data): chi2 of log10 alpha at 6, 20 and 50 mM plus the Gaussian priors, six
parameters, rough-surface attachment with the Poisson count marginalised exactly plus
secondary-minimum retention. The gradient is also
checked against central finite differences of the same compiled loss, so the timed
function is the right one.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np


def _best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t0)
    return min(ts)


def run_calibration_bench(repeat=3, demo_fit=True, config=None):
    """Times of the loss and its gradient (best of ``repeat``), the gradient's check
    against central differences, and with ``demo_fit`` the demo fit's wall time.
    ``config``: another column-fit config (default: the packaged demo's)."""
    from importlib.resources import files

    from ..calibrate.column_fit import load_column_problem, make_residual_fn, run_column_fit
    from ..calibrate.optimize import chi2_function

    problem = load_column_problem(str(config or files("foulingjax") / "data" / "li_glass.toml"))
    pset = problem.pset
    n_window, _, draws = problem.window(pset.values())  # the window the demo fit starts with
    rfn = make_residual_fn(problem, n_window)
    loss = jax.jit(lambda z, d: chi2_function(rfn, pset, d)(z))
    grad = jax.jit(jax.grad(lambda z, d: chi2_function(rfn, pset, d)(z)))
    z = jnp.asarray(pset.z0())
    t0 = time.perf_counter()
    jax.block_until_ready(loss(z, draws))
    compile_loss = time.perf_counter() - t0
    t0 = time.perf_counter()
    g = jax.block_until_ready(grad(z, draws))
    compile_grad = time.perf_counter() - t0
    loss_s = _best(lambda: loss(z, draws), repeat)
    grad_s = _best(lambda: grad(z, draws), repeat)
    h = 1e-5
    fd = np.array([(float(loss(z.at[i].add(h), draws)) - float(loss(z.at[i].add(-h), draws))) / (2 * h)
                   for i in range(z.size)])
    # relative to the gradient's size: parameters the loss hardly feels (roughness, when
    # the secondary minimum carries the attachment) have gradients of round-off size
    rel = float(np.max(np.abs(np.asarray(g) - fd)) / max(float(np.max(np.abs(fd))), 1e-300))
    out = {"loss_s": loss_s, "grad_s": grad_s, "grad_over_forward": grad_s / loss_s,
           "compile_loss_s": compile_loss, "compile_grad_s": compile_grad,
           "n_parameters": int(z.size), "n_conditions": len(problem.conditions),
           "grad_fd_max_rel_error": rel, "dtype": str(jnp.result_type(float)),
           "backend": jax.default_backend(), "n_devices": jax.device_count()}
    if demo_fit:
        t0 = time.perf_counter()
        res, unc, *_ = run_column_fit(problem, maxiter=200)
        out["demo_fit_wall_time_s"] = time.perf_counter() - t0
        out["demo_fit_converged"] = bool(res.converged)
        out["demo_fit_reduced_chi2"] = float(res.reduced_chi2)
        out["demo_fit_n_evaluations"] = int(res.n_evaluations)
    return out
