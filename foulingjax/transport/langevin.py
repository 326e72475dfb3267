"""Langevin transport of colloids (Henry's perspective, "Equations of particle motions" and
"one-point pdf" slides), the first part of the transport model.

Model (per component, fluid velocity seen U_s frozen over a step):

    dx = U dt,    dU = (U_s - U) / tau_p dt + a dt + K_Br dW,    K_Br = sqrt(2 k_B T / (m tau_p)),

a the constant acceleration (gravity and buoyancy). Two integrators:

* :func:`exact_step` integrates the linear relaxation exactly over a step (the
  exponential integrator of the Minier-Peirano / Ermak-Buckholz type): the mean of
  (x, U) is propagated with exp(-dt/tau_p) and the Gaussian increment has the exact
  joint covariance. It is stable for any dt / tau_p and reduces to Brownian dynamics
  dx = U_s dt + a tau_p dt + sqrt(2 D dt) N, D = k_B T tau_p / m, as dt / tau_p -> inf.
  It assumes additive noise and U_s, a constant over the step (exact for uniform flow;
  first order in dt where U_s varies along the path).
* :func:`euler_maruyama_diffrax` solves the same SDE with diffrax's Euler-Maruyama
  (``diffrax.Euler`` on a MultiTerm(ODETerm, ControlTerm)); explicit, so it requires
  dt < 2 tau_p and raises otherwise, naming the step and the limit.

Ensembles are vmapped over particles; :func:`run_exact` scans a fixed number of steps
and returns only the final state (long runs should stream observables, not store paths).
"""

from __future__ import annotations

from ..errors import StabilityError  # noqa: F401  (re-exported)
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..checks import nan_unless, require
from ..constants import BOLTZMANN, ROOM_TEMPERATURE

__all__ = ["LangevinParams", "relaxation_time", "diffusivity", "exact_step", "run_exact",
           "euler_maruyama_diffrax", "euler_maruyama_scan", "euler_maruyama_fast", "solve_diffrax",
           "DIFFRAX_SOLVERS", "StabilityError", "msd_exact", "shard_ensemble", "LANGEVIN_RANGES",
           "check_langevin"]




#: Allowed ranges (interval, unit) of the :class:`LangevinParams` fields.
LANGEVIN_RANGES = {
    "radius": ("(0, 1)", "m"),
    "particle_density": ("(0, 1e5]", "kg/m^3"),
    "viscosity": ("(0, 1e3]", "Pa s"),
    "temperature": ("(0, 1e4]", "K"),
}


def check_langevin(p):
    """Validate the fields of a :class:`LangevinParams` against :data:`LANGEVIN_RANGES`
    (a ValueError naming the field for concrete values; the traced validity otherwise)."""
    return require(LANGEVIN_RANGES, radius=p.radius, particle_density=p.particle_density, viscosity=p.viscosity,
                   temperature=p.temperature)


class LangevinParams(NamedTuple):
    """radius (m), particle_density (kg/m^3), viscosity (Pa s), temperature (K),
    acceleration (m/s^2, vector or scalar, gravity plus buoyancy)."""

    radius: float
    particle_density: float
    viscosity: float = 1.0e-3
    temperature: float = ROOM_TEMPERATURE
    acceleration: float = 0.0

    @property
    def mass(self):
        """Particle mass m = 4/3 pi R^3 rho_p (kg)."""
        return 4.0 / 3.0 * jnp.pi * self.radius**3 * self.particle_density


def relaxation_time(p: LangevinParams):
    """tau_p = m / (6 pi mu R) (Stokes drag; Henry's perspective: rho_p d_p^2 / (18 mu)).
    Fields of ``p`` outside :data:`LANGEVIN_RANGES` raise (concrete) or give NaN (traced)."""
    return nan_unless(check_langevin(p), p.mass / (6.0 * jnp.pi * p.viscosity * p.radius))


def diffusivity(p: LangevinParams):
    """Stokes-Einstein D = k_B T / (6 pi mu R) = k_B T tau_p / m. Fields of ``p`` outside
    :data:`LANGEVIN_RANGES` raise (concrete) or give NaN (traced)."""
    return nan_unless(check_langevin(p), _diffusivity(p))


def _diffusivity(p):
    return BOLTZMANN * p.temperature / (6.0 * jnp.pi * p.viscosity * p.radius)


def _phi3(r):
    """dt - 2 tau (1 - e^{-r}) + tau/2 (1 - e^{-2r}) divided by tau, r = dt/tau, without
    cancellation: r^3/3 - r^4/4 + 7 r^5/60 for small r."""
    big = r + 2.0 * jnp.expm1(-r) - 0.5 * jnp.expm1(-2.0 * r)
    rs = jnp.minimum(r, 1e-2)
    small = rs**3 / 3.0 - rs**4 / 4.0 + 7.0 * rs**5 / 60.0
    return jnp.where(r < 1e-2, small, big)


def exact_step(key, x, u, us, dt, p: LangevinParams):
    """One exact step of (x, U) (arrays of shape (..., dim)); returns (x', U').

    ``dt`` >= 0 s and finite; a negative step raises a ValueError (concrete) or gives NaN
    positions and velocities (traced)."""
    from ..checks import nan_unless, require_one
    return nan_unless(require_one("dt", dt, "[0, inf)", "s"), _exact_step(key, x, u, us, dt, p))


def _exact_step(key, x, u, us, dt, p: LangevinParams):
    tau = relaxation_time(p)
    kt_m = BOLTZMANN * p.temperature / p.mass  # = K^2 tau / 2
    r = dt / tau
    e1 = -jnp.expm1(-r)            # 1 - e^{-r}
    e2 = -jnp.expm1(-2.0 * r)      # 1 - e^{-2r}
    vinf = us + p.acceleration * tau
    mu_u = vinf + (u - vinf) * (1.0 - e1)
    mu_x = x + vinf * dt + (u - vinf) * tau * e1
    var_u = kt_m * e2
    var_x = 2.0 * kt_m * tau**2 * _phi3(r)
    cov = kt_m * tau * e1**2
    # Cholesky of [[var_x, cov], [cov, var_u]]
    l11 = jnp.sqrt(var_x)
    l21 = cov / jnp.where(l11 > 0, l11, 1.0)
    l22 = jnp.sqrt(jnp.maximum(var_u - l21**2, 0.0))
    k1, k2 = jax.random.split(key)
    n1 = jax.random.normal(k1, jnp.shape(x), jnp.result_type(x))
    n2 = jax.random.normal(k2, jnp.shape(x), jnp.result_type(x))
    return mu_x + l11 * n1, mu_u + l21 * n1 + l22 * n2


def run_exact(key, x0, u0, us_fn, dt, n_steps, p: LangevinParams):
    """Scan ``n_steps`` exact steps; us_fn(x) gives the fluid velocity seen (frozen over
    each step). x0, u0 of shape (n, dim). Returns the final (x, U)."""

    def body(carry, k):
        x, u = carry
        return exact_step(k, x, u, us_fn(x), dt, p), None

    (x, u), _ = lax.scan(body, (x0, u0), jax.random.split(key, n_steps))
    return x, u


def _check_em_step(dt, p):
    """Explicit Euler-Maruyama is stable for dt < 2 tau_p only; returns tau_p or raises."""
    tau = float(relaxation_time(p))
    if not dt < 2.0 * tau:
        raise StabilityError(f"time step dt = {dt:.3g} s exceeds the explicit stability limit "
                             f"2 tau_p = {2 * tau:.3g} s of Euler-Maruyama (relaxation time tau_p = {tau:.3g} s); "
                             "use the exact integrator (stable for any dt) or a smaller dt")
    return tau


def euler_maruyama_diffrax(key, x0, u0, us_fn, dt, n_steps, p: LangevinParams):
    """Euler-Maruyama through diffrax (additive noise on U only), one particle of
    dimension d per call (vmap for ensembles). Raises StabilityError for dt >= 2 tau_p.
    (= :func:`solve_diffrax` with ``solver="euler"``.)"""
    return solve_diffrax(key, x0, u0, us_fn, dt, n_steps, p, "euler")


DIFFRAX_SOLVERS = ("euler", "sra1", "shark")


def solve_diffrax(key, x0, u0, us_fn, dt, n_steps, p: LangevinParams, solver="euler", check=True):
    """The Langevin SDE through diffrax with a chosen solver, one particle per call
    (vmap for ensembles): ``euler`` (Euler-Maruyama, strong order 0.5 / weak 1), ``sra1``
    (Roessler's SRA1, additive noise, strong order 1.5 for additive noise) or ``shark``
    (ShARK, additive noise, strong order 1.5). The higher-order solvers need the
    space-time Levy area of the Brownian path, which UnsafeBrownianPath provides. All
    three are explicit in the drift: the step is checked against 2 tau_p (the
    stability map of ``foulingjax bench langevin`` shows where each one fails;
    ``check=False`` lets that map run them beyond the limit)."""
    import diffrax

    if solver not in DIFFRAX_SOLVERS:
        raise ValueError(f"solver must be one of {DIFFRAX_SOLVERS}; got {solver!r}")
    tau = _check_em_step(dt, p) if check else float(relaxation_time(p))
    d = x0.shape[-1]
    kbr = jnp.sqrt(2.0 * BOLTZMANN * p.temperature / (p.mass * tau))

    def drift(t, y, args):
        x, u = y[:d], y[d:]
        return jnp.concatenate([u, (us_fn(x) - u) / tau + p.acceleration])

    def diffusion(t, y, args):
        return jnp.concatenate([jnp.zeros((d, d)), kbr * jnp.eye(d)], axis=0)

    t1 = dt * n_steps
    if solver == "euler":
        bm = diffrax.UnsafeBrownianPath(shape=(d,), key=key)
        slv = diffrax.Euler()
    else:
        bm = diffrax.UnsafeBrownianPath(shape=(d,), key=key, levy_area=diffrax.SpaceTimeLevyArea)
        slv = diffrax.SRA1() if solver == "sra1" else diffrax.ShARK()
    terms = diffrax.MultiTerm(diffrax.ODETerm(drift), diffrax.ControlTerm(diffusion, bm))
    sol = diffrax.diffeqsolve(terms, slv, 0.0, t1, dt, jnp.concatenate([x0, u0]),
                              saveat=diffrax.SaveAt(t1=True), max_steps=n_steps + 1,
                              adjoint=diffrax.ForwardMode())
    y = sol.ys[-1]
    return y[:d], y[d:]


def _stream_seed(key):
    """The uint32 stream seed of the counter-based generator: an int as it is, a JAX PRNG
    key (typed, or raw uint32 (2,)) hashed to one word by ``jax.random.bits``."""
    if isinstance(key, (int, np.integer)):
        return int(key) & 0xFFFFFFFF
    k = jnp.asarray(key) if not hasattr(key, "dtype") else key
    if jax.dtypes.issubdtype(k.dtype, jax.dtypes.prng_key) or (k.shape == (2,) and k.dtype == jnp.uint32):
        return jax.random.bits(k, (), jnp.uint32)
    return k.astype(jnp.uint32)


def euler_maruyama_fast(key, x0, u0, us_fn, dt, n_steps, p: LangevinParams):
    """Euler-Maruyama in one ``lax.scan`` with the counter-based generator of
    :mod:`foulingjax.transport.fastrng` (splitmix64 + Box-Muller in the state's dtype)
    instead of threefry + erfinv: the random numbers, which dominate the step, cost a
    few integer operations per pair. The normals are drawn in float32 and cast to the
    state's dtype (a float64 state then keeps float64 positions and velocities; the
    increments carry 24-bit normals, an error of ~1e-7 relative per draw, far below any
    statistical error of an ensemble). Same scheme and stability limit as
    :func:`euler_maruyama_scan`.

    Args:
        key: a JAX PRNG key, or an int seed of the generator's stream.
        x0: positions (m).
        u0: velocities (m/s), an array of the shape of ``x0``.
        us_fn: fluid velocity seen, ``us_fn(x)`` (m/s).
        dt: step (s), at most the stability limit of :func:`euler_maruyama_scan`.
        n_steps: number of steps.
        p: the particle and fluid (:class:`LangevinParams`).

    Returns:
        (x, u) after ``n_steps`` steps.
    """
    from .fastrng import normals

    seed = _stream_seed(key)

    tau = _check_em_step(dt, p)
    kbr = jnp.sqrt(2.0 * BOLTZMANN * p.temperature / (p.mass * tau))
    dt_ = jnp.result_type(u0)
    sh = jnp.sqrt(dt).astype(dt_)

    def body(carry, k):
        x, u = carry
        z = normals(seed, k, jnp.shape(u), jnp.float32).astype(dt_)
        return (x + u * dt, u + ((us_fn(x) - u) / tau + p.acceleration) * dt + (kbr * sh) * z), None

    # float64: unroll=2 lets XLA fuse two steps into one pass over the ensemble, +25 % at
    # 1e5 and 1e6 particles on this CPU (measured; 3 and 4 give no more). float32: the
    # opposite, unrolling halves the rate (the generator's fused loop is lost), so 1.
    unroll = 2 if jnp.dtype(dt_).itemsize == 8 else 1
    (x, u), _ = lax.scan(body, (x0, u0), jnp.arange(n_steps, dtype=jnp.uint32), unroll=unroll)
    return x, u


def euler_maruyama_scan(key, x0, u0, us_fn, dt, n_steps, p: LangevinParams):
    """The same Euler-Maruyama scheme as :func:`euler_maruyama_diffrax`, hand-written in a
    ``lax.scan`` over the whole ensemble (x0, u0 of shape (n, d)): diffeqsolve's per-call
    overhead is avoided (``foulingjax bench langevin`` shows the difference). Same
    stability limit dt < 2 tau_p, refused otherwise."""
    tau = _check_em_step(dt, p)
    kbr = jnp.sqrt(2.0 * BOLTZMANN * p.temperature / (p.mass * tau))

    def body(carry, k):
        x, u = carry
        dw = jnp.sqrt(dt) * jax.random.normal(k, jnp.shape(u), jnp.result_type(u))
        return (x + u * dt, u + ((us_fn(x) - u) / tau + p.acceleration) * dt + kbr * dw), None

    (x, u), _ = lax.scan(body, (x0, u0), jax.random.split(key, n_steps))
    return x, u


def msd_exact(t, p: LangevinParams, u0_thermal=True):
    """Mean-square displacement per component of a free particle (U_s = 0, a = 0),
    starting from thermal equilibrium: 2 D [t - tau (1 - e^{-t/tau})] (Ornstein-Uhlenbeck
    / Langevin 1908)."""
    tau = relaxation_time(p)
    D = diffusivity(p)
    return 2.0 * D * (t + tau * jnp.expm1(-t / tau))


def shard_ensemble(*arrays):
    """Place ensemble arrays (leading axis = particles) across all available JAX devices
    (jax.sharding), so that the same script runs on one CPU, several GPUs or several
    hosts. The leading axis must be divisible by the device count."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    devs = jax.devices()
    mesh = Mesh(devs, ("particles",))
    out = []
    for a in arrays:
        if a.shape[0] % len(devs):
            raise ValueError(f"ensemble size {a.shape[0]} must be divisible by the device count {len(devs)}")
        spec = PartitionSpec("particles", *([None] * (a.ndim - 1)))
        out.append(jax.device_put(a, NamedSharding(mesh, spec)))
    return tuple(out)
