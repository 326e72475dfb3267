"""Attachment step and clean-bed filtration (model level: *attachment*, Henry's perspective).

Attachment criterion (energy balance of Henry's perspective, Brownian form). A colloid reaching
the interaction zone deposits if its wall-normal kinetic energy exceeds the energy
barrier of the local surface realisation. For Brownian particles that energy is
thermal: the wall-normal velocity of the particles crossing a plane towards the wall is
flux-weighted Maxwellian, p(v) ~ v exp(-m v^2 / 2kT), so the fraction with
m v^2 / 2 > E_b is exactly

    P(E_b) = exp(-E_b / kT)                                   (:func:`attachment_probability`)

(the plain, not flux-weighted, exceedance would be erfc(sqrt(E_b/kT)); available with
``criterion="maxwell"``). The 0/1 event for plain simulation is
``kinetic_energy > E_b`` with velocities drawn from that distribution; its mean is P.
The attachment efficiency on a rough surface is alpha = E_rough[P(E_b)], made
differentiable in R_asp and S_cov by exact marginalisation of the asperity count
(:func:`foulingjax.roughness.expected_over_roughness`).

What this level ignores (model no more than a scene needs): the transport through the
DLVO force field and hydrodynamic retardation near the wall. Secondary-minimum retention
is an option (:func:`secondary_minimum_capture`, :func:`log_alpha_with_secondary`).
Range, from the comparison with Brownian dynamics through the resolved DLVO field
(:mod:`foulingjax.transport.brownian`, tests/test_brownian.py): for barriers of 4-10 kT
the exact BD deposition probability varies as exp(-E_b/kT) with a log-slope within 10 %
of -1, i.e. the energy balance captures the barrier dependence; its absolute level
carries a transport prefactor (about 0.1 there, set by the start position and the
near-wall diffusivity) that the transport step must supply. Below about 2 kT the barrier
no longer controls deposition and this level should not be used on its own.

Clean-bed filtration (packed columns, the data's README): C/C0 = exp(-(3/2)(1 - f) L
alpha eta0 / d_c), with eta0 from the Tufenkji-Elimelech (2004) correlation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax
import numpy as np
from jax.scipy.special import erfc, gammainc

from .checks import is_traced, nan_unless, require
from .constants import BOLTZMANN, ROOM_TEMPERATURE, to_kT
from .interactions.dlvo import DLVOModel, DLVOParams, find_barrier
from .roughness import Roughness, mean_asperity_count, poisson_expectation, rough_barrier

__all__ = [
    "attachment_probability", "attachment_event", "attachment_efficiency_smooth", "attachment_efficiency_rough",
    "log_attachment_efficiency_rough", "secondary_minimum_capture", "log_secondary_minimum_capture",
    "log_alpha_with_secondary",
    "happel_parameter", "tufenkji_elimelech_eta0", "column_c_c0", "alpha_from_c_c0",
    "GRAVITY", "FILTRATION_RANGES",
]

GRAVITY = 9.80665


def attachment_probability(barrier_kT, criterion="boltzmann"):
    """Probability that a particle arriving at the interaction zone crosses a barrier
    of ``barrier_kT`` (module docstring): ``boltzmann`` = exp(-E_b/kT) (flux-weighted,
    default), ``maxwell`` = erfc(sqrt(E_b/kT))."""
    b = jnp.maximum(barrier_kT, 0.0)
    if criterion == "boltzmann":
        return jnp.exp(-b)
    if criterion == "maxwell":
        return erfc(jnp.sqrt(b))
    raise ValueError(f"criterion must be 'boltzmann' or 'maxwell'; got {criterion!r}")


def attachment_event(key, barrier_kT, criterion="boltzmann"):
    """The 0/1 attachment event of plain simulation (Henry's perspective energy balance): one
    wall-normal kinetic energy per arriving particle, drawn from the distribution the
    criterion assumes, compared with its barrier. ``boltzmann``: flux-weighted
    Maxwellian velocities, m v^2 / 2kT ~ Exp(1); ``maxwell``: plain Maxwellian,
    m v^2 / 2kT = xi^2 / 2 with xi ~ N(0, 1). Shape of ``barrier_kT``; True = deposits.
    Its mean is :func:`attachment_probability` (the differentiable form for fitting)."""
    b = jnp.asarray(barrier_kT)
    if criterion == "boltzmann":
        e = jax.random.exponential(key, b.shape, dtype=jnp.result_type(b, float))
    elif criterion == "maxwell":
        e = 0.5 * jax.random.normal(key, b.shape, dtype=jnp.result_type(b, float)) ** 2
    else:
        raise ValueError(f"criterion must be 'boltzmann' or 'maxwell'; got {criterion!r}")
    return e > jnp.maximum(b, 0.0)


def attachment_efficiency_smooth(p: DLVOParams, model: DLVOModel = DLVOModel(), criterion="boltzmann"):
    """alpha on a smooth surface: P(E_b) of the smooth-surface barrier."""
    b = find_barrier(p, model)
    return attachment_probability(to_kT(b.barrier, p.temperature), criterion)


def _count_window(p, rough, draws, n_window):
    """The first count k_lo of a window of ``n_window`` consecutive counts centred on the
    Poisson mean (an integer, no gradient) and the draws of those counts (draws indexed
    by the absolute count, shape (K + 1, M, K))."""
    kmax = draws.u.shape[0] - 1
    lam_s = lax.stop_gradient(mean_asperity_count(p, rough))
    k_lo = jnp.clip(jnp.floor(lam_s - 0.5 * (n_window - 1)), 0, max(kmax - n_window + 1, 0)).astype(jnp.int32)
    window = type(draws)(*(lax.dynamic_slice_in_dim(x, k_lo, n_window, axis=0) for x in draws))
    return k_lo, window


def log_attachment_efficiency_rough(p: DLVOParams, rough: Roughness, model: DLVOModel, draws, n_window,
                                    points=200, normalised=False, taper=0):
    """ln alpha for the Boltzmann criterion, computed with log-sum-exp so that it stays
    finite (and its gradient too) when alpha underflows (barriers of hundreds of kT, as
    on smooth surfaces). Same estimator and arguments as
    :func:`attachment_efficiency_rough`; with ``normalised`` the expectation is
    conditional on the count window (divided by the Poisson mass inside it), so that a
    window narrower than the Poisson spread does not lose the mass outside it; with
    ``taper`` = s > 0 (counts) as well, the counts within s of the window's half-width
    h = (n_window - 1)/2 from the taper centre c = min(lambda, K - h) are weighted down
    by a smooth ramp to 0 at distance h, so that the count a moving window drops or
    gains carries no weight and ln alpha is continuous (and smooth) in lambda. That is
    the form for fits, whose steps would otherwise stall on the jumps of the window.
    A mean above K - h (the draws' count capacity K) keeps the window and the taper at
    the last counts the draws hold: the estimate is then conditional on those counts."""
    k_lo, window = _count_window(p, rough, draws, n_window)
    m = draws.u.shape[1]

    # no jax.checkpoint: rough_barrier's grid scan carries no gradient (envelope theorem),
    # so reverse mode stores only the one-separation re-evaluation per realisation
    def per_count(d, k):
        b = jax.vmap(lambda dd: rough_barrier(p, rough, model, dd, k, points)[0])(d)
        return jax.nn.logsumexp(-to_kT(b, p.temperature)) - jnp.log(m)

    # every per-count term is <= 0 and the weights sum to <= 1, so ln alpha <= 0; the
    # minimum removes only the rounding of the weights' sum (alpha = 1 + 1e-16)
    lam = mean_asperity_count(p, rough)
    log_taper = None
    if taper:
        h = 0.5 * (n_window - 1)
        c = jnp.minimum(lam, draws.u.shape[0] - 1 - h)
        dist = jnp.abs(k_lo + jnp.arange(n_window) - c)
        x = jnp.clip((h - dist) / taper, 0.0, 1.0)
        t = x * x * (3.0 - 2.0 * x)                  # smoothstep: 0 at distance h, 1 within h - s
        log_taper = jnp.where(t > 0, jnp.log(jnp.maximum(t, 1e-300)), -jnp.inf)
    la, lmass = poisson_expectation(per_count, lam, window, k_lo, log=True, checkpoint=False,
                                    log_taper=log_taper)
    return jnp.minimum(la - lmass if normalised else la, 0.0)


def attachment_efficiency_rough(p: DLVOParams, rough: Roughness, model: DLVOModel, draws, n_window,
                                points=200, criterion="boltzmann"):
    """alpha = E_rough[P(E_b)], the asperity count marginalised exactly over a window of
    ``n_window`` consecutive counts centred on the Poisson mean (the window moves with
    lambda; its start is an integer, so it carries no gradient), Monte Carlo over
    positions and radii with ``draws`` of shape (K + 1, M, K) indexed by the absolute
    count (each count always uses the same random numbers: common random numbers
    across a fit, continuous up to the truncated Poisson mass). Returns (alpha,
    poisson_mass_in_window)."""
    k_lo, window = _count_window(p, rough, draws, n_window)

    def per_count(d, k):
        b = jax.vmap(lambda dd: rough_barrier(p, rough, model, dd, k, points)[0])(d)
        return jnp.mean(attachment_probability(to_kT(b, p.temperature), criterion))

    return poisson_expectation(per_count, mean_asperity_count(p, rough), window, k_lo)


def secondary_minimum_capture(depth_kT):
    """Fraction of arriving particles captured in a secondary minimum of depth
    ``depth_kT`` (in kT, >= 0): the Maxwell model of secondary-minimum deposition
    (Shen, Li, Huang and Jin 2007, Environ. Sci. Technol. 41, 6976), in which a
    particle is held when its kinetic energy, Maxwell-distributed in three dimensions
    (E/kT ~ Gamma(3/2, 1)), is below the well depth:

        alpha_sec = P(3/2, D/kT) = (2/sqrt(pi)) int_0^{D/kT} sqrt(x) exp(-x) dx

    (the regularised lower incomplete gamma function). Limits: (4 / (3 sqrt(pi)))
    (D/kT)^(3/2) for a shallow well, 1 for a deep one.

    Range (model no more than a scene needs): the Maxwell model says which particles
    enter the well, not which stay. Particles held in a secondary minimum are not
    immobilised: tangential flow translates them along the grain and most return to the
    pore fluid except at grain-to-grain contacts and in low-flow zones, so observed
    attachment is a fraction ``f_ret`` of alpha_sec (:func:`log_alpha_with_secondary`),
    a fitted parameter rather than a predicted one. The well depth is the smooth-surface
    one: asperities taller than the well's separation (a few Debye lengths) keep the
    particle further out and make the well shallower, so on rough surfaces this is an
    upper bound."""
    return gammainc(1.5, jnp.maximum(depth_kT, 0.0))


def log_secondary_minimum_capture(depth_kT):
    """ln :func:`secondary_minimum_capture`, finite (with a finite gradient) for any
    depth >= 0: below 1e-6 kT the series (4 / (3 sqrt(pi))) d^(3/2) is used, floored at
    d = 1e-30 (a well 1e-30 kT deep holds nothing measurable: ln alpha = -105)."""
    d = jnp.maximum(depth_kT, 0.0)
    small = d < 1e-6
    d_safe = jnp.where(small, 1.0, d)
    d_series = jnp.maximum(jnp.where(small, d, 1.0), 1e-30)
    series = jnp.log(4.0 / (3.0 * jnp.sqrt(jnp.pi))) + 1.5 * jnp.log(d_series)
    return jnp.where(small, series, jnp.log(gammainc(1.5, d_safe)))


def log_alpha_with_secondary(log_alpha_primary, log_alpha_secondary, log_retention):
    """ln alpha of primary- and secondary-minimum attachment combined: a particle
    escapes only if it neither crosses the barrier nor is held in the well, so
    1 - alpha = (1 - alpha_p)(1 - f_ret alpha_sec), i.e.

        alpha = alpha_p + (1 - alpha_p) f_ret alpha_sec,

    evaluated with log-sum-exp (finite for alpha_p underflowing, as on smooth surfaces).
    ``log_retention`` = ln f_ret, f_ret in (0, 1] the retained fraction of the particles
    the well captures (:func:`secondary_minimum_capture`)."""
    # alpha_p = 1 (no barrier) gives alpha = 1 exactly; clip so log1p(-alpha_p) stays finite
    lp = jnp.minimum(log_alpha_primary, -1e-12)
    return jnp.logaddexp(lp, log_retention + log_alpha_secondary + jnp.log1p(-jnp.exp(lp)))


#: Allowed ranges (interval, unit) of the inputs of the filtration-theory kernels below.
FILTRATION_RANGES = {
    "porosity": ("(0, 1)", ""),
    "particle_diameter": ("(0, 1e-2]", "m"),
    "collector_diameter": ("(0, 1]", "m"),
    "approach_velocity": ("(0, 100]", "m/s"),
    "hamaker": ("(0, 1e-17)", "J"),
    "particle_density": ("(0, 1e5]", "kg/m^3"),
    "fluid_density": ("(0, 1e5]", "kg/m^3"),
    "viscosity": ("(0, 1e3]", "Pa s"),
    "temperature": ("(0, 1e4]", "K"),
    "alpha": ("[0, 1]", ""),
    "eta0": ("[0, inf)", ""),
    "length": ("[0, inf)", "m"),
}


def happel_parameter(porosity):
    """Happel sphere-in-cell parameter A_s = 2 (1 - g^5) / (2 - 3 g + 3 g^5 - 2 g^6),
    g = (1 - f)^(1/3). A porosity outside (0, 1) raises (concrete) or gives NaN (traced)."""
    ok = require(FILTRATION_RANGES, porosity=porosity)
    g = (1.0 - porosity) ** (1.0 / 3.0)
    return nan_unless(ok, 2.0 * (1.0 - g**5) / (2.0 - 3.0 * g + 3.0 * g**5 - 2.0 * g**6))


def tufenkji_elimelech_eta0(particle_diameter, collector_diameter, porosity, approach_velocity,
                            hamaker, particle_density, fluid_density=998.0, viscosity=9.8e-4,
                            temperature=ROOM_TEMPERATURE):
    """Single-collector contact efficiency eta0 of Tufenkji and Elimelech (2004, Environ.
    Sci. Technol. 38, 529, eq 17), as stated in the shared data README. SI units;
    ``approach_velocity`` is the Darcy velocity U = f v. Returns a dict with eta_D,
    eta_I, eta_G and eta0. N_A uses the particle radius (the usual reading).

    Inputs outside :data:`FILTRATION_RANGES` (or particles lighter than the fluid, for
    which the gravity term is undefined) raise a ValueError with concrete values and
    give NaN inside ``jit``. The correlation is a regression, not bounded by 1: where it
    gives eta0 > 1 (very slow flow) the caller must not read it as an efficiency."""
    ok = require(FILTRATION_RANGES, particle_diameter=particle_diameter, collector_diameter=collector_diameter,
                 porosity=porosity, approach_velocity=approach_velocity, hamaker=hamaker,
                 particle_density=particle_density, fluid_density=fluid_density, viscosity=viscosity,
                 temperature=temperature)
    if not is_traced((particle_density, fluid_density)) and np.any(np.asarray(particle_density)
                                                                   < np.asarray(fluid_density)):
        raise ValueError(f"particle_density must be >= fluid_density ({fluid_density!r} kg/m^3) for the "
                         f"Tufenkji-Elimelech gravity term; got {particle_density!r}")
    ok = ok & (jnp.asarray(particle_density) >= fluid_density) if is_traced((particle_density, fluid_density)) else ok
    ap = 0.5 * particle_diameter
    kT = BOLTZMANN * temperature
    D = kT / (6.0 * jnp.pi * viscosity * ap)
    As = happel_parameter(porosity)
    NR = particle_diameter / collector_diameter
    NPe = approach_velocity * collector_diameter / D
    NvdW = hamaker / kT
    NA = hamaker / (12.0 * jnp.pi * viscosity * ap**2 * approach_velocity)
    NG = 2.0 * ap**2 * (particle_density - fluid_density) * GRAVITY / (9.0 * viscosity * approach_velocity)
    eta_d = 2.4 * As ** (1.0 / 3.0) * NR ** (-0.081) * NPe ** (-0.715) * NvdW ** 0.052
    eta_i = 0.55 * As * NR ** 1.675 * NA ** 0.125
    eta_g = 0.22 * NR ** (-0.24) * NG ** 1.11 * NvdW ** 0.053
    return nan_unless(ok, {"eta_D": eta_d, "eta_I": eta_i, "eta_G": eta_g, "eta0": eta_d + eta_i + eta_g})


def column_c_c0(alpha, eta0, porosity, length, collector_diameter):
    """Steady breakthrough plateau C/C0 = exp(-(3/2)(1 - f) L alpha eta0 / d_c)
    (colloid filtration theory, Yao et al. 1971). Inputs outside
    :data:`FILTRATION_RANGES` (alpha in [0, 1], eta0 >= 0, porosity in (0, 1), L >= 0,
    d_c > 0) raise a ValueError with concrete values and give NaN inside ``jit``."""
    ok = require(FILTRATION_RANGES, alpha=alpha, eta0=eta0, porosity=porosity, length=length,
                 collector_diameter=collector_diameter)
    return nan_unless(ok, jnp.exp(-1.5 * (1.0 - porosity) * length * alpha * eta0 / collector_diameter))


def alpha_from_c_c0(c_c0, eta0, porosity, length, collector_diameter):
    """Inverse of :func:`column_c_c0`: alpha = -(2 d_c / (3 (1 - f) L eta0)) ln(C/C0)."""
    return -2.0 * collector_diameter * jnp.log(c_c0) / (3.0 * (1.0 - porosity) * length * eta0)
