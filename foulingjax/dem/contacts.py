"""Pair contact laws for the DEM engine, built from the kernels of
:mod:`foulingjax.interactions.contact`.

A contact law here is a :class:`ContactLaw` (a pytree of parameters; the law's name is
static) and one function, :func:`contact_force`, that turns the geometry and the
relative motion of one contact (particle-particle or particle-wall) into the force and
torque on the first body and the updated pair history. The engine vmaps it over the
dense neighbour array, so each pair is seen twice (i->j and j->i) and the two halves are
exact mirror images (F_ji = -F_ij, xi_ji = -xi_ij); that costs twice the flops of a
half list but needs no scatter-add, which is what makes the CPU path fast.

Laws (``law``):

* ``"hooke"``: linear spring-dashpot F_n = k_n delta + c_n d(delta)/dt (Amir Hosseini & Tahmasebi (2023) eq 4;
  Barros (MSc thesis) table 5.1), c_n from the restitution coefficient for the pair's effective
  mass (:func:`~foulingjax.interactions.contact.hooke_damping_from_restitution`), so the
  restitution is exact whatever the masses. The dashpot is weighted by the fraction of
  the last step spent in contact, so it switches on and off continuously and gradients
  in the contact parameters see the contact opening (see :func:`contact_force`).
* ``"hertz"``: F_n = (4/3) E* sqrt(R) delta^{3/2} plus the Tsuji-type dashpot
  2 sqrt(5/6) beta sqrt(S_n m*) d(delta)/dt, S_n = 2 E* sqrt(R delta),
  beta = -ln e / sqrt(ln^2 e + pi^2) (the damping used by LAMMPS ``granular`` and EDEM;
  restitution then depends weakly on speed, which is physical for Hertz).
* ``"jkr"``: the JKR force of the JKR microchannel study eqs (6)-(10) with its hysteresis: a contact forms
  when the surfaces touch (delta >= 0) and breaks only at delta = -delta_C, which the
  pair state ``touching`` remembers; plus the Hooke-like dashpot with the stiffness
  dF/d(delta) at zero load. Under load control the pull-off force is F_C = 3 pi gamma R.

Tangential (when ``friction > 0``): the Coulomb-limited spring with history (Amir Hosseini & Tahmasebi (2023)
eq 5) with stiffness k_t = ``tangential_ratio`` k_n (Hooke) or 8 G* sqrt(R delta)
(Hertz/JKR, G* = E* ``tangential_ratio``), and no tangential dashpot by default.
jax-md has no tangential history or sphere rotation; both live in the engine's own
state (``history`` per neighbour slot, ``omega`` per particle).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..interactions import contact as ck

__all__ = ["ContactLaw", "contact_force", "LAWS", "pair_stiffness", "friction_on"]

LAWS = ("hooke", "hertz", "jkr")


class ContactLaw(NamedTuple):
    """Parameters of a contact law (SI). ``law`` is static (it selects the code path);
    the floats are differentiable, the friction coefficient too (a traced one takes the
    frictional path, :func:`friction_on`).

    Attributes:
        law: "hooke", "hertz" or "jkr" (module docstring).
        stiffness: k_n of the Hooke law (N/m).
        modulus: effective modulus E* (Pa) for Hertz and JKR.
        restitution: normal restitution coefficient e in (0, 1].
        surface_energy: gamma of the JKR microchannel study (J/m^2, F_C = 3 pi gamma R) for JKR.
        friction: Coulomb coefficient mu (0 switches the tangential force off).
        tangential_ratio: k_t / k_n (Hooke, default 2/7) or G*/E* (Hertz/JKR).
        tangential_damping: c_t / c_n (default 0, as LAMMPS ``dampflag 0``-like sticking).
    """

    law: str = "hooke"
    stiffness: float = 1.0e3
    modulus: float = 1.0e9
    restitution: float = 0.9
    surface_energy: float = 0.0
    friction: float = 0.0
    tangential_ratio: float = 2.0 / 7.0
    tangential_damping: float = 0.0


def friction_on(law: ContactLaw) -> bool:
    """Whether the tangential force (and rotation) is computed: a concrete friction
    coefficient > 0, or a traced one (differentiated, vmapped), whose code path is then
    always the frictional one (mu = 0 on that path gives a zero tangential force)."""
    f = law.friction
    if isinstance(f, jax.core.Tracer):
        return True
    return bool(np.asarray(f) > 0)


def _safe_sqrt(x):
    return jnp.sqrt(jnp.maximum(x, 0.0))


def pair_stiffness(law: ContactLaw, radius, delta):
    """dF_n/d(delta) of the elastic part at overlap ``delta`` (for the time-step check
    and for the dashpots)."""
    if law.law == "hooke":
        return law.stiffness + 0.0 * delta
    if law.law == "hertz":
        return 2.0 * law.modulus * _safe_sqrt(radius * delta)
    # JKR: stiffness at zero load, 2 E* a0 (the contact radius a0 = (9 pi gamma R^2/E*)^(1/3))
    a0 = ck.jkr_equilibrium_radius(law.surface_energy, radius, law.modulus)
    return 2.0 * law.modulus * a0 + 0.0 * delta


def _beta(e):
    le = jnp.log(e)
    return -le / jnp.sqrt(le**2 + jnp.pi**2)


# Vectors are tuples of three arrays (x, y, z components): XLA on CPU runs the
# pair kernel ~4x faster on separate (N, K) component arrays than on (N, K, 3) arrays
# (measured by `foulingjax bench dem`'s profile; the trailing axis of 3 defeats
# vectorisation), so the whole contact kernel is written component-wise.

def dot(a, b):
    """Dot product a . b of two component-tuple vectors (one array per component)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    """Cross product a x b of two component-tuple vectors."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def scale(s, a):
    """Product s a of a scalar (or array broadcasting against the components) and a component-tuple vector."""
    return (s * a[0], s * a[1], s * a[2])


def add(a, b):
    """Sum a + b of two component-tuple vectors."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    """Difference a - b of two component-tuple vectors."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def where(c, a, b):
    """Component-wise ``jnp.where(c, a, b)`` for component-tuple vectors."""
    return tuple(jnp.where(c, x, y) for x, y in zip(a, b))


def tangential_spring3(xi, v_t, dt, k_t, c_t, friction, normal_force):
    """One update of the Coulomb-limited tangential spring with history (Cundall &
    Strack 1979; Amir Hosseini & Tahmasebi 2023, eq. 5), on component tuples.

    Args:
        xi: accumulated tangential displacement (m), a tuple of three arrays.
        v_t: tangential relative velocity (m/s), a tuple of three arrays.
        dt: time step (s).
        k_t: tangential stiffness (N/m).
        c_t: tangential damping coefficient (kg/s).
        friction: Coulomb friction coefficient mu.
        normal_force: normal force (N); the tangential force is limited to mu |F_n|.

    Returns:
        (xi', F_t): the trial force is F = -k_t (xi + v_t dt) - c_t v_t; on sliding it is
        limited to mu |F_n| along itself and the spring reset so that it matches.
    """
    xi_new = add(xi, scale(dt, v_t))
    f_trial = sub(scale(-k_t, xi_new), scale(c_t, v_t))
    norm2 = dot(f_trial, f_trial)
    norm = jnp.sqrt(jnp.where(norm2 > 0, norm2, 1.0))
    limit = friction * jnp.abs(normal_force)
    slide = norm > limit
    f = where(slide, scale(limit / norm, f_trial), f_trial)
    inv_k = 1.0 / k_t
    xi_slide = scale(-inv_k, add(f, scale(c_t, v_t)))
    return where(slide, xi_slide, xi_new), f


def contact_force(law: ContactLaw, n, delta, v_c, radius_i, radius_eff, mass_eff,
                  history, touching, dt):
    """Force on body i from one contact, its torque about i's centre and the new pair state.

    Vectors are tuples of three equally shaped arrays. The laws are those of the module
    docstring (Hooke: Amir Hosseini & Tahmasebi (2023) eq 4; JKR: the JKR microchannel
    study eqs (6)-(10); tangential spring: Amir Hosseini & Tahmasebi (2023) eq 5).

    Args:
        law: the contact law and its parameters (``law.law`` is static).
        n: unit vector from the other body towards i (component tuple).
        delta: overlap R_i + R_j - |r| (m; negative = gap).
        v_c: velocity of i's surface relative to the other's at the contact point (m/s,
            component tuple).
        radius_i: lever arm of i (its radius, m).
        radius_eff: the pair's effective radius R_i R_j / (R_i + R_j) (m; R_i for a wall).
        mass_eff: the pair's effective mass m_i m_j / (m_i + m_j) (kg; m_i for a wall).
        history: tangential spring displacement xi (m, component tuple).
        touching: bool array, the JKR contact state of the previous step.
        dt: time step (s).

    Returns:
        (force, torque, new_history, new_touching): force (N) and torque (N m) are
        component tuples (torque None when friction is off); new_touching is the contact
        state (JKR) or, for Hooke, whether the pair is engaged (overlapping, or separated
        by less than one step of travel, where the partial dashpot and the spring still
        act).
    """
    vn = dot(v_c, n)
    delta_dot = -vn  # > 0 while approaching
    if law.law == "jkr":
        dc = ck.jkr_critical_overlap(law.surface_energy, radius_eff, law.modulus)
        on = jnp.where(touching, delta > -dc, delta >= 0.0)
    else:
        on = delta > 0.0
    d_pos = jnp.where(on, delta, 0.0)

    if law.law == "hooke":
        c_n = ck.hooke_damping_from_restitution(law.restitution, law.stiffness, mass_eff)
        f_el = law.stiffness * d_pos
    elif law.law == "hertz":
        f_el = ck.hertz_force(d_pos, radius_eff, law.modulus)
        s_n = 2.0 * law.modulus * _safe_sqrt(radius_eff * d_pos)
        c_n = 2.0 * jnp.sqrt(5.0 / 6.0) * _beta(law.restitution) * jnp.sqrt(s_n * mass_eff)
    else:
        f_el = ck.jkr_force(d_pos, law.surface_energy, radius_eff, law.modulus)
        k0 = pair_stiffness(law, radius_eff, delta)
        c_n = ck.hooke_damping_from_restitution(law.restitution, k0, mass_eff)
    if law.law == "hooke":
        # The linear dashpot force c_n d(delta)/dt is nonzero at the instants the
        # contact closes and opens, so a contact switched on and off at whole steps
        # puts a jump into the force at a time that moves with the parameters, and a
        # pathwise gradient (jax.grad through the rollout) misses it: d(v')/de was
        # 9 % (e = 0.5) to 27 % (e = 0.3) low at every dt. The dashpot is therefore
        # weighted by the fraction w of the last step during which the surfaces
        # overlapped, for straight-line motion at the step's velocity (velocity Verlet
        # evaluates the force at x_n with v_{n-1/2} = (x_n - x_{n-1}) / dt, so
        # delta_{n-1} = delta_n - d(delta)/dt dt): approaching, w = clip(delta /
        # travel, 0, 1); separating, w = clip(1 + delta / travel, 0, 1), travel =
        # |d(delta)/dt| dt. The windows of successive steps tile time exactly (the
        # fraction of [t_{n-1}, t_n] depends on delta_{n-1} and delta_n only), so the
        # discrete impulse is a continuous, piecewise smooth function of every
        # parameter and its gradient converges to the dt -> 0 one
        # (tests/test_dem.py::test_gradient_through_a_collision_rollout). The elastic
        # part k delta is continuous at delta = 0 and is not weighted; the Hertz
        # dashpot vanishes as delta^(1/4) and needs none. A separating pair feels the
        # partial dashpot for up to one step after ``on`` goes false, and its
        # tangential spring runs on through that step (``engaged``): the Coulomb limit
        # mu |F_n| then falls to zero with w, so the friction force, which jumped from
        # mu |c_n d(delta)/dt| to zero when the contact opened, is continuous too.
        travel = jnp.abs(delta_dot) * dt
        moving = travel > 0
        frac = delta / jnp.where(moving, travel, 1.0) + jnp.where(delta_dot < 0, 1.0, 0.0)
        w = jnp.where(moving, jnp.clip(frac, 0.0, 1.0), jnp.where(on, 1.0, 0.0))
        f_n = jnp.where(on, f_el, 0.0) + w * c_n * delta_dot
        engaged = on | (w > 0)
    else:
        f_n = jnp.where(on, f_el + c_n * delta_dot, 0.0)
        engaged = on
    force = scale(f_n, n)
    torque = None
    new_hist = history
    if friction_on(law):
        v_t = sub(v_c, scale(vn, n))
        # rotate the stored spring into the current tangent plane, keeping its length
        # (as LAMMPS gran/*/history does), so a rigidly rotating pair feels no friction
        xi_t = sub(history, scale(dot(history, n), n))
        l_old2 = dot(history, history)
        l_new2 = dot(xi_t, xi_t)
        ratio = jnp.sqrt(jnp.where(l_new2 > 0, l_old2 / jnp.where(l_new2 > 0, l_new2, 1.0), 1.0))
        xi_t = scale(ratio, xi_t)
        if law.law == "hooke":
            k_t = law.tangential_ratio * law.stiffness
        else:
            k_t = jnp.maximum(8.0 * law.tangential_ratio * law.modulus
                              * _safe_sqrt(radius_eff * d_pos), 1e-30)
        c_t = law.tangential_damping * c_n
        # Coulomb limit on |F_n| (an adhesive JKR contact is limited by |F_n| as well)
        xi_new, f_t = tangential_spring3(xi_t, v_t, dt, k_t, c_t, law.friction, f_n)
        zero = jnp.zeros_like(delta)
        new_hist = where(engaged, xi_new, (zero, zero, zero))
        f_t = where(engaged, f_t, (zero, zero, zero))
        force = add(force, f_t)
        # contact point at -R_i n from i's centre
        torque = cross(scale(-radius_i, n), f_t)
    return force, torque, new_hist, engaged
