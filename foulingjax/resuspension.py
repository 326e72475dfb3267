"""Rolling resuspension of particles from a rough wall in a turbulent boundary layer
(Henry's perspective, "A one-point PDF approach for colloidal resuspension").

Forces and moments
------------------
* Mean drag on a sphere touching the wall, centre in the viscous sublayer (R+ =
  R u*/nu < ~5): O'Neill (1968) F = 1.7009 x 6 pi mu R U(R) with U(R) = u*^2 R / nu, i.e.
  F_drag = 1.7009 x 6 pi rho u*^2 R^2 (~32 rho u*^2 R^2). Lift is neglected (small
  next to drag for these particles, as in Reeks & Hall 2001 for the rolling mode).
* Moments about the contact (Henry's perspective): M_drag = 1.4 R F_drag, M_adh = F_adh a0,
  I = 7 m R^2 / 5 (moment of inertia about the contact point).
* Fluctuations: F_drag(t) = <F_drag> (1 + eps xi(t)), i.e. the streamwise fluid
  velocity seen at the particle centre fluctuates with relative rms eps. xi is a
  unit-variance stationary Gaussian process from a second-order Langevin model (two
  linear relaxations in series with one time scale T, the structure of Sawford's 1991
  second-order model, Phys. Fluids A 3, 1577): d eta = -eta/T dt + sqrt(4/T) dW,
  d xi = (eta - xi)/T dt. Unlike a first-order (Ornstein-Uhlenbeck) model, xi is
  differentiable, so its mean up-crossing frequency is finite: Rice's formula gives
  n = 1/(2 pi T). T is set from the wall units so that n = n+ u*^2/nu with
  n+ = 0.00658, and eps = 0.2: the two values Reeks & Hall (2001) took from Hall's
  measurements of the aerodynamic force on a wall-mounted sphere. Both are closure
  constants (``DragClosure``), fixed in the fits unless the user frees them.

Models
------
* :func:`simulate_rolling` ``mode="dynamic"``: the paper's equation I dw/dt = M_drag -
  M_adh integrated in time for every particle; the particle rocks about its contact
  when the drag moment exceeds the adhesion moment, comes back to rest when it falls
  below, and is resuspended once it has rolled over its contact (rotation angle
  a0/R, the centre then lies beyond the pivot). The fluctuation process is advanced
  with its exact transition (stable for any step); the rotation with a semi-implicit
  Euler step, checked against the rolling time. This is the 0/1 model for plain
  simulation.
* ``mode="quasi-static"``: force-balance comparator on the same random numbers: a
  particle is resuspended the first time M_drag(t) > M_adh.
* :func:`rnr_fraction_remaining`: the quasi-static kinetic (Rock'n'Roll) rate of Reeks &
  Hall (2001), as written in Biasi et al. (2001, J. Aerosol Sci. 32, 1175, eq 2): for a
  particle whose resuspension threshold is eta standard deviations above the mean drag,
  p = n exp(-eta^2/2) / Phi(eta), fraction remaining after t: Phi(eta) exp(-p t) with the
  Phi(eta) factor for the particles whose threshold is below the drag at flow onset
  (``onset=True``; ``False`` gives the rate form alone). Smooth in every parameter:
  the differentiable expected fraction remaining used for fitting.
  The dynamic model reduces to it when (i) rolling over the contact takes much less
  time than a fluctuation (t_roll << T) and (ii) exceedances are rare, independent
  events (eta >~ 1.5); tests show the agreement there and the departure outside.
"""

from __future__ import annotations

from .errors import StabilityError  # noqa: F401  (re-exported)
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import erfc

from .checks import validated

__all__ = [
    "Fluid", "DragClosure", "AIR", "mean_drag", "fluctuation_time", "crossing_frequency",
    "threshold_sigma", "rnr_fraction_remaining", "fluctuation_transition",
    "stationary_fluctuation", "rolling_time", "check_rolling_step", "simulate_rolling",
    "RollingResult", "StabilityError", "size_nodes", "expected_fraction_remaining",
]

O_NEILL = 1.7009

_ERFC_FLOOR = -37.0  # erfc(-x / sqrt 2) / 2 is a normal float64 number above this x


def log_ndtr(x):
    """log Phi(x) of the standard normal distribution, as
    :func:`jax.scipy.special.log_ndtr` at about half its cost, to 1e-14 relative in
    float64 below x = 8 (measured against 40-digit arithmetic from x = -60; more accurate
    than jax's near its branch points at -20 and -37) and 2e-13 above, where
    log Phi ~ -Phi(-x) < 1e-15 (the accuracy of erfc there). With the tail probability
    c = erfc(|x|/sqrt 2)/2: log c for x < 0, log1p(-c) for x >= 0, one erfc in all; below
    x = -37, where c is no longer a normal float64 number, the asymptotic series
    -x^2/2 - ln(-x) - ln(2 pi)/2 + ln(1 - 1/x^2 + 3/x^4 - 15/x^6 + 105/x^8)
    (Abramowitz & Stegun 26.2.12; next term 945/x^10 < 3e-13). In float32 c underflows
    near x = -13 and the series is used below -12 (error 945/12^10, 2e-8). Above x = 37
    (float32: 12) the value is log1p(-c(37)), -1e-300 (float32: -2e-33), and the
    derivative 0, for true values closer still to 0. The
    Rock'n'Roll rate evaluates it once per adhesion-table entry and friction velocity,
    which makes it a large share of a resuspension fit's time."""
    x = jnp.asarray(x)
    lo = _ERFC_FLOOR if jnp.result_type(x, float) == jnp.float64 else -12.0
    # selections by where, not clip/min (whose derivative at a tie is 1/2): c stays a
    # normal number in both branches (no 0/0 in the derivative of the unused one)
    xc = jnp.where(x >= lo, jnp.where(x <= -lo, x, -lo), lo)
    neg = xc < 0.0
    c = 0.5 * erfc(jnp.where(neg, -xc, xc) / math.sqrt(2.0))  # no |x|: its derivative at 0 is 0
    direct = jnp.where(neg, jnp.log(c), jnp.log1p(-c))
    xa = jnp.where(x < lo, x, lo)
    q = 1.0 / xa**2
    series = (-0.5 * xa**2 - jnp.log(-xa) - 0.5 * math.log(2.0 * math.pi)
              + jnp.log1p(q * (-1.0 + q * (3.0 + q * (-15.0 + 105.0 * q)))))
    return jnp.where(x >= lo, direct, series)




class Fluid(NamedTuple):
    """density (kg/m^3), kinematic_viscosity (m^2/s)."""

    density: Any = 1.181
    kinematic_viscosity: Any = 1.539e-5


# Air as in the validation configs that accompany the Reeks & Hall digitisation
# (calibration/data/reeks_hall_2001_alumina_10um.csv header).
AIR = Fluid(1.181, 1.539e-5)


class DragClosure(NamedTuple):
    """drag_coefficient: O'Neill's wall factor 1.7009; moment_arm: M_drag / (R F_drag)
    (1.4, Henry's perspective); fluctuation_rms: rms / mean of the drag (0.2); frequency_plus:
    mean up-crossing frequency of the drag in wall units n+ = n nu / u*^2 (0.00658);
    both last values from Reeks & Hall (2001)."""

    drag_coefficient: Any = O_NEILL
    moment_arm: Any = 1.4
    fluctuation_rms: Any = 0.2
    frequency_plus: Any = 0.00658


@validated(radius=("(0, inf)", "m"), u_star=("[0, inf)", "m/s"))
def mean_drag(radius, u_star, fluid: Fluid = AIR, closure: DragClosure = DragClosure()):
    """<F_drag> = c 6 pi rho u*^2 R^2 (N) on a wall-attached sphere in the viscous
    sublayer (O'Neill 1968, c = 1.7009)."""
    return closure.drag_coefficient * 6.0 * jnp.pi * fluid.density * u_star**2 * radius**2


def crossing_frequency(u_star, fluid: Fluid = AIR, closure: DragClosure = DragClosure()):
    """n = n+ u*^2 / nu (1/s): mean up-crossing frequency of the drag fluctuation."""
    return closure.frequency_plus * u_star**2 / fluid.kinematic_viscosity


def fluctuation_time(u_star, fluid: Fluid = AIR, closure: DragClosure = DragClosure()):
    """T = 1 / (2 pi n) (s), so that Rice's frequency of the model equals n."""
    return 1.0 / (2.0 * jnp.pi * crossing_frequency(u_star, fluid, closure))


def threshold_sigma(adhesion_moment, radius, u_star, fluid: Fluid = AIR,
                    closure: DragClosure = DragClosure(), cap=40.0):
    """eta = (F_c / <F_drag> - 1) / eps with F_c = M_adh / (1.4 R) the drag that balances
    the adhesion moment. Written as (1/r - 1)/eps with r = <F_drag>/F_c and capped at
    ``cap`` (Phi(40) = 1 exactly in float64), so u* = 0 gives a finite eta, a fraction
    remaining of exactly 1 and finite (zero) gradients."""
    f_c = adhesion_moment / (closure.moment_arm * radius)
    r = mean_drag(radius, u_star, fluid, closure) / f_c
    inv = 1.0 / jnp.maximum(r, 1.0 / (1.0 + cap * closure.fluctuation_rms))
    return (inv - 1.0) / closure.fluctuation_rms


@validated(adhesion_moment=("[0, inf)", "N m"), radius=("(0, inf)", "m"), u_star=("[0, inf)", "m/s"),
           exposure_time=("[0, inf)", "s"))
def rnr_fraction_remaining(adhesion_moment, radius, u_star, exposure_time,
                           fluid: Fluid = AIR, closure: DragClosure = DragClosure(),
                           onset=True):
    """Fraction of particles (adhesion moment M_adh in N m, radius R in m) remaining after
    ``exposure_time`` s at friction velocity u* (m/s), quasi-static Rock'n'Roll rate
    (module docstring): Phi(eta)^onset exp(-n t exp(-eta^2/2)/Phi(eta)), evaluated in
    log space (log_ndtr) so no underflow turns into NaN."""
    eta = threshold_sigma(adhesion_moment, radius, u_star, fluid, closure)
    log_phi = log_ndtr(eta)
    n = crossing_frequency(u_star, fluid, closure)
    log_f = -n * exposure_time * jnp.exp(-0.5 * eta**2 - log_phi)
    if onset:
        log_f = log_f + log_phi
    return jnp.exp(log_f)


# -- fluctuation process: exact transition ------------------------------------------

def fluctuation_transition(dt, T):
    """Exact one-step transition of the state (xi, eta) over dt: mean matrix
    Phi = e^{-a} [[1, a], [0, 1]] (a = dt/T) and the Cholesky factor L of the step
    covariance Q = 4 int_0^a e^{-2x} [[x^2, x], [x, 1]] dx (Q -> [[1, 1], [1, 2]], the
    stationary covariance, as dt/T -> inf). Stable for any dt."""
    a = dt / T
    e2 = jnp.exp(-2.0 * a)
    i0 = 0.5 * (-jnp.expm1(-2.0 * a))
    i1 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * a))
    i2 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * a + 2.0 * a**2))
    q11, q12, q22 = 4.0 * i2, 4.0 * i1, 4.0 * i0
    l11 = jnp.sqrt(q11)
    l21 = q12 / l11
    l22 = jnp.sqrt(jnp.maximum(q22 - l21**2, 0.0))
    ea = jnp.exp(-a)
    return (ea, ea * a, ea), (l11, l21, l22)


def stationary_fluctuation(key, shape, dtype=None):
    """Draw (xi, eta) from the stationary law, covariance [[1, 1], [1, 2]]."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    z = jax.random.normal(key, (2,) + tuple(shape), dtype)
    return z[0], z[0] + z[1]


@validated(adhesion_moment=("(0, inf)", "N m"), radius=("(0, inf)", "m"), lever_arm=("(0, inf)", "m"),
           particle_density=("(0, inf)", "kg/m^3"))
def rolling_time(adhesion_moment, radius, lever_arm, particle_density):
    """t_roll = sqrt(2 theta_c I / M_adh): the time to roll over the contact
    (theta_c = a0/R) under a net moment equal to the adhesion moment, the natural
    time of the rocking motion."""
    m = particle_density * 4.0 / 3.0 * jnp.pi * radius**3
    inertia = 1.4 * m * radius**2
    return jnp.sqrt(2.0 * (lever_arm / radius) * inertia / adhesion_moment)


def check_rolling_step(dt, T, t_roll, max_fraction=0.2):
    """Host-side: the rotation is resolved only for dt <= max_fraction * min(T, t_roll);
    raises :class:`StabilityError` naming ``dt`` and the limit otherwise."""
    limit = max_fraction * min(float(T), float(t_roll))
    if float(dt) > limit:
        raise StabilityError(
            f"dt = {float(dt):.3e} s exceeds the rolling-model limit {limit:.3e} s "
            f"= {max_fraction} x min(fluctuation time T = {float(T):.3e} s, rolling time "
            f"t_roll = {float(t_roll):.3e} s); reduce dt")


class RollingResult(NamedTuple):
    """Result of :func:`simulate_rolling`.

    Attributes:
        fraction_remaining: fraction of the ensemble still attached at the last
            recording time ``times[-1]``.
        times: recording times (records,), s, evenly spaced, ``times[-1]`` equal to the
            exposure time. The step used is the largest that is at most ``dt`` and
            gives a whole number of steps per record.
        history: fraction remaining at the recording times (records,).
        attached: (N,) bool, the final state of each particle.
    """

    fraction_remaining: Any   # at the end of the exposure
    times: Any                # recording times, s
    history: Any              # fraction remaining at the recording times
    attached: Any             # (N,) bool, final state per particle


def simulate_rolling(key, adhesion_moment, radius, lever_arm, particle_density, u_star,
                     exposure_time, dt, fluid: Fluid = AIR,
                     closure: DragClosure = DragClosure(), mode="dynamic", records=50,
                     check=True):
    """Monte Carlo of the rolling model for an ensemble (arrays of shape (N,)), one
    independent drag history per particle; ``mode`` "dynamic" (Henry's perspective moment balance)
    or "quasi-static" (force balance) on the same random numbers. Streams the
    fraction remaining at ``records`` times instead of storing trajectories."""
    if mode not in ("dynamic", "quasi-static"):
        raise ValueError(f"mode must be 'dynamic' or 'quasi-static', got {mode!r}")
    m_adh = jnp.asarray(adhesion_moment)
    radius = jnp.broadcast_to(jnp.asarray(radius, m_adh.dtype), m_adh.shape)
    a0 = jnp.broadcast_to(jnp.asarray(lever_arm, m_adh.dtype), m_adh.shape)
    T = fluctuation_time(u_star, fluid, closure)
    n_steps = int(math.ceil(float(exposure_time) / float(dt)))
    if check:
        t_roll = float(jnp.min(rolling_time(m_adh, radius, a0, particle_density)))
        check_rolling_step(dt, T, t_roll)
    records = max(1, min(int(records), n_steps))
    # a whole number of steps per record, and the exposure time exactly: the step is
    # shortened (never lengthened, so the stability check above still holds)
    per = -(-n_steps // records)
    dt = float(exposure_time) / (per * records)
    (p11, p12, p22), (l11, l21, l22) = fluctuation_transition(dt, T)
    m = particle_density * 4.0 / 3.0 * jnp.pi * radius**3
    inertia = 1.4 * m * radius**2
    m_drag_mean = closure.moment_arm * radius * mean_drag(radius, u_star, fluid, closure)
    theta_c = a0 / radius
    eps = closure.fluctuation_rms
    k0, key = jax.random.split(key)
    xi, eta = stationary_fluctuation(k0, m_adh.shape, m_adh.dtype)
    zero = jnp.zeros_like(m_adh)

    def step(state, k):
        xi, eta, theta, omega, alive = state
        net = m_drag_mean * (1.0 + eps * xi) - m_adh
        if mode == "dynamic":
            omega = omega + dt * net / inertia
            theta = theta + dt * omega
            rest = theta <= 0.0
            theta = jnp.where(rest, 0.0, theta)
            omega = jnp.where(rest, 0.0, omega)
            alive = alive & (theta < theta_c)
        else:
            alive = alive & (net <= 0.0)
        z = jax.random.normal(k, (2,) + m_adh.shape, m_adh.dtype)
        xi, eta = (p11 * xi + p12 * eta + l11 * z[0],
                   p22 * eta + l21 * z[0] + l22 * z[1])
        return (xi, eta, theta, omega, alive), None

    def block(state, kb):
        state, _ = lax.scan(step, state, jax.random.split(kb, per))
        return state, jnp.mean(state[4].astype(m_adh.dtype))

    @jax.jit
    def run(key, xi, eta):
        state = (xi, eta, zero, zero, jnp.ones(m_adh.shape, bool))
        state, hist = lax.scan(block, state, jax.random.split(key, records))
        return state[4], hist

    attached, hist = run(key, xi, eta)
    times = dt * per * (1 + jnp.arange(records))
    return RollingResult(hist[-1], times, hist, attached)


# -- expected fraction remaining over particle sizes and surface realisations -------

def size_nodes(n):
    """Gauss-Hermite (probabilists') nodes and weights for E over z ~ N(0, 1)."""
    import numpy as np

    if n <= 1:
        return np.zeros(1), np.ones(1)
    x, w = np.polynomial.hermite_e.hermegauss(n)
    return x, w / w.sum()


def expected_fraction_remaining(u_star, diameter, diameter_spread, adh, asp, draws, k_lo,
                                exposure_time, fluid: Fluid = AIR,
                                closure: DragClosure = DragClosure(), law="hamaker",
                                cutoff=None, n_sizes=1, onset=True):
    """Differentiable expected fraction remaining (array over ``u_star``) for log-normal
    particle diameters (median ``diameter`` m, ``diameter_spread`` = sigma of ln d,
    Gauss-Hermite over ``n_sizes`` nodes) on single-scale rough surfaces
    (:func:`foulingjax.adhesion.expected_adhesion`, exact count marginalisation, fixed
    draws), each particle with the quasi-static Rock'n'Roll survival.
    ``asp=None``: smooth surface (JKR lever arm, ``law`` pull-off force).
    Returns (fraction (n_u,), poisson_mass_min)."""
    from .adhesion import (DEFAULT_CUTOFF, expected_adhesion, smooth_adhesion_force,
                           smooth_lever_arm)

    cutoff = DEFAULT_CUTOFF if cutoff is None else cutoff
    u_star = jnp.asarray(u_star)
    z, w = size_nodes(n_sizes if float(diameter_spread) > 0 else 1)
    total = jnp.zeros(u_star.shape, jnp.result_type(u_star, float))
    mass = jnp.ones((), total.dtype)
    for zj, wj in zip(z, w):
        R = 0.5 * diameter * jnp.exp(diameter_spread * zj)
        pj = adh._replace(radius=R)

        def f(F, a0, R=R):
            return rnr_fraction_remaining(F * a0, R, u_star, exposure_time, fluid, closure,
                                          onset)

        if asp is None:
            val = f(smooth_adhesion_force(pj, law), smooth_lever_arm(pj))
            mj = jnp.ones((), total.dtype)
        else:
            val, mj = expected_adhesion(f, pj, asp, draws, k_lo, cutoff, law)
        total = total + wj * val
        mass = jnp.minimum(mass, mj)
    return total, mass
