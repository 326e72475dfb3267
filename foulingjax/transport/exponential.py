"""Exact (exponential) integration of the particle - fluid-velocity-seen system over one
step with coefficients frozen at the start of the step, for any ratio of the step to the
particle relaxation time and to the fluid time scale.

Per velocity component, in any consistent units:

    dx   = U_p dt
    dU_p = (U_s - U_p) / tau_p dt + g dt + K dW'
    dU_s = (C - U_s) / T dt + B dW

with tau_p the particle relaxation time, T the (crossing-trajectory corrected) Lagrangian
time of the fluid seen, C the value U_s relaxes to (the mean fluid velocity plus T times
the other drift terms), g a constant acceleration, K the Brownian and B the fluid
diffusion coefficients. The system is linear with additive noise, so its step is
Gaussian with mean and covariance known in closed form (the analytical-integration
schemes of Minier, Peirano & Chibbaro 2003, Monte Carlo Methods Appl. 9, 93-133).
The closed forms divide by (1/T - 1/tau_p) and lose every digit to cancellation when
both rates times dt are small; here they are instead computed, once per run, by Van
Loan's block matrix exponential (Van Loan 1978, IEEE Trans. Autom. Control 23, 395-404)
in double precision on a grid of log(dt / T), and interpolated per particle and step
(the step and tau_p are fixed in a run; T varies with the particle's position).

The deviation d = (x - x0 - V dt, U_p - V, U_s - C), V = C + g tau_p, evolves as
d' = Phi(dt/T) d + B L(dt/T) xi + (Brownian part), xi ~ N(0, I_3); the Brownian part is
the exact (x, U_p) increment of :func:`foulingjax.transport.langevin.exact_step`
(independent of T). Limits: T -> infinity freezes U_s; T -> 0 makes U_s relax to C
within the step; tau_p -> 0 (tracer) is the caller's choice of a small tau_p (the table
stays exact for any dt / tau_p).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from scipy.linalg import expm

__all__ = ["ExponentialTable", "exponential_table", "exponential_coefficients", "packed_coefficients",
           "van_loan", "PACKED"]

#: log(dt / T) grid of the table: below its first node the fluid relaxation within a
#: step is below 1e-7 of U_s - C; above its last (T below 1e-7 dt) the coefficients are
#: those of the last node.
_S_MIN, _S_MAX, _N_NODES = -16.0, 16.0, 1281


def van_loan(a, b, dt):
    """(Phi, Q): the exact transition matrix and the covariance per unit B^2 of the
    deviation (x, U_p, U_s) over a step dt, for rates a = 1/T and b = 1/tau_p (NumPy,
    float64). Van Loan's block exponential expm([[-M, S], [0, M^T]] h) = [[., F12], [0,
    F22]], Phi_h = F22^T, Q_h = Phi_h F12, over a sub-step h = dt / 2^k with (a + b) h <= 1
    (the block holds exp(+M h), which would overflow for a stiff step), then k doublings
    Phi_2h = Phi_h^2, Q_2h = Q_h + Phi_h Q_h Phi_h^T (both exact)."""
    k = int(max(0, np.ceil(np.log2(max((a + b) * dt, 1.0)))))
    h = dt / 2.0**k
    M = np.array([[0.0, 1.0, 0.0], [0.0, -b, b], [0.0, 0.0, -a]])
    S = np.diag([0.0, 0.0, 1.0])
    big = np.block([[-M, S], [np.zeros((3, 3)), M.T]]) * h
    E = expm(big)
    phi = E[3:, 3:].T
    q = phi @ E[:3, 3:]
    for _ in range(k):
        q = q + phi @ q @ phi.T
        phi = phi @ phi
    return phi, 0.5 * (q + q.T)


def _chol3(q):
    """Lower Cholesky factor of a 3x3 covariance, rank-deficient parts set to 0 (x has no
    direct noise, so Q_xx can be at rounding level)."""
    l = np.zeros((3, 3))
    d0 = max(q[0, 0], 0.0)
    l[0, 0] = np.sqrt(d0)
    inv0 = 1.0 / l[0, 0] if l[0, 0] > 1e-300 else 0.0
    l[1, 0] = q[1, 0] * inv0
    l[2, 0] = q[2, 0] * inv0
    d1 = max(q[1, 1] - l[1, 0] ** 2, 0.0)
    l[1, 1] = np.sqrt(d1)
    inv1 = 1.0 / l[1, 1] if l[1, 1] > 1e-300 * max(1.0, np.sqrt(q[1, 1])) else 0.0
    l[2, 1] = (q[2, 1] - l[2, 0] * l[1, 0]) * inv1
    l[2, 2] = np.sqrt(max(q[2, 2] - l[2, 0] ** 2 - l[2, 1] ** 2, 0.0))
    return l


class ExponentialTable(NamedTuple):
    """Interpolation table over s = log(dt / T): ``s0``, ``ds`` (floats), ``phi`` (n, 3,
    3) and ``chol`` (n, 3, 3) (lower Cholesky factor of Q per unit B^2), and ``packed``
    (n, 14): the entries a step needs, :data:`PACKED` (``m_*``: the Cholesky factor of
    the (U_p, U_s) block alone, for components whose position is not tracked), for the
    step ``dt`` and relaxation time ``tau_p`` it was built for."""

    s0: float
    ds: float
    phi: jnp.ndarray
    chol: jnp.ndarray
    packed: jnp.ndarray
    dt: float
    tau_p: float


#: Columns of ``ExponentialTable.packed``.
PACKED = ("phi_xp", "phi_xs", "phi_pp", "phi_ps", "phi_ss", "l_xx", "l_px", "l_pp", "l_sx", "l_sp",
          "l_ss", "m_pp", "m_sp", "m_ss")


def exponential_table(tau_p: float, dt: float, dtype=jnp.float64) -> ExponentialTable:
    """Build the table for relaxation time ``tau_p`` and step ``dt`` (same time unit,
    both > 0) in float64 and store it in ``dtype``. Cost: 1281 6x6 matrix exponentials."""
    if not (np.isfinite(tau_p) and tau_p > 0):
        raise ValueError(f"tau_p must be > 0 and finite, got {tau_p!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
    s = np.linspace(_S_MIN, _S_MAX, _N_NODES)
    phis, chols, packed = [], [], []
    # a tau_p within 1e-7 of T makes no difference to the exponentials (no division by
    # a - b here), so no perturbation is needed
    for si in s:
        a = np.exp(si) / dt
        phi, q = van_loan(a, 1.0 / tau_p, dt)
        l = _chol3(q)
        q2 = np.zeros((3, 3))
        q2[1:, 1:] = q[1:, 1:]
        q2[0, 0] = 1.0
        m = _chol3(q2)
        phis.append(phi)
        chols.append(l)
        packed.append([phi[0, 1], phi[0, 2], phi[1, 1], phi[1, 2], phi[2, 2], l[0, 0], l[1, 0], l[1, 1],
                       l[2, 0], l[2, 1], l[2, 2], m[1, 1], m[2, 1], m[2, 2]])
    return ExponentialTable(s0=float(s[0]), ds=float(s[1] - s[0]),
                            phi=jnp.asarray(np.array(phis), dtype),
                            chol=jnp.asarray(np.array(chols), dtype),
                            packed=jnp.asarray(np.array(packed), dtype), dt=float(dt),
                            tau_p=float(tau_p))


def exponential_coefficients(table: ExponentialTable, dt_over_T):
    """(Phi, L) at dt / T (array of any shape; clipped to the table), linear in log(dt/T)
    between nodes: arrays of shape (..., 3, 3)."""
    s = jnp.log(jnp.maximum(dt_over_T, 1e-300))
    u = jnp.clip((s - table.s0) / table.ds, 0.0, table.phi.shape[0] - 1.000001)
    i = jnp.floor(u).astype(jnp.int32)
    w = (u - i)[..., None, None]
    phi = table.phi[i] * (1.0 - w) + table.phi[i + 1] * w
    chol = table.chol[i] * (1.0 - w) + table.chol[i + 1] * w
    return phi, chol


def packed_coefficients(table: ExponentialTable, dt_over_T, names=None):
    """The :data:`PACKED` entries at dt / T (array of any shape): shape (..., 14), one
    gather per node; ``names``: only these entries, in this order (shape (..., len(names)))."""
    packed = table.packed if names is None else table.packed[:, [PACKED.index(k) for k in names]]
    s = jnp.log(jnp.maximum(dt_over_T, 1e-300))
    u = jnp.clip((s - table.s0) / table.ds, 0.0, packed.shape[0] - 1.000001)
    i = jnp.floor(u).astype(jnp.int32)
    w = (u - i)[..., None]
    return packed[i] * (1.0 - w) + packed[i + 1] * w
