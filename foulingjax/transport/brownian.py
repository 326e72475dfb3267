"""Overdamped Brownian dynamics normal to a wall (Henry's perspective backup: dX = F/gamma dt +
sqrt(2 D) dW), with hydrodynamic wall corrections and the Ito drift.

For the gap h between a sphere of radius R and a plane, with the position-dependent
normal diffusivity D(h) = D0 f(h), the Ito SDE that has the Boltzmann distribution
p(h) ~ exp(-U(h)/kT) as its equilibrium is

    dh = [D(h) F(h) / kT + dD/dh] dt + sqrt(2 D(h)) dW,     F = -dU/dh;

dropping the Ito drift dD/dh biases the distribution towards the wall (the test shows it).

Wall corrections: normal, f(h) = (6h^2 + 2Rh) / (6h^2 + 9Rh + 2R^2), the rational fit of
Bevan & Prieve (J. Chem. Phys. 113 (2000) 1228) to Brenner's (1961) exact series;
tangential (for reference), the method-of-reflections series of Goldman, Cox & Brenner
(1967) / Faxen: 1 - 9/16 s + 1/8 s^3 - 45/256 s^4 - 1/16 s^5, s = R/(R+h).

The integrator is Euler-Maruyama with a check: it needs dt D |U''| / kT < 1 where the
particle can be (energies below ``reachable_kT`` above the minimum); otherwise it stops
with an error naming dt and the limit.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from jax import lax

from ..constants import BOLTZMANN
from .langevin import StabilityError

__all__ = ["brenner_normal", "faxen_tangential", "bd_wall_run", "check_bd_step", "splitting_probability_exact",
           "bd_splitting"]


def brenner_normal(h, radius):
    """D_perp / D0 (Bevan & Prieve 2000 fit of Brenner 1961); -> 1 far away, ~ h/R at contact."""
    return (6 * h**2 + 2 * radius * h) / (6 * h**2 + 9 * radius * h + 2 * radius**2)


def faxen_tangential(h, radius):
    """D_par / D0, Goldman-Cox-Brenner / Faxen series in s = R/(R+h) (valid h >~ R/10)."""
    s = radius / (radius + h)
    return 1 - 9 / 16 * s + s**3 / 8 - 45 / 256 * s**4 - s**5 / 16


def check_bd_step(dt, energy_fn: Callable, d0, radius, kT, h_grid, wall_correction=True, reachable_kT=30.0):
    """Host-side stability check of the explicit step (raises StabilityError)."""
    h_grid = jnp.asarray(h_grid)
    u = jax.vmap(energy_fn)(h_grid)
    u2 = jax.vmap(jax.grad(jax.grad(energy_fn)))(h_grid)
    dh = d0 * (brenner_normal(h_grid, radius) if wall_correction else 1.0)
    reach = u - jnp.min(u) < reachable_kT * kT
    rate = float(jnp.max(jnp.where(reach, dh * jnp.abs(u2) / kT, 0.0)))
    if not dt * rate < 1.0:
        raise StabilityError(f"time step dt = {dt:.3g} s exceeds the explicit Brownian-dynamics limit "
                             f"1 / max(D |U''| / kT) = {1 / rate:.3g} s over the reachable gaps "
                             f"(energies within {reachable_kT:g} kT of the minimum); use a smaller dt")
    return 1.0 / rate


def bd_wall_run(key, h0, energy_fn: Callable, d0, radius, temperature, dt, n_steps, wall_correction=True,
                ito_drift=True, h_floor=1e-10, n_keep=0, check=True):
    """Euler-Maruyama for the gap h of an ensemble (h0 of shape (n,)). energy_fn(h) in J.
    Returns (final h, kept samples of shape (n_keep, n) taken every n_steps // n_keep
    steps) for histograms. A reflecting floor at ``h_floor`` guards against a step
    through a soft wall (counted, never silent: the number of reflections is returned)."""
    kT = BOLTZMANN * temperature
    if check:
        grid = jnp.geomspace(max(h_floor, 1e-10), float(jnp.max(h0)) * 4 + 1e-7, 400)
        check_bd_step(dt, energy_fn, d0, radius, kT, grid, wall_correction)
    force = jax.grad(lambda h: -energy_fn(h))

    def dfun(h):
        return d0 * (brenner_normal(h, radius) if wall_correction else jnp.ones_like(h))

    ddh = jax.grad(lambda h: dfun(h))

    def step(h, k):
        d = dfun(h)
        drift = d * jax.vmap(force)(h) / kT + (jax.vmap(ddh)(h) if ito_drift else 0.0)
        hn = h + drift * dt + jnp.sqrt(2 * d * dt) * jax.random.normal(k, h.shape, h.dtype)
        refl = hn < h_floor
        return jnp.where(refl, 2 * h_floor - hn, hn), jnp.sum(refl).astype(jnp.int32)

    every = max(n_steps // max(n_keep, 1), 1)

    def outer(carry, k):
        h, nref = carry
        keys = jax.random.split(k, every)
        h, r = lax.scan(step, h, keys)
        return (h, nref + jnp.sum(r).astype(nref.dtype)), h

    n_outer = n_steps // every
    (h, nref), kept = lax.scan(outer, (h0, jnp.zeros((), jnp.int32)), jax.random.split(key, n_outer))
    if n_keep:
        kept = kept[-n_keep:]
    return h, kept, nref




def splitting_probability_exact(energy_fn, diffusivity_fn, h0, h_in, h_out, kT, n=20001):
    """Probability that 1-D Brownian motion in U(h) with diffusivity D(h) started at h0
    reaches h_in before h_out (exact for the Ito SDE above):

        P = int_{h0}^{h_out} e^{U/kT} / D dh  /  int_{h_in}^{h_out} e^{U/kT} / D dh.

    Evaluated by the trapezoidal rule on a fine grid (host side, NumPy)."""
    import numpy as _np

    hg = _np.linspace(h_in, h_out, n)
    u = _np.asarray(jax.vmap(energy_fn)(jnp.asarray(hg))) / kT
    w = _np.exp(u - u.max()) / _np.asarray(diffusivity_fn(hg))
    c = _np.concatenate([[0.0], _np.cumsum(0.5 * (w[1:] + w[:-1]) * _np.diff(hg))])
    tot = c[-1]
    return float((tot - _np.interp(h0, hg, c)) / tot)


def bd_splitting(key, h0, energy_fn, d0, radius, temperature, dt, n_steps, h_in, h_out, check=True):
    """Fraction of an ensemble started at h0 absorbed at h_in (deposited) before h_out
    (escaped), Euler-Maruyama with wall-corrected D and the Ito drift. Returns
    (fraction deposited, fraction escaped, fraction undecided)."""
    kT = BOLTZMANN * temperature
    if check:
        check_bd_step(dt, energy_fn, d0, radius, kT, jnp.geomspace(h_in, h_out, 400), True, reachable_kT=1e9)
    force = jax.grad(lambda h: -energy_fn(h))
    dfun = lambda h: d0 * brenner_normal(h, radius)  # noqa: E731
    ddh = jax.grad(dfun)

    def step(carry, k):
        h, state = carry  # state 0 running, 1 deposited, 2 escaped
        d = dfun(h)
        drift = d * jax.vmap(force)(h) / kT + jax.vmap(ddh)(h)
        hn = h + drift * dt + jnp.sqrt(2 * d * dt) * jax.random.normal(k, h.shape, h.dtype)
        run = state == 0
        state = jnp.where(run & (hn <= h_in), 1, jnp.where(run & (hn >= h_out), 2, state))
        h = jnp.where(run, jnp.clip(hn, h_in, h_out), h)
        return (h, state), None

    (h, state), _ = lax.scan(step, (h0, jnp.zeros(h0.shape, jnp.int32)), jax.random.split(key, n_steps))
    n = h0.size
    return (float(jnp.sum(state == 1)) / n, float(jnp.sum(state == 2)) / n, float(jnp.sum(state == 0)) / n)
