"""Van der Waals (dispersion) interaction laws.

Conventions for every function here:

* ``h`` is the surface-to-surface gap in m, clamped below by ``h_floor`` (default the
  contact distance z0 = 0.165 nm, see :func:`foulingjax.constants.clamp_gap`);
* radii in m, Hamaker constant in J, retardation wavelength ``lam`` in m;
* energies in J (negative = attractive); forces are the scalar normal force in N with
  the sign convention F = -dU/dh (positive = repulsive, pushing the surfaces apart).

All laws are pure jnp functions, differentiable in every argument, vmappable, and
valid in float32 and float64 (the 1/h and log terms are written to avoid the
cancellations that would otherwise appear in single precision for h << R).

Which law when (see also ``docs`` in the README):

=====================  ===========================  ==========================================
law                    geometry                     validity
=====================  ===========================  ==========================================
hamaker                sphere-plate, sphere-sphere  non-retarded, all h (exact for Hamaker's
                                                    pairwise-additive model); over-estimates
                                                    the attraction for h >~ 5 nm
gregory                sphere-plate, sphere-sphere  retarded, h << R, h < lambda/2pi; the
                                                    sphere-plate form carries Henry's extra
                                                    term (large for R <~ 100 nm at h ~ 50 nm)
gregory-1981           sphere-plate                 textbook Gregory (1981), no seed term
czarnecki              sphere-plate                 retarded, large h (h >= lambda/2pi)
gregory-czarnecki      sphere-plate                 all h: Gregory below lambda/2pi, Czarnecki
                                                    rescaled to be continuous above it
=====================  ===========================  ==========================================
"""

from __future__ import annotations

import jax.numpy as jnp

from ..checks import validated
from ..constants import CONTACT_DISTANCE, RETARDATION_WAVELENGTH, clamp_gap

__all__ = [
    "vdw_hamaker_sphere_plate",
    "vdw_hamaker_sphere_sphere",
    "vdw_gregory_sphere_plate",
    "vdw_gregory_sphere_sphere",
    "vdw_czarnecki_sphere_plate",
    "vdw_gregory_czarnecki_sphere_plate",
    "gregory_czarnecki_switch",
    "vdw_force_feke_schowalter_sphere_sphere",
    "vdw_force_feke_schowalter_sphere_plate",
    "vdw_force_hamaker_as_printed",
    "vdw_force_hamaker_derjaguin_sphere_sphere",
    "vdw_force_hamaker_sphere_sphere",
]


@validated(radius="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_hamaker_sphere_plate(h, radius, hamaker, h_floor=CONTACT_DISTANCE):
    """Non-retarded Hamaker sphere-plate energy, full expression (Hamaker 1937):

    U = -(A/6) [R/h + R/(h + 2R) + ln(h / (h + 2R))]

    Reduces to the Derjaguin limit -A R / (6 h) for h << R (Henry's perspective, vdW slide, with
    lambda -> inf). Exact limit of :func:`vdw_hamaker_sphere_sphere` as R2 -> inf.
    """
    h = clamp_gap(h, h_floor)
    return -(hamaker / 6.0) * (radius / h + radius / (h + 2.0 * radius)
                               - jnp.log1p(2.0 * radius / h))


@validated(radius1="(0, inf]", radius2="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_hamaker_sphere_sphere(h, radius1, radius2, hamaker, h_floor=CONTACT_DISTANCE):
    """Non-retarded Hamaker energy of two spheres of unequal radii (Hamaker 1937):

    U = -(A/6) [2 R1 R2 / (r^2 - (R1+R2)^2) + 2 R1 R2 / (r^2 - (R1-R2)^2)
                + ln((r^2 - (R1+R2)^2) / (r^2 - (R1-R2)^2))],   r = h + R1 + R2.

    Written with r^2 - (R1+R2)^2 = h (h + 2R1 + 2R2) and r^2 - (R1-R2)^2 =
    (h + 2R1)(h + 2R2) so that no difference of large numbers is formed. Derjaguin
    limit (h << R): -A R1 R2 / (6 h (R1 + R2)).
    """
    h = clamp_gap(h, h_floor)
    # dimensionless (lengths / R1) so float32 and its gradients stay in range
    x = h / radius1
    y = radius2 / radius1
    p = x * (x + 2.0 + 2.0 * y)
    q = (x + 2.0) * (x + 2.0 * y)
    rr = 2.0 * y
    return -(hamaker / 6.0) * (rr / p + rr / q + jnp.log(p / q))


@validated(radius="(0, inf]", hamaker="(-inf, inf)", lam="(0, inf]", h_floor="(0, inf)")
def vdw_gregory_sphere_plate(h, radius, hamaker, lam=RETARDATION_WAVELENGTH,
                             perspective_term=True, h_floor=CONTACT_DISTANCE):
    """Retarded sphere-plate energy after Gregory (1981), as written in Henry's perspective
    (vdW formulae slide, branch h < lambda/2pi):

    U = -(A R / 6h) / (1 + 14 h/lambda + 5 pi h^3 / (4.9 lambda R^2))

    The last term of the denominator is in Henry's perspective (and in Code_Saturne) but not in
    Gregory's paper; it is kept by default and dropped with
    ``perspective_term=False``, which gives textbook Gregory (1981) -A R/(6h)/(1 + 14h/lambda).
    It is negligible for h << R (relative size 0.36 h^3/(lambda R^2) vs 14 h/lambda).
    """
    h = clamp_gap(h, h_floor)
    denom = 1.0 + 14.0 * h / lam
    if perspective_term:
        denom = denom + (5.0 * jnp.pi / 4.9) * (h / radius) ** 2 * (h / lam)
    return -(hamaker / 6.0) * (radius / h) / denom


@validated(radius1="(0, inf]", radius2="(0, inf]", hamaker="(-inf, inf)", lam="(0, inf]", h_floor="(0, inf)")
def vdw_gregory_sphere_sphere(h, radius1, radius2, hamaker, lam=RETARDATION_WAVELENGTH,
                              h_floor=CONTACT_DISTANCE):
    """Retarded sphere-sphere energy after Gregory (1981), Henry's perspective (vdW formulae slide,
    sphere-asperity form):

    U = -A R1 R2 / (6 h (R1 + R2)) * (1 - (5.32 h / lambda) ln(1 + lambda / (5.32 h)))

    -> non-retarded Derjaguin limit as lambda -> inf.
    """
    h = clamp_gap(h, h_floor)
    x = 5.32 * h / lam
    corr = 1.0 - x * jnp.log1p(1.0 / x)
    # (R_eff / h) formed first: a dimensional denominator holding a parameter would
    # overflow float32 reverse-mode cotangents (~1/length^2)
    reff = radius1 / (1.0 + radius1 / radius2)
    return -(hamaker / 6.0) * (reff / h) * corr


@validated(radius="(0, inf]", hamaker="(-inf, inf)", lam="(0, inf]", h_floor="(0, inf)")
def vdw_czarnecki_sphere_plate(h, radius, hamaker, lam=RETARDATION_WAVELENGTH,
                               h_floor=CONTACT_DISTANCE):
    """Retarded sphere-plate energy at large separation (Czarnecki), exactly as written
    in Henry's perspective (vdW formulae slide, branch h >= lambda/2pi):

    U = A (2.45 lambda / 60 pi) [(h - R)/h^2 - (h + 3R)/(h + 2R)^2]
      - A (2.17 lambda^2 / 720 pi^2) [(h - 2R)/h^3 - (h + 4R)/(h + 2R)^3]
      + A (0.59 lambda^3 / 5040 pi^3) [(h - 3R)/h^4 - (h + 5R)/(h + 2R)^4]

    Stated valid for h >= lambda / 2pi; evaluated as written for any h here (it
    diverges like -1/h^4 at contact). For R = 0.4 um and lambda = 100 nm it lies about
    12 % above (more attractive than) the Gregory branch at the switch; use
    :func:`vdw_gregory_czarnecki_sphere_plate` for a continuous law.
    """
    h = clamp_gap(h, h_floor)
    # in s = h/R and l = lambda/R: (h - R)/h^2 = (s - 1)/(R s^2), etc. (float32-safe)
    s = h / radius
    l = lam / radius
    g = s + 2.0
    t1 = (s - 1.0) / s**2 - (s + 3.0) / g**2
    t2 = (s - 2.0) / s**3 - (s + 4.0) / g**3
    t3 = (s - 3.0) / s**4 - (s + 5.0) / g**4
    pi = jnp.pi
    return hamaker * (2.45 * l / (60.0 * pi) * t1
                      - 2.17 * l**2 / (720.0 * pi**2) * t2
                      + 0.59 * l**3 / (5040.0 * pi**3) * t3)


def gregory_czarnecki_switch(lam=RETARDATION_WAVELENGTH):
    """Switching gap of the combined law, h_s = lambda / (2 pi) (Henry's perspective)."""
    return lam / (2.0 * jnp.pi)


@validated(radius="(0, inf]", hamaker="(-inf, inf)", lam="(0, inf]", h_floor="(0, inf)")
def vdw_gregory_czarnecki_sphere_plate(h, radius, hamaker, lam=RETARDATION_WAVELENGTH,
                                       matched=True, h_floor=CONTACT_DISTANCE):
    """Combined retarded sphere-plate law of Henry's perspective: Gregory for h < lambda/2pi,
    Czarnecki for h >= lambda/2pi.

    The two branches as written do not meet at h_s = lambda/2pi. With ``matched=True``
    (default) the Czarnecki branch is multiplied by the constant
    c = U_Gregory(h_s) / U_Czarnecki(h_s), so that the energy is continuous at h_s (C0;
    the force jumps by the factor c there) while keeping Czarnecki's shape at large h
    and Gregory's unchanged where barriers and minima usually lie. c depends on R and
    lambda only (A cancels), is differentiable, and is 1/1.117 = 0.895 for R = 0.4 um,
    lambda = 100 nm. ``matched=False`` gives the discontinuous law exactly as written.

    Both branches are evaluated at a safe argument inside the other one's range so that
    gradients through :func:`jnp.where` are finite (no NaN from the unused branch).
    """
    h = clamp_gap(h, h_floor)
    hs = gregory_czarnecki_switch(lam)
    near = h < hs
    h_near = jnp.where(near, h, hs)
    h_far = jnp.where(near, hs, h)
    u_g = vdw_gregory_sphere_plate(h_near, radius, hamaker, lam, h_floor=h_floor)
    u_c = vdw_czarnecki_sphere_plate(h_far, radius, hamaker, lam, h_floor=h_floor)
    if matched:
        c = (vdw_gregory_sphere_plate(hs, radius, 1.0, lam, h_floor=h_floor)
             / vdw_czarnecki_sphere_plate(hs, radius, 1.0, lam, h_floor=h_floor))
        u_c = c * u_c
    return jnp.where(near, u_g, u_c)


# ---------------------------------------------------------------------------------
# Force forms
# ---------------------------------------------------------------------------------

@validated(radius="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_force_feke_schowalter_sphere_sphere(h, radius, hamaker, h_floor=CONTACT_DISTANCE):
    """Van der Waals force between two equal spheres of radius a, Agbangla et al. (2014) eq (10)
    (Feke and Schowalter):

    F = (4A / 3a) (z/a + 2) (1/(b1 b2) - (1/b1^2 + 1/b2^2)/2),
    b1 = (z/a)^2 + 4 z/a,  b2 = b1 + 4.

    Negative (attractive). It is exactly -dU/dh of :func:`vdw_hamaker_sphere_sphere`
    with R1 = R2 = a. The bracket equals -(1/b1 - 1/b2)^2 / 2 = -8/(b1 b2)^2, which is
    how it is evaluated (no cancellation).
    """
    h = clamp_gap(h, h_floor)
    s = h / radius
    b1 = s**2 + 4.0 * s
    b2 = b1 + 4.0
    return (4.0 * hamaker / (3.0 * radius)) * (s + 2.0) * (-8.0 / (b1 * b2) ** 2)


@validated(radius="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_force_feke_schowalter_sphere_plate(h, radius, hamaker, h_floor=CONTACT_DISTANCE):
    """Sphere-wall van der Waals force, Agbangla et al. (2014) eq (12) (eq 10 with one radius
    infinite):

    F = (A / 3a) (1/(b11 b22) - (1/b11^2 + 1/b22^2)/2),  b11 = z/a, b22 = z/a + 2.

    Exactly -dU/dh of :func:`vdw_hamaker_sphere_plate`. The bracket is
    -(1/b11 - 1/b22)^2/2 = -2/(b11 b22)^2.
    """
    h = clamp_gap(h, h_floor)
    s = h / radius
    return (hamaker / (3.0 * radius)) * (-2.0 / (s * (s + 2.0)) ** 2)


def _hamaker_sphere_sphere_dudh(h, radius1, radius2, hamaker):
    # dU/dh of vdw_hamaker_sphere_sphere (h already clamped), in the closed form
    # derived in vdw_force_hamaker_sphere_sphere's docstring
    x = h / radius1
    y = radius2 / radius1
    tu = 1.0 / (x * (x + 2.0 + 2.0 * y)) / ((x + 2.0) * (x + 2.0 * y))  # 1/(p q)
    return (32.0 / 3.0) * (hamaker / radius1) * y**3 * (x + 1.0 + y) * tu**2


@validated(radius1="(0, inf]", radius2="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_force_hamaker_sphere_sphere(h, radius1, radius2, hamaker, h_floor=CONTACT_DISTANCE):
    """Van der Waals force between two spheres of unequal radii, exactly -dU/dh of
    :func:`vdw_hamaker_sphere_sphere` (Hamaker 1937) in closed form:

    F = -(32 A / 3 R1) y^3 (x + 1 + y) / (p q)^2,
    x = h/R1, y = R2/R1, p = x (x + 2 + 2y), q = (x + 2)(x + 2y).

    With dp/dx = dq/dx = 2 (x + 1 + y) and q - p = 4y, the bracket of dU/dx,
    1/p - 1/q - 2y (1/p^2 + 1/q^2), equals -2y (1/p - 1/q)^2 = -32 y^3/(p q)^2, which is
    how it is evaluated (no cancellation, and no second differentiation when the force
    itself is differentiated). Equal radii give
    :func:`vdw_force_feke_schowalter_sphere_sphere`; h << R gives the Derjaguin force
    :func:`vdw_force_hamaker_derjaguin_sphere_sphere`. Negative = attractive.
    """
    h = clamp_gap(h, h_floor)
    return -_hamaker_sphere_sphere_dudh(h, radius1, radius2, hamaker)


@validated(radius_i="(0, inf]", radius_j="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_force_hamaker_as_printed(h, radius_i, radius_j, hamaker, h_floor=CONTACT_DISTANCE):
    """Hamaker sphere-sphere force exactly as printed in Amir Hosseini & Tahmasebi (2023) eq (6):

    f = -A r_i r_j / (6 H^2 (r_i + r_j)^2)

    Warning: as printed this is not dimensionally a force (J/m^2 = N/m): it is the
    Derjaguin force :func:`vdw_force_hamaker_derjaguin_sphere_sphere` divided by
    (r_i + r_j). Kept for reproducing that paper; use the Derjaguin form for physics.
    Negative = attractive.
    """
    h = clamp_gap(h, h_floor)
    return -hamaker * radius_i * radius_j / (6.0 * h**2 * (radius_i + radius_j) ** 2)


@validated(radius1="(0, inf]", radius2="(0, inf]", hamaker="(-inf, inf)", h_floor="(0, inf)")
def vdw_force_hamaker_derjaguin_sphere_sphere(h, radius1, radius2, hamaker,
                                              h_floor=CONTACT_DISTANCE):
    """Derjaguin-limit Hamaker force between spheres, -dU/dh of
    U = -A R1 R2 / (6 h (R1 + R2)):  F = -A R1 R2 / (6 h^2 (R1 + R2)) (the
    dimensionally consistent form of Amir Hosseini & Tahmasebi (2023) eq 6)."""
    h = clamp_gap(h, h_floor)
    return -hamaker * radius1 * radius2 / (6.0 * h**2 * (radius1 + radius2))
