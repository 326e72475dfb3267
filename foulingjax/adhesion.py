"""Adhesion of a rigid particle on a rough surface: pull-off force, lever arm of the
adhesion moment, and their distribution over surface realisations (Henry's perspective,
"Existing models for adhesion forces" and resuspension slides; Henry, Minier,
Lefevre, Langmuir 28 (2012) 438, for the asperity approach).

Smooth contact
--------------
* ``law="hamaker"``: van der Waals of the rigid sphere at the contact distance z0
  (Henry's perspective: "Hamaker approach, VDW interaction energy at contact z0, no deformation"),
  F = dU/dh at z0 with the full Hamaker sphere-plate energy; for z0 << R it is
  A R / (6 z0^2), which equals the DMT pull-off force 4 pi R gamma (Henry's perspective) with
  gamma = A / (24 pi z0^2) (Israelachvili's relation between surface energy and
  Hamaker constant; :func:`surface_energy_from_hamaker`).
* ``law="dmt"``: F = 4 pi R gamma; ``law="jkr"``: F = 3 pi R gamma (Henry's perspective; the JKR microchannel study
  eq 7), R the effective radius of the contact.

Rough contact (the asperity model of :mod:`foulingjax.roughness`)
----------------------------------------------------------------
Hemispherical asperities of radius r_i on the plate, Poisson count of mean
S_eff S_cov / (pi E[r^2]) inside S_eff = 2.5 pi (2R + R_asp + d)(R_asp + d), uniform
positions. In air there is no Debye length: the paper's cut-off 10/kappa is replaced by
``cutoff`` d (default 10 nm, where the sphere-plate force has fallen to
(z0/d)^2 ~ 3e-4 of its contact value). The particle is brought down along the normal
until its first contact (the highest asperity reaching z0, or the plate); the adhesion
force is the pull-off force there, F = dU/dh at h_c, with U the additive energy
(1 - S_cov) U_plate + sum_i U_sphere-asperity (non-retarded Hamaker, every gap the true
gap). Nanoscale asperities hold the plate away from the particle and lower the force.

Lever arm a0 (the arm of the adhesion moment M_adh = F_adh a0)
------------------------------------------------------------
* smooth contact: the JKR zero-load contact radius a0 = (9 pi gamma R_c^2 / E*)^{1/3}
  (the JKR microchannel study eq 10; Johnson, Kendall, Roberts 1971), as in Reeks & Hall (2001) and in
  Henry et al. (2012);
* resting on asperities: half the in-plane distance between the first two contacts
  (the first asperity and the next highest asperity, or the plate below the particle's
  centre when no second asperity reaches z0), floored at the JKR radius of the
  asperity contact. This follows this package's reading of Henry et al. (2012): "distance
  between asperity contacts"; half of it is the arm about one contact of a particle
  whose centre sits between the two.

Bimodal roughness (large and small asperities, Henry's fit of Reeks et al. 2001)
---------------------------------------------------------------------------------
Two scales: large asperities decide which element the particle touches (the plate or
a large asperity, radius R_c = R r_L / (R + r_L) for the contact) and, when it rests
on large asperities, the lever arm; small asperities cover every element and set the
contact force on it (the small-scale problem is solved for a sphere of the contact's
effective radius R_c on a plate, Derjaguin's equivalence). Elements the particle does
not touch add their van der Waals force at their gaps (raised by the small-scale
contact height). Large asperities are monodisperse here (see :func:`bimodal_contact`).

All functions are pure jnp, SI units, differentiable in every continuous parameter
for fixed random numbers; :func:`expected_adhesion` marginalises the Poisson counts
exactly (so S_cov gradients exist).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .constants import CONTACT_DISTANCE
from .interactions.contact import jkr_equilibrium_radius
from .interactions.vdw import (_hamaker_sphere_sphere_dudh, vdw_force_feke_schowalter_sphere_plate,
                              vdw_hamaker_sphere_plate, vdw_hamaker_sphere_sphere)
from .roughness import Roughness, _contact_heights, _poisson_logpmf, count_window, poisson_expectation

__all__ = [
    "AdhesionParams", "Asperities", "AdhesionDraws", "surface_energy_from_hamaker",
    "hamaker_from_surface_energy", "smooth_adhesion_force", "smooth_lever_arm",
    "adhesion_area", "mean_count", "make_adhesion_draws", "rough_contact",
    "bimodal_contact", "sample_adhesion", "adhesion_statistics", "expected_adhesion",
    "adhesion_count_window", "DEFAULT_CUTOFF", "expected_adhesion_bimodal",
    "moment_nodes", "moment_spline_coefficients", "moment_deposit",
]

DEFAULT_CUTOFF = 10e-9
_TINY = 1e-15  # gaps are never below z0 here; the DLVO floor must not flatten at z0
LAWS = ("hamaker", "dmt", "jkr")

#: Allowed ranges (interval, unit) of the adhesion parameters.
ADHESION_RANGES = {
    "radius": ("(0, 1e-2]", "m"),
    "hamaker": ("(0, 1e-17)", "J"),
    "modulus": ("(0, inf)", "Pa"),
    "z0": ("(0, 1e-8]", "m"),
}


class AdhesionParams(NamedTuple):
    """radius: particle radius (m); hamaker: Hamaker constant particle-medium-surface
    (J); modulus: effective contact modulus E* (Pa); z0: contact distance (m)."""

    radius: Any
    hamaker: Any
    modulus: Any
    z0: Any = CONTACT_DISTANCE


#: The rough-surface model of the adhesion code is the one of :mod:`foulingjax.roughness`:
#: asperity_radius (median, m), coverage S_cov in [0, 1), radius_spread (sigma of ln r_i).
Asperities = Roughness


class AdhesionDraws(NamedTuple):
    """Standard random numbers per asperity slot: u ~ U(0,1) (radial position),
    z ~ N(0,1) (radius), phi ~ U(0, 2 pi) (angle, used by the lever arm)."""

    u: Any
    z: Any
    phi: Any


def surface_energy_from_hamaker(hamaker, z0=CONTACT_DISTANCE):
    """gamma = A / (24 pi z0^2) (J/m^2); work of adhesion W = 2 gamma."""
    return hamaker / (24.0 * jnp.pi * z0**2)


def hamaker_from_surface_energy(gamma, z0=CONTACT_DISTANCE):
    """A = 24 pi z0^2 gamma (J)."""
    return 24.0 * jnp.pi * z0**2 * gamma


def _vdw_plate_force(h, radius, hamaker):
    """dU/dh (N, > 0 = attraction) of the full Hamaker sphere-plate energy, in closed
    form (:func:`~foulingjax.interactions.vdw.vdw_force_feke_schowalter_sphere_plate`),
    as the asperity forces below: a fit differentiates it once more."""
    return -vdw_force_feke_schowalter_sphere_plate(h, radius, hamaker, _TINY)


def smooth_adhesion_force(p: AdhesionParams, law="hamaker", radius=None):
    """Pull-off force (N) of a smooth sphere (effective radius ``radius``, default
    p.radius) on a smooth plate: Hamaker at z0, DMT 4 pi R gamma or JKR 3 pi R gamma
    with gamma = A / (24 pi z0^2).

    Radius, Hamaker constant and z0 must be positive (:data:`ADHESION_RANGES`): a
    ValueError (concrete) or NaN (traced) otherwise."""
    from .checks import nan_unless, require
    R = p.radius if radius is None else radius
    ok = require(ADHESION_RANGES, radius=R, hamaker=p.hamaker, z0=p.z0)
    return nan_unless(ok, _smooth_adhesion_force(p, law, R))


def _smooth_adhesion_force(p, law, R):
    gamma = surface_energy_from_hamaker(p.hamaker, p.z0)
    if law == "hamaker":
        return _vdw_plate_force(jnp.asarray(p.z0, jnp.result_type(R, float)), R, p.hamaker)
    if law == "dmt":
        return 4.0 * jnp.pi * R * gamma
    if law == "jkr":
        return 3.0 * jnp.pi * R * gamma
    raise ValueError(f"law must be one of {LAWS}, got {law!r}")


def smooth_lever_arm(p: AdhesionParams, radius=None):
    """JKR zero-load contact radius (m) of a contact of effective radius ``radius``."""
    R = p.radius if radius is None else radius
    return jkr_equilibrium_radius(surface_energy_from_hamaker(p.hamaker, p.z0), R,
                                  p.modulus)


def adhesion_area(radius, asperity_radius, cutoff=DEFAULT_CUTOFF):
    """S_eff = 2.5 pi (2R + R_asp + d)(R_asp + d), m^2 (Henry's perspective with 10/kappa -> d)."""
    return 2.5 * jnp.pi * (2.0 * radius + asperity_radius + cutoff) * (asperity_radius + cutoff)


def mean_count(radius, asp: Asperities, cutoff=DEFAULT_CUTOFF):
    """Poisson mean S_eff S_cov / (pi R_asp^2 exp(2 sigma^2))."""
    r2 = asp.asperity_radius**2 * jnp.exp(2.0 * asp.radius_spread**2)
    return adhesion_area(radius, asp.asperity_radius, cutoff) * asp.coverage / (jnp.pi * r2)


def make_adhesion_draws(key, shape, dtype=None):
    """Draws of shape ``shape`` (last axis: asperity slot)."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    ku, kz, kp = jax.random.split(key, 3)
    return AdhesionDraws(u=jax.random.uniform(ku, shape, dtype),
                         z=jax.random.normal(kz, shape, dtype),
                         phi=2.0 * jnp.pi * jax.random.uniform(kp, shape, dtype))


def _geometry(radius, asp, draws, cutoff):
    rho_max = jnp.sqrt(adhesion_area(radius, asp.asperity_radius, cutoff) / jnp.pi)
    rho = rho_max * jnp.sqrt(draws.u)
    r_i = asp.asperity_radius * jnp.exp(asp.radius_spread * draws.z)
    return rho, r_i


def _top2(c):
    """Values and indices of the two largest entries (pads a single slot)."""
    if c.shape[-1] < 2:
        c = jnp.concatenate([c, jnp.full((2 - c.shape[-1],), -jnp.inf, c.dtype)])
    return lax.top_k(c, 2)


#: slot widths from which :func:`_by_slots` cuts
SLOT_CUT_MIN = 512


def _by_slots(fn, d: AdhesionDraws, k):
    """fn(d, k) with the slot axis of d (..., K) cut to K/4 when k <= K/4 (K of at least
    :data:`SLOT_CUT_MIN`). The slot width K is that of the largest count a fit's bounds
    may reach; at the means a fit visits most counts are far below it, and their slots
    beyond k are masked work. One ``lax.cond`` inside the sequential map over counts
    (only the branch taken runs); each further branch is compiled once more, which is
    why there is one cut and not a ladder (on the bimodal resuspension fit, ladders of
    three and four cuts saved at most 6 % more per evaluation at 1.3-1.7 times the
    compilation)."""
    K = d.u.shape[-1]
    cut = K // 4
    if K < SLOT_CUT_MIN:  # narrow windows: the saving does not repay the second compilation
        return fn(d, k)
    return lax.cond(k <= cut, lambda d, k: fn(AdhesionDraws(*(x[..., :cut] for x in d)), k), fn, d, k)


class Contact(NamedTuple):
    """Adhesion of one contact (one surface realisation), from :func:`rough_contact`,
    :func:`bimodal_contact` or, as arrays over realisations, :func:`sample_adhesion`.

    Attributes:
        force: pull-off force F_adh, N.
        lever_arm: lever arm a0 of the adhesion moment M_adh = F_adh a0, m.
        height: h_c, the height of the particle's lowest point above the plate at contact, m.
        on_asperity: bool, the first contact is an asperity (not the plate).
        energy: adhesion energy -U(h_c), J (rigid van der Waals, whatever the ``law``).
    """

    force: Any          # pull-off force, N
    lever_arm: Any      # a0, m
    height: Any         # h_c: height of the particle's lowest point above the plate, m
    on_asperity: Any    # bool: the first contact is an asperity
    energy: Any = None  # adhesion energy -U(h_c), J (rigid van der Waals, every law)


class _Contacts(NamedTuple):
    rho: Any
    r_i: Any
    mask: Any
    c1: Any         # highest contact height (-inf: no asperity)
    i1: Any         # its slot
    on: Any         # the first contact is an asperity (c1 > z0)
    arm_pair: Any   # half the in-plane distance between the first two contacts


def _first_contacts(R, asp, draws, count, cutoff, z0):
    """Which asperity the sphere touches first and the geometric lever arm: half the
    in-plane distance to the next contact (the next asperity reaching z0, else the
    plate below the centre)."""
    K = draws.u.shape[-1]
    mask = jnp.arange(K) < count
    rho, r_i = _geometry(R, asp, draws, cutoff)
    c = jnp.where(mask, _contact_heights(R, rho, r_i, z0), -jnp.inf)
    (c1, c2), (i1, i2) = _top2(c)
    x1, y1 = rho[i1] * jnp.cos(draws.phi[i1]), rho[i1] * jnp.sin(draws.phi[i1])
    second = c2 > z0
    x2 = jnp.where(second, rho[i2] * jnp.cos(draws.phi[i2]), 0.0)
    y2 = jnp.where(second, rho[i2] * jnp.sin(draws.phi[i2]), 0.0)
    arm = 0.5 * jnp.sqrt((x1 - x2) ** 2 + (y1 - y2) ** 2 + 1e-60)
    return _Contacts(rho, r_i, mask, c1, i1, c1 > z0, arm)


def _asperity_energy_force(R, A, rho, r_i, mask, h):
    """Van der Waals energy U(h) of the asperities in ``mask`` (sphere-sphere, Hamaker)
    and dU/dh in closed form (:func:`~foulingjax.interactions.vdw.vdw_force_hamaker_sphere_sphere`
    times dgap/dh = (R + h)/d), not an automatic derivative: a fit differentiates this
    force once more, and the nested automatic derivative over every slot of every draw
    made the bimodal resuspension fit's value and gradient 1.5 times slower."""
    d = jnp.sqrt(rho**2 + (R + h) ** 2)
    gap = (rho**2 + h * (h + 2.0 * R)) / (d + R) - r_i  # roughness._gap, sharing d
    live = mask & (gap > _TINY)  # vdw's clamp: flat (no force) below its floor
    gap = jnp.where(live, gap, 1.0)  # no NaN leak from empty slots
    dudh = _hamaker_sphere_sphere_dudh(gap, R, r_i, A) * (R + h) / d
    u = vdw_hamaker_sphere_sphere(gap, R, r_i, A, _TINY)
    return jnp.sum(jnp.where(live, u, 0.0)), jnp.sum(jnp.where(live, dudh, 0.0))


def _noncontact_force(p, large, g: _Contacts, h, with_energy=False):
    """dU/dh of the large-scale elements the sphere does not touch, at height h (the
    plate counts when the sphere rests on a large asperity); with ``with_energy`` also
    their energy U(h). Closed-form derivative (:func:`_asperity_energy_force`)."""
    R, A = p.radius, p.hamaker
    not_contact = g.mask & (jnp.arange(g.mask.shape[-1]) != jnp.where(g.on, g.i1, -1))
    u, f = _asperity_energy_force(R, A, g.rho, g.r_i, not_contact, h)
    on = (1.0 - large.coverage) * jnp.where(g.on, 1.0, 0.0)
    f = f + on * _vdw_plate_force(h, R, A)
    if not with_energy:
        return f
    return f, u + on * vdw_hamaker_sphere_plate(h, R, A, _TINY)


def rough_contact(p: AdhesionParams, asp: Asperities, draws: AdhesionDraws, count,
                  cutoff=DEFAULT_CUTOFF, law="hamaker", radius=None):
    """Adhesion of a sphere (effective radius ``radius``, default p.radius) on one
    realisation of a plate with ``count`` asperities (first slots of ``draws``, (K,)).
    Returns :class:`Contact`. ``law`` applies to the plate contact (a particle that
    touches no asperity); asperity contacts are rigid van der Waals at z0."""
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    R = p.radius if radius is None else radius
    z0 = p.z0
    g = _first_contacts(R, asp, draws, count, cutoff, z0)
    on_asp = g.on
    h_c = jnp.where(on_asp, g.c1, z0)

    # every gap is >= z0 at h >= h_c up to rounding; no clamp at z0 (a max() would zero
    # the force of the contacting asperity when rounding puts it below z0)
    u_a, f_asp = _asperity_energy_force(R, p.hamaker, g.rho, g.r_i, g.mask, h_c)
    f_plate = _vdw_plate_force(h_c, R, p.hamaker)
    energy = -((1.0 - asp.coverage) * vdw_hamaker_sphere_plate(h_c, R, p.hamaker, _TINY) + u_a)
    if law != "hamaker":
        f_plate = jnp.where(on_asp, f_plate, smooth_adhesion_force(p, law, R))
    force = (1.0 - asp.coverage) * f_plate + f_asp
    r1 = g.r_i[g.i1]
    a_asp = smooth_lever_arm(p, R * r1 / (R + r1))
    arm = jnp.where(on_asp, jnp.maximum(g.arm_pair, a_asp), smooth_lever_arm(p, R))
    return Contact(force, arm, h_c, on_asp, energy)


def bimodal_contact(p: AdhesionParams, large: Asperities, small: Asperities,
                    draws_large: AdhesionDraws, count_large, draws_small: AdhesionDraws,
                    count_small, cutoff=DEFAULT_CUTOFF, law="hamaker"):
    """Two-scale adhesion (module docstring) for one realisation of each scale.
    Large asperities must be monodisperse (radius_spread 0): the small-scale problem
    is then solved for two effective radii only, which keeps the exact count
    marginalisation of :func:`expected_adhesion` affordable."""
    R, z0 = p.radius, p.z0
    g = _first_contacts(R, large, draws_large, count_large, cutoff, z0)
    rL = g.r_i[g.i1]
    R_c = jnp.where(g.on, R * rL / (R + rL), R)
    sc = rough_contact(p, small, draws_small, count_small, cutoff, law, radius=R_c)
    lift = sc.height - z0  # small asperities hold every element off by this much
    h_L = jnp.where(g.on, g.c1, z0) + lift
    f_nc, u_nc = _noncontact_force(p, large, g, h_L, with_energy=True)
    arm = jnp.where(g.on, jnp.maximum(g.arm_pair, sc.lever_arm), sc.lever_arm)
    return Contact(sc.force + f_nc, arm, h_L, g.on | sc.on_asperity, sc.energy - u_nc)


def _check_roughness(name, asp):
    r, s = float(asp.asperity_radius), float(asp.coverage)
    if not (r > 0 and math.isfinite(r)):
        raise ValueError(f"{name} asperity_radius must be > 0 m, got {r}")
    if not (0.0 <= s < 1.0):
        raise ValueError(f"{name} coverage must be in [0, 1), got {s}")


def sample_adhesion(key, p: AdhesionParams, asp: Asperities, realizations,
                    cutoff=DEFAULT_CUTOFF, law="hamaker", small: Asperities | None = None,
                    k_max=None):
    """Plain Monte Carlo over surface realisations (Poisson counts drawn). ``small``
    given: bimodal roughness with ``asp`` the large scale. Returns a :class:`Contact`
    of arrays (realizations,). A count above the slot capacity raises."""
    from .roughness import poisson_cap

    _check_roughness("asperity", asp)
    if small is not None:
        _check_roughness("small-asperity", small)
        if float(asp.radius_spread) != 0.0:
            raise ValueError("bimodal roughness: large radius_spread must be 0, got "
                             f"{float(asp.radius_spread)}")
    k1, k2, k3, k4 = jax.random.split(key, 4)
    lam = float(mean_count(p.radius, asp, cutoff))
    KL = k_max or max(poisson_cap(lam, 1e-9), 2)
    nL = jax.random.poisson(k1, lam, (realizations,))
    if int(jnp.max(nL)) > KL:
        raise ValueError(f"asperity count {int(jnp.max(nL))} exceeds k_max={KL}")
    dL = make_adhesion_draws(k2, (realizations, KL))
    if small is None:
        f = jax.jit(jax.vmap(lambda d, n: rough_contact(p, asp, d, n, cutoff, law)))
        return f(dL, nL)
    lamS = float(mean_count(p.radius, small, cutoff))
    KS = max(poisson_cap(lamS, 1e-9), 2)
    nS = jax.random.poisson(k3, lamS, (realizations,))  # drawn at the largest R_c
    dS = make_adhesion_draws(k4, (realizations, KS))
    # The small count is Poisson with the mean of the contact's R_c; thin the count
    # drawn at R (binomial thinning keeps it exactly Poisson(lambda(R_c))).
    thin = jax.random.uniform(jax.random.fold_in(k3, 1), (realizations, KS))

    if int(jnp.max(nS)) > KS:
        raise ValueError(f"small-asperity count {int(jnp.max(nS))} exceeds its capacity {KS}")

    def one(dl, nl, ds, ns, th):
        on_large = _first_contacts(p.radius, asp, dl, nl, cutoff, p.z0).on
        r_c = jnp.where(on_large, p.radius * asp.asperity_radius
                        / (p.radius + asp.asperity_radius), p.radius)
        keep = mean_count(r_c, small, cutoff) / mean_count(p.radius, small, cutoff)
        # slots beyond ns are empty anyway; thinning keeps slot order (uniform u).
        kept = (jnp.arange(ds.u.shape[-1]) < ns) & (th < keep)
        order = jnp.argsort(~kept)  # kept slots first, preserving the draws
        ds2 = AdhesionDraws(ds.u[order], ds.z[order], ds.phi[order])
        return bimodal_contact(p, asp, small, dl, nl, ds2, jnp.sum(kept), cutoff, law)

    return jax.jit(jax.vmap(one))(dL, nL, dS, nS, thin)


def adhesion_statistics(values):
    """mean, std, 5/50/95 % quantiles of a sample (same units as the input)."""
    v = jnp.asarray(values)
    q = jnp.quantile(v, jnp.array([0.05, 0.5, 0.95]))
    return {"mean": jnp.mean(v), "std": jnp.std(v), "q05": q[0], "q50": q[1], "q95": q[2]}


def adhesion_count_window(radius_min, radius_max, asp: Asperities, cutoff=DEFAULT_CUTOFF,
                          tol=1e-7, scale=(1.0, 1.0)):
    """Host-side count window covering lambda for every particle radius in
    [radius_min, radius_max] and roughness scaled by ``scale`` = (min, max) factors
    of the Poisson mean (use the range a fit may visit)."""
    lo = float(mean_count(radius_min, asp, cutoff)) * scale[0]
    hi = float(mean_count(radius_max, asp, cutoff)) * scale[1]
    return count_window(lo, hi, tol)


def expected_adhesion(f, p: AdhesionParams, asp: Asperities, draws: AdhesionDraws, k_lo,
                      cutoff=DEFAULT_CUTOFF, law="hamaker", radius=None, skip_below=1e-14):
    """E[f(force, lever_arm)] over single-scale surface realisations, the Poisson count
    marginalised exactly over k in [k_lo, k_lo + n_k) (draws of shape (n_k, M, K)),
    Monte Carlo over positions/radii/angles with fixed draws. ``f`` may return an array
    (e.g. one value per friction velocity). Counts whose Poisson weight is below
    ``skip_below`` are skipped (lax.cond inside a sequential lax.map, so a wide window
    that covers every mean a fit may visit costs only the ~10 sqrt(lambda) counts that
    carry weight). Returns (expectation, poisson_mass); 1 - mass bounds the truncation
    error for |f| <= 1 (weights skipped count as missing mass)."""
    R = p.radius if radius is None else radius
    lam = mean_count(R, asp, cutoff)

    def per_count0(d, k):
        ct = jax.vmap(lambda dd: rough_contact(p, asp, dd, k, cutoff, law, R))(d)
        return jnp.mean(jax.vmap(f)(ct.force, ct.lever_arm), axis=0)

    def per_count(d, k):
        return _by_slots(per_count0, d, k)

    return poisson_expectation(per_count, lam, draws, k_lo, skip_below=skip_below)


def _small_scale_table(p, small, draws, k_lo, cutoff, law, radius, skip_below, width=None):
    """Per (count, draw) of the small scale on a contact of effective radius ``radius``:
    force, lever arm, contact height and weight pmf(k)/M (0 for skipped counts).
    ``width`` (static int): evaluate only ``width`` consecutive counts centred on the
    current mean (a dynamic slice of the draws, which stay indexed by absolute count),
    so the table stays small when the window of a fit spans many more counts."""
    n_k, m = draws.u.shape[:2]
    lam = mean_count(radius, small, cutoff)
    if width is not None and width < n_k:
        start = jnp.clip(jnp.round(lax.stop_gradient(lam)).astype(jnp.int32) - k_lo
                         - width // 2, 0, n_k - width)
        draws = AdhesionDraws(*(lax.dynamic_slice_in_dim(x, start, width, 0) for x in draws))
        ks = k_lo + start + jnp.arange(width)
        n_k = width
    else:
        ks = k_lo + jnp.arange(n_k)
    w = jnp.exp(_poisson_logpmf(ks.astype(jnp.result_type(lam, float)), lam))
    w = jnp.where(w >= skip_below, w, 0.0)

    def contacts(d, k):
        ct = jax.vmap(lambda dd: rough_contact(p, small, dd, k, cutoff, law, radius))(d)
        return ct.force, ct.lever_arm, ct.height

    @jax.checkpoint  # reverse mode recomputes each count instead of storing it
    def compute(d, k):
        return _by_slots(contacts, d, k)

    def per_k(args):
        d, k, wk = args
        z = jnp.zeros((m,), w.dtype)
        # skipped counts: any positive force (zero weight; a zero force would make
        # the threshold 0 and its gradient NaN, and 0 * NaN = NaN)
        return lax.cond(wk > 0.0, compute, lambda d, k: (z + 1.0, z + 1e-9, z + p.z0), d, k)

    F, a, h = lax.map(per_k, (draws, ks, w))
    wt = jnp.broadcast_to((w / m)[:, None], (n_k, m))
    return F.reshape(-1), a.reshape(-1), h.reshape(-1), wt.reshape(-1)


def expected_adhesion_bimodal(f, p: AdhesionParams, large: Asperities, small: Asperities,
                              draws_large: AdhesionDraws, kL_lo, draws_small: AdhesionDraws,
                              kS_lo, cutoff=DEFAULT_CUTOFF, law="hamaker",
                              skip_below=1e-14, small_width=None, moment_grid=None):
    """E[f(force, lever_arm)] for bimodal roughness (two-scale model of
    :func:`bimodal_contact`), both Poisson counts marginalised exactly: large draws
    (nL, ML, KL) from count kL_lo, small draws (nS, MS, KS) from kS_lo; the small
    window must cover the means at R and at R r_L/(R + r_L). Large asperities
    monodisperse. ``small_width``: see :func:`_small_scale_table` (the small window
    then only needs to hold the mass for one mean at a time: 12 sqrt(lambda) + 30
    counts holds all but ~1e-9 of it).

    ``moment_grid`` = (ln_lo, ln_hi, n) (n static): ``f`` is then a function of the
    adhesion moment M = F a0 alone, tabulated on the n moments exp(ln_lo + j delta),
    delta = (ln_hi - ln_lo) / (n - 1), and interpolated by the cubic B-spline
    quasi-interpolant in ln M (:func:`moment_spline_coefficients`, :func:`moment_deposit`; a moment
    beyond the table takes the value at its end, so f must be flat there). The
    expectation is the table weighted by the distribution of the moment deposited on
    its nodes, so ``f`` is evaluated n times instead of once per surface realisation:
    for a rate f of M and a vector of friction velocities this removes the factor of
    the velocities from the cost. The error is O(delta^4) per particle, and the
    expectation stays twice continuously differentiable in the parameters.

    Returns (expectation conditional on the windows, i.e. weights normalised, and the
    smallest Poisson mass of the windows)."""
    R, z0 = p.radius, p.z0
    rL = large.asperity_radius
    R_cL = R * rL / (R + rL)
    tabs = [_small_scale_table(p, small, draws_small, kS_lo, cutoff, law, rc, skip_below,
                               small_width)
            for rc in (R, R_cL)]
    nL, ML, KL = draws_large.u.shape
    ksL = kL_lo + jnp.arange(nL)
    lamL = mean_count(R, large, cutoff)
    wL = jnp.exp(_poisson_logpmf(ksL.astype(jnp.result_type(lamL, float)), lamL))

    def large_one(d, k):
        g = _first_contacts(R, large, d, k, cutoff, z0)
        h0 = jnp.where(g.on, g.c1, z0)

        def combine(tab):
            F, a, h, wt = tab
            wt = wt / jnp.sum(wt)  # conditional on the small window
            fnc = jax.vmap(lambda hs: _noncontact_force(p, large, g, h0 + hs - z0))(h)
            arm = jnp.where(g.on, jnp.maximum(g.arm_pair, a), a)
            if moment_grid is not None:
                return moment_deposit((F + fnc) * arm, wt, *moment_grid)
            vals = jax.vmap(f)(F + fnc, arm)
            wb = wt.reshape(wt.shape + (1,) * (vals.ndim - 1))
            return jnp.sum(wb * vals, axis=0)

        # the table is chosen before it is combined (a select of the two results would
        # evaluate the non-contact force and f on both tables under vmap)
        return combine(tuple(jnp.where(g.on, t1, t0) for t1, t0 in zip(tabs[1], tabs[0])))

    wL = jnp.where(wL >= skip_below, wL, 0.0)
    if moment_grid is None:
        out = jax.eval_shape(lambda: f(jnp.ones((), wL.dtype), jnp.ones((), wL.dtype)))
    else:
        out = jax.ShapeDtypeStruct((moment_grid[2],), wL.dtype)

    @jax.checkpoint
    def compute(d, k):
        return _by_slots(lambda dd, k: jnp.mean(jax.vmap(lambda x: large_one(x, k))(dd), axis=0), d, k)

    def per_k(args):  # large counts of negligible weight are skipped (lax.cond)
        d, k, wk = args
        return lax.cond(wk > 0.0, compute, lambda d, k: jnp.zeros(out.shape, out.dtype), d, k)

    vals = lax.map(per_k, (draws_large, ksL, wL))
    wb = (wL / jnp.sum(wL)).reshape(wL.shape + (1,) * (vals.ndim - 1))
    mass = jnp.minimum(jnp.sum(wL), jnp.minimum(jnp.sum(tabs[0][3]), jnp.sum(tabs[1][3])))
    expectation = jnp.sum(wb * vals, axis=0)
    if moment_grid is not None:  # that was the moment's distribution on the nodes
        nodes = moment_nodes(*moment_grid).astype(expectation.dtype)
        expectation = expectation @ moment_spline_coefficients(jax.vmap(f)(nodes))
    return expectation, mass


def moment_nodes(ln_lo, ln_hi, n):
    """The n log-uniform nodes exp(ln_lo) ... exp(ln_hi) of a moment table (see
    :func:`expected_adhesion_bimodal`).

    Args:
        ln_lo: natural logarithm of the first node (M in N m).
        ln_hi: natural logarithm of the last node.
        n: nodes, >= 4 (static).

    Returns:
        The nodes, shape (n,).
    """
    return jnp.exp(ln_lo + (ln_hi - ln_lo) * jnp.arange(n) / (n - 1))


def moment_spline_coefficients(values):
    """Coefficients of the cubic B-spline quasi-interpolant of tabulated values (axis 0
    on the nodes): c_j = f_j - (f_{j+1} - 2 f_j + f_{j-1}) / 6, the end values
    repeated. With :func:`moment_deposit`, sum_j c_j B(s - j) reproduces cubics, so
    its error is O(delta^4) (de Boor, A Practical Guide to Splines, quasi-interpolants).

    Args:
        values: f at the nodes, shape (n, ...).

    Returns:
        The coefficients, same shape.
    """
    pad = jnp.concatenate([values[:1], values, values[-1:]], axis=0)
    return values - (pad[2:] - 2.0 * values + pad[:-2]) / 6.0


def moment_deposit(moment, weight, ln_lo, ln_hi, n):
    """Weights of a sample of moments on the nodes of :func:`moment_nodes`, such that
    ``moment_deposit(M, w, ...) @ moment_spline_coefficients(f(nodes))`` is sum_i w_i Q f(ln M_i),
    Q f the cubic B-spline quasi-interpolant of f in ln M (error O(delta^4), twice
    continuously differentiable in every moment). A moment outside
    [exp(ln_lo + delta), exp(ln_hi - delta)] takes the value at that end: f must be
    flat beyond. The weights are >= 0 and sum to sum(w).

    Args:
        moment: moments M_i >= 0 (any shape), N m.
        weight: their weights, same shape.
        ln_lo: ln of the table's first node (:func:`moment_nodes`).
        ln_hi: ln of its last node.
        n: its node count, >= 4 (static).

    Returns:
        Node weights, shape (n,).
    """
    M = jnp.ravel(moment)
    w = jnp.ravel(weight)
    delta = (ln_hi - ln_lo) / (n - 1)
    s = (jnp.log(jnp.maximum(M, jnp.finfo(M.dtype).tiny)) - ln_lo) / delta
    s = jnp.clip(s, 1.0, n - 2.0)
    k = jnp.clip(jnp.floor(lax.stop_gradient(s)), 1, n - 3)
    t = s - k
    c = 1.0 - t
    b = jnp.stack([c**3, 3.0 * t**3 - 6.0 * t**2 + 4.0, -3.0 * t**3 + 3.0 * t**2 + 3.0 * t + 1.0,
                   t**3]) / 6.0
    idx = k.astype(jnp.int32)[None, :] + jnp.arange(-1, 3)[:, None]
    out = jnp.zeros((n,), jnp.result_type(M, w))
    return out.at[idx.ravel()].add((w[None, :] * b).ravel())