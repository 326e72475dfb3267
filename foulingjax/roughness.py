"""Surface roughness: smooth plate + hemispherical asperities (Henry's perspective, "Model for
surface roughness" and "Model for the interaction energies between rough surface"
slides; Henry et al., Langmuir 27 (2011) 4603).

Model
-----
* Asperities (hemispheres sitting on the plate, radius R_asp, optionally log-normal:
  R_i = R_asp exp(sigma z_i), z_i ~ N(0,1), so R_asp is the median) are placed only
  inside the disc of area S_eff = 2.5 pi (2 R_part + R_asp + 10/kappa)(R_asp + 10/kappa)
  centred under the particle (interactions beyond 10/kappa are negligible).
* Their number is Poisson with mean lambda = S_eff S_cov / (pi E[R_i^2]), which is the
  seed's S_eff S_cov / (pi R_asp^2) for monodisperse asperities; E[R_i^2] = R_asp^2
  exp(2 sigma^2) keeps the expected covered fraction equal to S_cov when polydisperse.
* Centres are independent and uniform over the disc: radial position rho_max sqrt(u),
  u ~ U(0,1), rho_max = sqrt(S_eff/pi) (the angle does not matter: the particle is
  axisymmetric about the normal through its centre). Asperities may overlap (a Poisson
  process); no rejection step is used, so no retry bias exists to document.
* Energy (additivity): U(h) = (1 - S_cov) U_plate(h) + sum_i U_sphere-asperity(gap_i),
  with h the height of the particle's lowest point above the plate and gap_i the true
  surface-to-surface gap to asperity i, sqrt(rho_i^2 + (R + h)^2) - R - R_i. The
  sphere-asperity term uses the sphere-sphere law of the model (Gregory sphere-sphere
  when the plate law is Gregory/Czarnecki, as in Henry's perspective).

Scan and barrier
----------------
Coming down from infinity, the particle touches first the surface element with the
highest contact height: h_c = max(z0, max_i c_i), c_i the height at which gap_i = z0.
The profile is evaluated at h_j = h_c + (g_j - z0), g_j log-spaced from z0 (so h_0 is
exactly the contact and a smooth plate gives the smooth grid), and the barrier is
max(0, max_j U(h_j)). h_c and the grid move smoothly with the parameters, so the
barrier is a continuous, piecewise-smooth function of (R_asp, S_cov, ...) for fixed
random numbers; its gradient is the gradient of U at the maximising grid point
(Danskin / envelope theorem; no derivative of an argmax location is taken).

Differentiable expectations
---------------------------
The Poisson count is not differentiable by sampling. :func:`expected_over_roughness`
marginalises it exactly over a window [k_lo, k_hi] that holds all but ``tol`` of the
Poisson mass, with pmf(k; lambda) weights (differentiable in lambda, hence in R_asp,
S_cov, kappa, R): E f(E_b) = sum_k pmf(k) (1/M) sum_m f(E_b(k, draws_km)). Monte Carlo
is over positions and radii only, with fixed draws (common random numbers).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .constants import to_kT
from .interactions.dlvo import DLVOModel, DLVOParams, edl_energy, vdw_energy

__all__ = [
    "Roughness", "effective_area", "mean_asperity_count", "poisson_cap", "count_window", "MAX_MEAN_COUNT",
    "RoughDraws", "make_draws", "rough_energy", "rough_barrier", "rough_barrier_batch",
    "sample_barriers", "barrier_statistics", "expected_over_roughness", "poisson_expectation",
    "ROUGHNESS_RANGES", "check_roughness",
]


class Roughness(NamedTuple):
    """asperity_radius: median asperity radius, m. coverage: S_cov in [0, 1).
    radius_spread: sigma of ln R_i (0 = monodisperse)."""

    asperity_radius: Any
    coverage: Any
    radius_spread: Any = 0.0


#: Allowed ranges of the rough-surface parameters (interval, unit), applied by
#: :func:`check_roughness` at every entry point that takes a :class:`Roughness`.
ROUGHNESS_RANGES = {
    "asperity_radius": ("(0, 1e-3]", "m"),
    "coverage": ("[0, 1)", ""),
    "radius_spread": ("[0, 3]", ""),
}


def check_roughness(rough: Roughness):
    """Validate a :class:`Roughness` against :data:`ROUGHNESS_RANGES`.

    Returns:
        True for concrete valid values, a traced boolean inside ``jit``.

    Raises:
        ValueError: a concrete field outside its range (the message names it).
    """
    from .checks import require
    return require(ROUGHNESS_RANGES, asperity_radius=rough.asperity_radius, coverage=rough.coverage,
                   radius_spread=rough.radius_spread)


def effective_area(particle_radius, asperity_radius, kappa):
    """S_eff = 2.5 pi (2 R_part + R_asp + 10/kappa)(R_asp + 10/kappa) in m^2 (Henry's perspective)."""
    return (2.5 * jnp.pi * (2.0 * particle_radius + asperity_radius + 10.0 / kappa)
            * (asperity_radius + 10.0 / kappa))


def mean_asperity_count(p: DLVOParams, rough: Roughness):
    """Poisson mean lambda = S_eff S_cov / (pi R_asp^2 exp(2 sigma^2)).

    Invalid parameters (:data:`ROUGHNESS_RANGES`, DLVO ``PARAM_RANGES``) raise a
    ValueError with concrete values and give NaN inside ``jit``."""
    from .checks import nan_unless
    from .interactions.dlvo import check_params, params_valid
    ok = check_roughness(rough)
    check_params(p)
    s_eff = effective_area(p.radius, rough.asperity_radius, p.kappa)
    r2 = rough.asperity_radius**2 * jnp.exp(2.0 * rough.radius_spread**2)
    lam = s_eff * rough.coverage / (jnp.pi * r2)
    return nan_unless(ok, jnp.where(params_valid(p), lam, jnp.nan))


def _poisson_logpmf(k, lam):
    return k * jnp.log(lam) - lam - lax.lgamma(k + 1.0)


#: the largest mean asperity count per realisation the draws are sized for: the slot
#: arrays hold about this many asperities per realisation and per count, so a larger
#: mean would not fit in memory (and the host-side count loops would run for minutes)
MAX_MEAN_COUNT = 1e5

#: above this mean the Poisson quantiles come from SciPy's closed-form inverse survival
#: function instead of the summation below (which is exact and fast up to here)
_SUM_LIMIT = 1e4


def _check_mean(lam):
    lam = float(lam)
    if not math.isfinite(lam) or lam < 0:
        raise ValueError(f"the mean asperity count must be a finite number >= 0; got {lam!r} "
                         "(check asperity_radius > 0 and coverage in [0, 1))")
    if lam > MAX_MEAN_COUNT:
        raise ValueError(f"the roughness gives {lam:.3g} asperities per realisation on average; the largest "
                         f"supported is {MAX_MEAN_COUNT:.0e} (a larger asperity radius or a smaller coverage)")
    return lam


def poisson_cap(lam, tol=1e-9):
    """Host-side: smallest K with P(N > K) < tol for N ~ Poisson(lam).

    Raises:
        ValueError: for a mean that is not finite, negative or above
            :data:`MAX_MEAN_COUNT`.
    """
    lam = _check_mean(lam)
    if lam <= 0:
        return 0
    if lam > _SUM_LIMIT:
        from scipy.stats import poisson
        return int(poisson.isf(tol, lam)) + 1
    k, cdf = 0, 0.0
    while True:
        cdf += math.exp(k * math.log(lam) - lam - math.lgamma(k + 1))
        if 1.0 - cdf < tol or k > lam + 50 * math.sqrt(lam) + 50:
            return k
        k += 1


def count_window(lam_min, lam_max=None, tol=1e-7):
    """Host-side: (k_lo, k_hi) holding all but ``tol`` of the Poisson mass for every
    mean in [lam_min, lam_max] (use the range a fit can visit, so shapes stay static).

    Raises:
        ValueError: for a mean that is not finite, negative or above
            :data:`MAX_MEAN_COUNT`.
    """
    lam_max = lam_min if lam_max is None else lam_max
    lo_mean = _check_mean(lam_min)
    _check_mean(lam_max)
    k_lo = 0
    if lo_mean > _SUM_LIMIT:
        from scipy.stats import poisson
        k_lo = max(int(poisson.ppf(tol / 2, lo_mean)) - 1, 0)
    elif lo_mean > 0:
        cdf = 0.0
        for k in range(0, int(lo_mean) + 1):
            pk = math.exp(k * math.log(lo_mean) - lo_mean - math.lgamma(k + 1))
            if cdf + pk > tol / 2:
                break
            cdf += pk
            k_lo = k + 1
    return k_lo, poisson_cap(lam_max, tol / 2)


class RoughDraws(NamedTuple):
    """Standard random numbers for asperities: u (radial, U(0,1)) and z (radius, N(0,1)),
    arrays of shape (..., K)."""

    u: Any
    z: Any


def make_draws(key, shape, dtype=float):
    """Draws of shape ``shape`` (the last axis is the asperity slot)."""
    ku, kz = jax.random.split(key)
    dtype = jnp.dtype(dtype) if dtype is not float else jnp.result_type(float)
    return RoughDraws(u=jax.random.uniform(ku, shape, dtype),
                      z=jax.random.normal(kz, shape, dtype))


def _asperity_model(model: DLVOModel):
    vdw = "hamaker" if model.vdw == "hamaker" else "gregory"
    return DLVOModel(geometry="sphere-sphere", vdw=vdw, edl=model.edl, born=False,
                     h_floor=model.h_floor)


def _asperity_geometry(p, rough, draws):
    rho_max = jnp.sqrt(effective_area(p.radius, rough.asperity_radius, p.kappa) / jnp.pi)
    rho = rho_max * jnp.sqrt(draws.u)
    r_i = rough.asperity_radius * jnp.exp(rough.radius_spread * draws.z)
    return rho, r_i


def _contact_heights(R, rho, r_i, z0):
    # Height above the plate at which gap_i = z0: sqrt((R+R_i+z0)^2 - rho^2) - R,
    # written as ((R_i+z0)(2R+R_i+z0) - rho^2) / (sqrt(.) + R) (no cancellation).
    num = (r_i + z0) * (2.0 * R + r_i + z0) - rho**2
    reach = num > 0
    num_s = jnp.where(reach, num, 1.0)
    c = num_s / (jnp.sqrt(num_s + R**2) + R)
    return jnp.where(reach, c, -jnp.inf)


def _gap(R, rho, r_i, h):
    # sqrt(rho^2 + (R+h)^2) - R - R_i, with d - R = (rho^2 + h^2 + 2Rh)/(d + R).
    d = jnp.sqrt(rho**2 + (R + h) ** 2)
    return (rho**2 + h * (h + 2.0 * R)) / (d + R) - r_i


def rough_energy(h, p: DLVOParams, rough: Roughness, model: DLVOModel, draws: RoughDraws,
                 mask):
    """U(h) in J on a rough plate for one surface realisation: h scalar or array,
    draws and mask of shape (K,) (mask selects the asperities present)."""
    rho, r_i = _asperity_geometry(p, rough, draws)
    am = _asperity_model(model)
    h = jnp.asarray(h)
    lead = (1,) * h.ndim  # explicit broadcasting (works under rank_promotion="raise")
    rho, r_i, mask = (x.reshape(lead + x.shape) for x in (rho, r_i, jnp.asarray(mask)))
    hh = h[..., None]
    gap = _gap(p.radius, rho, r_i, hh)
    pa = p._replace(radius2=r_i)
    u_asp = vdw_energy(gap, pa, am) + edl_energy(gap, pa, am)
    u_plate = vdw_energy(h, p, model) + edl_energy(h, p, model)
    return (1.0 - rough.coverage) * u_plate + jnp.sum(jnp.where(mask, u_asp, 0.0), axis=-1)


def _scan_offsets(p, model, points, dtype):
    psg = jax.tree_util.tree_map(lax.stop_gradient, p)
    z0 = model.h_floor
    upper = jnp.maximum(30.0 * psg.debye_length, 300.0 * z0)
    g = jnp.exp(jnp.linspace(jnp.log(jnp.asarray(z0, dtype)), jnp.log(upper).astype(dtype), points))
    return g - z0


def rough_barrier(p: DLVOParams, rough: Roughness, model: DLVOModel, draws: RoughDraws,
                  count, points=200):
    """Barrier (J, >= 0) for one realisation with ``count`` asperities (the first
    ``count`` slots of ``draws``, shape (K,)). Returns (barrier, contact_height)."""
    z0 = model.h_floor
    K = draws.u.shape[-1]
    mask = jnp.arange(K) < count
    rho, r_i = _asperity_geometry(p, rough, draws)
    c = jnp.where(mask, _contact_heights(p.radius, rho, r_i, z0), -jnp.inf)
    h_c = jnp.maximum(jnp.asarray(z0, c.dtype), jnp.max(c, initial=-jnp.inf))
    dtype = c.dtype
    offsets = _scan_offsets(p, model, points, dtype)
    # Envelope theorem: the grid scan that locates the maximum carries no gradient (its
    # inputs are stopped), and the energy is re-evaluated with gradients at the one grid
    # point it picked (which moves with the contact height, as the grid does). Same value
    # and same derivative as differentiating jnp.max over the grid, but reverse mode then
    # back-propagates through one separation instead of ``points`` of them.
    sg = lax.stop_gradient
    u = rough_energy(sg(h_c) + offsets, jax.tree_util.tree_map(sg, p), jax.tree_util.tree_map(sg, rough),
                     model, draws, mask)
    i = jnp.argmax(u)
    u_star = rough_energy(h_c + offsets[i], p, rough, model, draws, mask)
    return jnp.maximum(u_star, 0.0), h_c


def rough_barrier_batch(p, rough, model, draws, counts, points=200, batch_size=128):
    """Barriers for a batch of realisations: draws (N, K), counts (N,). Memory is bounded
    by evaluating ``batch_size`` realisations at a time (lax.map)."""
    f = lambda dc: rough_barrier(p, rough, model, dc[0], dc[1], points)[0]  # noqa: E731
    return lax.map(f, (draws, counts), batch_size=batch_size)


def sample_barriers(key, p, rough, model, realizations, points=200, k_max=None,
                    batch_size=256):
    """Plain Monte Carlo over surface realisations: count ~ Poisson(lambda), positions
    and radii from ``key``. ``k_max`` (host int, default poisson_cap(lambda, 1e-9))
    is the slot capacity; a count above it raises instead of being silently clipped.
    Returns (barriers (N,) in J, counts (N,))."""
    lam = mean_asperity_count(p, rough)
    if k_max is None:
        k_max = max(poisson_cap(float(lam), 1e-9), 1)
    kc, kd = jax.random.split(key)
    counts = jax.random.poisson(kc, lam, (realizations,))
    if int(jnp.max(counts)) > k_max:
        raise ValueError(f"asperity count {int(jnp.max(counts))} exceeds k_max={k_max}; "
                         "raise k_max")
    dtype = jnp.result_type(p.radius, float)
    draws = make_draws(kd, (realizations, k_max), dtype)
    return rough_barrier_batch(p, rough, model, draws, counts, points, batch_size), counts


def barrier_statistics(barriers_kT):
    """Summary of a barrier sample (in kT): mean, std, min, max, 5/50/95 % quantiles."""
    b = jnp.asarray(barriers_kT)
    q = jnp.quantile(b, jnp.array([0.05, 0.5, 0.95]))
    return {"mean_kT": jnp.mean(b), "std_kT": jnp.std(b), "min_kT": jnp.min(b),
            "max_kT": jnp.max(b), "q05_kT": q[0], "q50_kT": q[1], "q95_kT": q[2]}


def expected_over_roughness(f, p: DLVOParams, rough: Roughness, model: DLVOModel,
                            draws: RoughDraws, k_lo: int, points=200):
    """E[f(E_b / kT)] over surface realisations, exactly marginalised over the asperity
    count k in [k_lo, k_lo + n_k) with Poisson weights, Monte Carlo over positions and
    radii with the fixed ``draws`` of shape (n_k, M, K) (K >= k_lo + n_k - 1).

    Differentiable in every field of ``p`` and ``rough`` (reparameterised draws, pmf
    weights). Cost grows like n_k K ~ lambda^{3/2} (10 sqrt(lambda) counts of up to
    lambda asperities): for nanometre asperities at tens of percent coverage (lambda in
    the thousands) expect seconds per evaluation on a CPU. Returns (expectation, poisson_mass_in_window); the mass missing from the
    window bounds the truncation error for |f| <= 1.
    """
    lam = mean_asperity_count(p, rough)

    def per_count(d, k):
        b = jax.vmap(lambda dd: rough_barrier(p, rough, model, dd, k, points)[0])(d)
        return jnp.mean(f(to_kT(b, p.temperature)))

    return poisson_expectation(per_count, lam, draws, k_lo)


def poisson_expectation(per_count, lam, draws, k_lo, skip_below=None, log=False, checkpoint=True, log_taper=None):
    """The exact marginalisation over a Poisson asperity count shared by the barrier,
    attachment and adhesion expectations: sum over k in [k_lo, k_lo + n_k) of
    pmf(k; lam) per_count(draws_k, k), with ``draws_k`` the k-th leading slice of the
    fixed draws (a pytree of arrays of leading size n_k; common random numbers).

    Args:
        per_count: ``(draws_k, k) -> value`` (a scalar or an array, e.g. one value per
            friction velocity), the Monte Carlo mean over surface realisations with k
            asperities.
        lam: the Poisson mean (traced: the weights carry its gradient).
        draws: the fixed standard random numbers, leading axis the count window.
        k_lo: the first count of the window (an int, or a traced integer for a window
            that moves with lam; it carries no gradient).
        skip_below: counts whose weight is below this are not evaluated (a ``lax.cond``
            inside the sequential ``lax.map``, so a window wide enough for every mean a
            fit may visit costs only the counts that carry weight); None evaluates all.
        log: ``per_count`` returns the log of a positive mean and the result is the log
            of the expectation, by log-sum-exp (finite where the expectation underflows).
        checkpoint: recompute each count in reverse mode instead of storing it.
        log_taper: optional log weights added to the Poisson log weights, one per count
            of the window (with ``log`` only): a taper that vanishes at the window's
            edges makes a moving window continuous in lam.

    Returns:
        (expectation, Poisson mass inside the window): one minus the mass bounds the
        truncation error for |value| <= 1 (skipped weights count as missing mass). With
        ``log``: (log expectation, log of the mass).

    Each count is recomputed in reverse mode (``jax.checkpoint``) instead of stored, so
    memory stays that of one count.
    """
    n_k = jax.tree_util.tree_leaves(draws)[0].shape[0]
    ks = k_lo + jnp.arange(n_k)
    logw = _poisson_logpmf(ks.astype(jnp.result_type(lam, float)), lam)
    if log_taper is not None:
        if not log:
            raise ValueError("log_taper needs log=True")
        logw = logw + log_taper
    compute = jax.checkpoint(per_count) if checkpoint else per_count
    if log:
        vals = lax.map(lambda a: compute(*a), (draws, ks))
        return jax.nn.logsumexp(logw + vals), jax.nn.logsumexp(logw)
    w = jnp.exp(logw)
    if skip_below is None:
        vals = lax.map(lambda a: compute(*a), (draws, ks))
    else:
        w = jnp.where(w >= skip_below, w, 0.0)
        first = jax.tree_util.tree_map(lambda x: x[0], draws)
        shape = jax.eval_shape(per_count, first, ks[0])
        vals = lax.map(lambda a: lax.cond(a[2] > 0.0, compute, lambda d, k: jnp.zeros(shape.shape, shape.dtype),
                                          a[0], a[1]), (draws, ks, w))
    wb = w.reshape(w.shape + (1,) * (vals.ndim - 1))
    return jnp.sum(wb * vals, axis=0), jnp.sum(w)

