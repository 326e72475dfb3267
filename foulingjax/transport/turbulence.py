"""Homogeneous-turbulence fluid velocity seen (Henry's perspective, one-point PDF approach,
Langevin equations of the particle and of the fluid velocity seen):

    dx = U dt
    dU = (U_s - U) / tau_p dt + K_Br dW'                 K_Br = sqrt(2 k_B T / (m tau_p))
    dU_s = -(U_s - <U_f>) / T_L* dt + sqrt(2 sigma^2 / T_L*) dW

per velocity component, with T_L* the Lagrangian time scale of the fluid seen by the
particle and sigma^2 the variance of the fluid velocity fluctuations (homogeneous,
isotropic turbulence: the drift A = -(U_s - <U_f>)/T_L* and diffusion B = sqrt(2 sigma^2 /
T_L*) of Henry's dU_s = A dt + B dW). Crossing-trajectory corrections to T_L* (Csanady)
are the user's choice of ``lagrangian_time``.

The system is linear with additive noise, so one step of any length is exact:
:func:`exact_turbulent_step` propagates the mean with Phi = expm(M dt) and adds Gaussian
noise with the exact covariance Q = int_0^dt expm(M s) S expm(M s)^T ds (Van Loan's block
exponential), for the state (x, U, U_s) of each component. Stable for any dt / tau_p and
dt / T_L*. Limits used by the tests: stationary var(U_s) = sigma^2;
var(U) = sigma^2 T_L / (T_L + tau_p) + k_B T / m; long-time dispersion coefficient
D = sigma^2 T_L + k_B T tau_p / m (Taylor; the particle inertia drops out).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.linalg import expm

from ..constants import BOLTZMANN

__all__ = ["TurbulenceParams", "turbulent_transition", "exact_turbulent_step", "run_turbulent",
           "stationary_particle_variance", "long_time_diffusivity"]


class TurbulenceParams(NamedTuple):
    """tau_p (s), mass (kg) and temperature (K) of the particle (mass 0 or temperature 0
    switch the Brownian term off); sigma: rms fluid velocity fluctuation (m/s);
    lagrangian_time: T_L* (s); mean_velocity: <U_f> (m/s, per component or scalar)."""

    tau_p: float
    sigma: float
    lagrangian_time: float
    mass: float = 0.0
    temperature: float = 0.0
    mean_velocity: float = 0.0


def _kbr2(p: TurbulenceParams):
    if p.mass == 0 or p.temperature == 0:
        return 0.0
    return 2.0 * BOLTZMANN * p.temperature / (p.mass * p.tau_p)


def turbulent_transition(p: TurbulenceParams, dt):
    """(Phi, L, c): the exact step y' = Phi y + c + L xi for y = (x, U, U_s) of one
    component, xi ~ N(0, I_3); c carries the mean fluid velocity."""
    tp, tl = p.tau_p, p.lagrangian_time
    M = jnp.array([[0.0, 1.0, 0.0], [0.0, -1.0 / tp, 1.0 / tp], [0.0, 0.0, -1.0 / tl]])
    S = jnp.diag(jnp.array([0.0, _kbr2(p), 2.0 * p.sigma**2 / tl]))
    # Van Loan: expm([[-M, S], [0, M^T]] dt) = [[., F12], [0, F22]]; Q = F22^T F12
    Z = jnp.zeros((3, 3))
    big = jnp.block([[-M, S], [Z, M.T]]) * dt
    E = expm(big)
    Phi = E[3:, 3:].T
    Q = Phi @ E[:3, 3:]
    Q = 0.5 * (Q + Q.T)
    # Cholesky with a jitter relative to the scale (x has no direct noise)
    jitter = 1e-14 * jnp.max(jnp.abs(jnp.diag(Q)))
    L = jnp.linalg.cholesky(Q + jitter * jnp.eye(3))
    # constant forcing by <U_f>: the steady solution shifts U and U_s by <U_f> and x by
    # <U_f> dt; exact for a constant mean
    c = jnp.array([1.0, 0.0, 0.0])
    return Phi, L, c


def exact_turbulent_step(key, y, p: TurbulenceParams, dt, trans=None):
    """One exact step of (x, U, U_s) arrays of shape (..., 3 [state], d [components]) ...
    here y has shape (n, 3, d): per particle, the three state variables by d components."""
    Phi, L, c = turbulent_transition(p, dt) if trans is None else trans
    mu = p.mean_velocity
    # work on fluctuations about the mean flow: x' = x - <U> t handled by adding <U> dt
    yf = y - jnp.asarray([0.0, 1.0, 1.0])[None, :, None] * mu
    xi = jax.random.normal(key, y.shape, y.dtype)
    yn = jnp.einsum("ij,njd->nid", Phi, yf) + jnp.einsum("ij,njd->nid", L, xi)
    return yn + jnp.asarray([0.0, 1.0, 1.0])[None, :, None] * mu + c[None, :, None] * (mu * dt)


def run_turbulent(key, y0, p: TurbulenceParams, dt, n_steps):
    """Scan ``n_steps`` exact steps; returns the final state (n, 3, d)."""
    trans = turbulent_transition(p, dt)

    def body(y, k):
        return exact_turbulent_step(k, y, p, dt, trans), None

    y, _ = jax.lax.scan(body, y0, jax.random.split(key, n_steps))
    return y


def stationary_particle_variance(p: TurbulenceParams):
    """var(U) at stationarity: sigma^2 T_L / (T_L + tau_p) + k_B T / m."""
    kt = 0.0 if (p.mass == 0 or p.temperature == 0) else BOLTZMANN * p.temperature / p.mass
    return p.sigma**2 * p.lagrangian_time / (p.lagrangian_time + p.tau_p) + kt


def long_time_diffusivity(p: TurbulenceParams):
    """Taylor dispersion coefficient sigma^2 T_L + k_B T tau_p / m (per component)."""
    kt = 0.0 if (p.mass == 0 or p.temperature == 0) else BOLTZMANN * p.temperature / p.mass
    return p.sigma**2 * p.lagrangian_time + kt * p.tau_p
