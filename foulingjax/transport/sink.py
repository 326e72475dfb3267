"""Perfect-sink deposition by Brownian dynamics: the transport-limited references that
the energy-balance deposition observables are normalised by.

Both simulators follow point-particle centres with the overdamped Brownian-dynamics step
of Henry's perspective (backup slides: dX = U_fluid dt + F/gamma dt + sqrt(2 D) dW, here with no
interaction force: every particle that touches the wall deposits). The wall is an
absorbing boundary; a particle is also absorbed, with the Brownian-bridge probability
exp(-g0 g1 / (D dt)) (g0, g1 the gaps before and after the step, locally planar wall),
when it crossed the wall and came back within the step. Without that correction an
absorbing boundary is only half an order accurate in dt; with it the flux converges at
first order, so a modest step resolves a diffusion layer of thickness delta with
sqrt(2 D dt) of a few per cent of delta.

* :func:`shear_sink_bd`: the lower wall of a parallel-plate flow chamber, linear shear
  u = G y (the near-wall limit of plane Poiseuille flow), particles entering at x = 0
  with a uniform concentration; compare with the Leveque (Smoluchowski-Levich) flux
  j0(x) = D c0 / (Gamma(4/3) (9 D x / G)^{1/3}) (:func:`foulingjax.scenes.deposition.leveque_flux`).
* :func:`happel_sink_bd`: a collector grain in the Happel sphere-in-cell flow
  (:func:`foulingjax.transport.flows.happel_cell`), with interception (absorbed at
  r = a_c + a_p) and sedimentation along the flow; gives the single-collector efficiency
  eta_0 = (capture rate) / (pi a_c^2 U c0). Its diffusion-limited asymptote is the
  Levich-Happel result eta_D = 4.04 A_s^{1/3} Pe^{-2/3} (Pfeffer & Happel 1964), the
  Tufenkji-Elimelech correlation (:func:`foulingjax.deposition.tufenkji_elimelech_eta0`)
  adds hydrodynamic retardation and van der Waals attraction, which the default
  simulator leaves out (model no more than the comparison needs: the perfect-sink
  reference of the attachment efficiency); ``hydrodynamics=True, hamaker=A`` adds both
  (:mod:`foulingjax.transport.hydro`, :func:`hydro_bd_stepper`), which is the
  like-for-like comparison with the correlation (``foulingjax bench happel
  --hydrodynamics``).

Partially absorbing wall: the energy balance coupled to the trajectories
-------------------------------------------------------------------------
With ``kappa`` (a surface reaction rate, m/s) or ``barriers_kT`` (a pool of barrier
heights of local surface realisations) the wall of :func:`shear_sink_bd` is a Robin
boundary D dc/dy = kappa c: a particle whose step ends below the wall has *reached the
interaction zone*; it deposits with probability P = kappa sqrt(pi dt / D) (Erban and
Chapman 2007, Phys. Biol. 4, 16: the probability, at each arrival of a Gaussian-step BD,
that reproduces the Robin constant kappa to leading order in dt; P must stay well below 1:
refused above 0.3) and is otherwise reflected back into the flow. The energy balance of
Henry's perspective gives kappa: the one-way thermal flux of Brownian particles through a plane per
unit concentration is v_th = sqrt(kT / (2 pi m)) (flux-weighted Maxwellian), of which
the fraction exp(-E_b/kT) carries enough wall-normal kinetic energy to cross the barrier
(:func:`foulingjax.deposition.attachment_probability`), so kappa = exp(-E_b/kT) v_th
(:func:`energy_balance_kappa`). With ``barriers_kT`` every arrival draws its own local
barrier from the pool (the 0/1 event against the local realisation), and the flux equals
the one with kappa = mean over the pool (the expected-probability form), as the tests
check. Range: P small (dt resolves the reaction, kappa sqrt(pi dt / D) << 1) and the
barrier thin against the diffusion layer (the interaction zone is the wall plane here).

Model range: by default point particles in the undisturbed flow (no hydrodynamic wall
correction of mobility or velocity), no colloidal force; with ``hydrodynamics`` /
``hamaker`` (Happel cell) the finite particle near the grain, with the step resolving
a_p / 4. The Peclet number must make the diffusion layer thin against the domain (both
functions check and raise otherwise).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ..constants import BOLTZMANN, ROOM_TEMPERATURE
from .flows import happel_cell

__all__ = ["SinkResult", "shear_sink_bd", "leveque_mean_flux", "happel_sink_bd", "levich_happel_eta",
           "hydro_bd_stepper",
           "energy_balance_kappa", "robin_reaction_probability", "half_line_robin_uptake", "half_line_robin_bd"]


class SinkResult(NamedTuple):
    """Result of :func:`shear_sink_bd` and :func:`happel_sink_bd`.

    Attributes:
        captured: bool per particle (n,), deposited on the wall or the grain.
        position: per particle, the x at capture (shear, m) or the polar angle at capture
            (Happel, rad, measured from +z, the flow direction); 0 where not captured.
        in_flight: particles neither captured nor gone after the last step (counted as not captured).
        fraction: captured / injected.
        fraction_se: binomial standard error of ``fraction``.
        steps: steps taken (a whole number of chunks).
        value: shear: mean flux / c0 over 0 < x < L (m/s); Happel: the single-collector efficiency eta_0.
        value_se: standard error of ``value``.
    """

    captured: np.ndarray      # bool per particle
    position: np.ndarray      # x at capture (shear) or polar angle at capture (Happel)
    in_flight: int            # particles neither captured nor gone after the last step
    fraction: float           # captured / injected
    fraction_se: float        # binomial standard error of ``fraction``
    steps: int
    value: float              # shear: mean flux / c0 over 0 < x < L (m/s); Happel: eta_0
    value_se: float           # its standard error


def leveque_mean_flux(diffusivity, c0, shear_rate, length):
    """Leveque flux averaged over 0 < x < L: (3/2) j0(L)."""
    return 1.5 * diffusivity * c0 / (math.gamma(4.0 / 3.0) * (9.0 * diffusivity * length / shear_rate) ** (1.0 / 3.0))


def _check_positive(**kw):
    for k, v in kw.items():
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{k} must be > 0; got {v}")


def _run_chunks(run_chunk, state, key, chunk, max_steps, alive_of):
    """Advance compiled chunks of ``chunk`` steps until no particle is alive (checked on
    the host between chunks) or ``max_steps``; returns (state, steps taken)."""
    steps = 0
    while steps < max_steps:
        key, kc = jax.random.split(key)
        state = run_chunk(state, kc)
        steps += chunk
        if not bool(jnp.any(alive_of(state))):
            break
    return state, steps


def _bridge_absorbed(g0, g1, d, dt, u):
    """Absorbed during the step: ended at or below the wall, or crossed and came back
    (probability exp(-g0 g1 / (D dt)) for a Brownian bridge above a plane)."""
    p = jnp.exp(-jnp.maximum(g0, 0.0) * jnp.maximum(g1, 0.0) / (d * dt))
    return (g1 <= 0.0) | (u < p)


def energy_balance_kappa(barrier_kT, mass, temperature=ROOM_TEMPERATURE):
    """Surface reaction rate (m/s) of the energy balance: exp(-E_b/kT) sqrt(kT / (2 pi m))
    (module docstring)."""
    from ..deposition import attachment_probability

    return attachment_probability(jnp.asarray(barrier_kT)) * jnp.sqrt(BOLTZMANN * temperature / (2.0 * jnp.pi * mass))


def robin_reaction_probability(kappa, diffusivity, dt):
    """P = kappa sqrt(pi dt / D): the deposition probability of an arrival below the wall
    for the Robin constant kappa (Erban and Chapman 2007)."""
    return kappa * jnp.sqrt(jnp.pi * dt / diffusivity)


def half_line_robin_uptake(kappa, diffusivity, t, c0=1.0):
    """Amount taken up per unit area by a Robin wall (D c_y = kappa c at y = 0) from a
    half-line at uniform c0, by time t: c0 (D / kappa) [exp(b^2) erfc(b) - 1 + 2 b /
    sqrt(pi)], b = kappa sqrt(t / D) (Laplace transform of the diffusion equation;
    -> 2 c0 sqrt(D t / pi) as kappa -> inf, c0 kappa t as kappa -> 0). exp(b^2) erfc(b)
    is evaluated as erfcx."""
    from scipy.special import erfcx

    b = kappa * math.sqrt(t / diffusivity)
    return c0 * (diffusivity / kappa) * (float(erfcx(b)) - 1.0 + 2.0 * b / math.sqrt(math.pi))


def _reaction_setup(kappa, barriers_kT, mass, temperature, diffusivity, dt):
    """(pool of per-arrival deposition probabilities or None) for the Robin wall."""
    if kappa is not None and barriers_kT is not None:
        raise ValueError("give kappa or barriers_kT, not both")
    if kappa is None and barriers_kT is None:
        return None
    if barriers_kT is not None:
        if mass is None or not mass > 0:
            raise ValueError(f"barriers_kT needs the particle mass (kg, > 0); got {mass!r}")
        b = np.asarray(barriers_kT, float).ravel()
        if b.size == 0 or not np.all(np.isfinite(b)):
            raise ValueError("barriers_kT must be a non-empty array of finite barrier heights (kT)")
        kap = np.asarray(energy_balance_kappa(b, mass, temperature))
    else:
        kap = np.atleast_1d(np.asarray(kappa, float))
        if not (kap.size == 1 and np.isfinite(kap[0]) and kap[0] >= 0):
            raise ValueError(f"kappa must be a rate >= 0 (m/s); got {kappa!r}")
    p = np.asarray(robin_reaction_probability(kap, diffusivity, dt))
    if p.max() > 0.3:
        dt_max = 0.09 / (np.pi * kap.max() ** 2 / diffusivity)
        raise ValueError(f"dt too large for the reaction: kappa sqrt(pi dt / D) = {p.max():.3g} > 0.3 "
                         f"(kappa = {kap.max():.3g} m/s); use dt <= {dt_max:.3g} s, or the perfect sink "
                         "(no kappa) if the wall reacts at transport-limited rate")
    return jnp.asarray(p)


def _robin_wall(y1, key, preact):
    """Robin wall at y = 0: an arrival (step ending at y1 <= 0) deposits with the
    probability of one local realisation drawn from the pool ``preact``, otherwise it
    is reflected (y1 -> -y1). Returns (deposited, y1 after reflection)."""
    ka, kb = jax.random.split(key)
    pick = jax.random.randint(ka, y1.shape, 0, preact.shape[0])
    react = (y1 <= 0.0) & (jax.random.uniform(kb, y1.shape, y1.dtype) < preact[pick])
    return react, jnp.abs(y1)


def half_line_robin_bd(key, n, diffusivity, t, dt, kappa=None, barriers_kT=None, mass=None,
                       temperature=ROOM_TEMPERATURE, extent=8.0):
    """Uptake per unit area (c0 = 1) by time t of the Robin wall of :func:`shear_sink_bd`
    from a half-line, no flow: n particles uniform on 0 < y < extent sqrt(D t) (the
    concentration beyond is untouched to e^-16), the same wall rule. Returns (uptake,
    standard error), to compare with :func:`half_line_robin_uptake`."""
    _check_positive(diffusivity=diffusivity, t=t, dt=dt)
    preact = _reaction_setup(kappa, barriers_kT, mass, temperature, diffusivity, dt)
    if preact is None:
        raise ValueError("half_line_robin_bd needs kappa or barriers_kT")
    Y = extent * math.sqrt(diffusivity * t)
    s = math.sqrt(2.0 * diffusivity * dt)
    n_steps = int(round(t / dt))
    k0, key = jax.random.split(key)
    y0 = Y * jax.random.uniform(k0, (n,))

    @jax.jit
    def run(y0, key):
        def step(st, k):
            y, alive = st
            k1, k2 = jax.random.split(k)
            y1 = y + s * jax.random.normal(k1, y.shape, y.dtype)
            react, y1 = _robin_wall(y1, k2, preact)
            react = react & alive
            return (jnp.where(alive & ~react, y1, y), alive & ~react), None

        return lax.scan(step, (y0, jnp.ones(y0.shape, bool)), jax.random.split(key, n_steps))[0]

    _, alive = run(y0, key)
    f = 1.0 - float(jnp.mean(alive))
    return f * Y, math.sqrt(max(f * (1 - f), 1e-300) / n) * Y


def shear_sink_bd(key, n, diffusivity, shear_rate, length, dt=None, height=None, max_steps=20000,
                  chunk=500, axial_diffusion=False, kappa=None, barriers_kT=None, mass=None,
                  temperature=ROOM_TEMPERATURE):
    """Perfect-sink deposition on a wall (y = 0) in the linear shear u = G y, over
    0 < x < L. Particles enter at x = 0 flux-weighted (uniform concentration: density in
    y proportional to G y) on 0 < y < Y, with Y = ``height`` (default 2.5 delta,
    delta = (9 D L / G)^{1/3} the Leveque layer thickness at L; the concentration at
    2.5 delta differs from c0 by less than 1e-6 there, and y = Y reflects). Default step:
    sqrt(2 D dt) = 0.03 delta. ``axial_diffusion``: include diffusion along x (Leveque
    neglects it; it matters at low Peclet number).

    The mean flux over the wall is j = fraction * c0 G Y^2 / (2 L) per unit width
    (returned as ``value`` = j / c0), to compare with :func:`leveque_mean_flux`; ``position`` holds the capture x (the
    local flux profile j(x) ~ x^{-1/3}).

    ``kappa`` (m/s) or ``barriers_kT`` + ``mass`` (kg): a partially absorbing wall
    (module docstring: energy balance per arrival, otherwise reflected to the flow)."""
    _check_positive(diffusivity=diffusivity, shear_rate=shear_rate, length=length)
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n must be an integer >= 1; got {n!r}")
    delta = (9.0 * diffusivity * length / shear_rate) ** (1.0 / 3.0)
    Y = 2.5 * delta if height is None else float(height)
    if Y < 2.0 * delta:
        raise ValueError(f"height must be >= 2 Leveque layer thicknesses ({2 * delta:.3g} m) "
                         f"for a semi-infinite comparison; got {Y}")
    dt = (0.03 * delta) ** 2 / (2.0 * diffusivity) if dt is None else float(dt)
    _check_positive(dt=dt)
    if math.sqrt(2.0 * diffusivity * dt) > 0.2 * delta:
        raise ValueError(f"dt must resolve the diffusion layer: sqrt(2 D dt) <= 0.2 delta, i.e. dt <= "
                         f"{(0.2 * delta) ** 2 / (2 * diffusivity):.3g} s; got {dt}")
    preact = _reaction_setup(kappa, barriers_kT, mass, temperature, diffusivity, dt)
    k0, key = jax.random.split(key)
    y0 = Y * jnp.sqrt(jax.random.uniform(k0, (n,)))
    x0 = jnp.zeros((n,))
    s = math.sqrt(2.0 * diffusivity * dt)
    G, D, L = shear_rate, diffusivity, length

    @jax.jit
    def run_chunk(state, key):
        def step(st, k):
            x, y, alive, cap, xc = st
            k1, k2, k3 = jax.random.split(k, 3)
            dy = s * jax.random.normal(k1, y.shape, y.dtype)
            y1 = y + dy
            dx = G * 0.5 * (y + jnp.maximum(y1, 0.0)) * dt
            if axial_diffusion:
                dx = dx + s * jax.random.normal(k3, y.shape, y.dtype)
            x1 = x + dx
            if preact is None:
                absorbed = alive & _bridge_absorbed(y, y1, D, dt, jax.random.uniform(k2, y.shape, y.dtype))
            else:
                react, y1 = _robin_wall(y1, k2, preact)
                absorbed = alive & react
            absorbed = absorbed & (x1 < L) & (x1 > 0.0)
            y1 = jnp.where(y1 > Y, 2.0 * Y - y1, y1)
            gone = alive & ~absorbed & ((x1 >= L) | (x1 <= 0.0))
            cap = cap | absorbed
            xc = jnp.where(absorbed, 0.5 * (x + x1), xc)
            alive = alive & ~absorbed & ~gone
            return (jnp.where(alive, x1, x), jnp.where(alive, y1, y), alive, cap, xc), None

        return lax.scan(step, state, jax.random.split(key, chunk))[0]

    state = (x0, y0, jnp.ones((n,), bool), jnp.zeros((n,), bool), jnp.zeros((n,)))
    state, steps = _run_chunks(run_chunk, state, key, chunk, max_steps, lambda st: st[2])
    x, y, alive, cap, xc = (np.asarray(a) for a in state)
    f = float(cap.mean())
    se = math.sqrt(max(f * (1 - f), 1e-300) / n)
    scale = G * Y**2 / (2.0 * L)
    return SinkResult(cap, xc, int(alive.sum()), f, se, steps, f * scale, se * scale)


def levich_happel_eta(particle_radius, collector_radius, porosity, approach_velocity, temperature=ROOM_TEMPERATURE,
                      viscosity=8.9e-4):
    """Diffusion-limited single-collector efficiency in the Happel cell, boundary-layer
    asymptote (Pe -> infinity): eta_D = 4.04 A_s^{1/3} Pe^{-2/3}, Pe = U d_c / D."""
    from ..deposition import happel_parameter

    D = BOLTZMANN * temperature / (6.0 * math.pi * viscosity * particle_radius)
    pe = approach_velocity * 2.0 * collector_radius / D
    return 4.04 * float(happel_parameter(porosity)) ** (1.0 / 3.0) * pe ** (-2.0 / 3.0)


def happel_sink_bd(key, n, particle_radius, collector_radius, porosity, approach_velocity,
                   temperature=ROOM_TEMPERATURE, viscosity=8.9e-4, particle_density=None, fluid_density=998.0,
                   gravity=9.80665, interception=True, dt=None, window=None, window_scale=1.0, max_steps=200000,
                   chunk=1000, kappa=None, barriers_kT=None, mass=None, hydrodynamics=False, hamaker=None,
                   capture_gap=1e-9, adaptive_step=True):
    """Single-collector efficiency of a grain in the Happel cell by Brownian dynamics
    (module docstring). The flow is along +z and so is gravity (a downward-flow column),
    settling velocity v_s = 2 a_p^2 (rho_p - rho_f) g / (9 mu) (none if
    ``particle_density`` is None). Absorbed at r = a_c + a_p (``interception``) or
    r = a_c; leaves at r = b = a_c (1 - f)^{-1/3}.

    Variance reduction: flux-weighted injection on the upstream cell surface is uniform
    in the Stokes stream function psi, so particles are injected only on the streamlines
    psi < psi_w that pass within ``window`` of the collector surface at the equator
    (default: a_p + 12 diffusion-layer thicknesses a_c (A_s Pe)^{-1/3} + the settling
    displacement over a transit); particles outside carry a negligible capture
    probability (``window_scale`` = 2 leaves eta unchanged: ``foulingjax bench happel`` checks it). Then
    eta_0 = fraction * 2 psi_w / (a_c^2 U), returned as ``value``.

    ``kappa`` (m/s) or ``barriers_kT`` + ``mass`` (kg): the grain's surface is the Robin
    wall of the energy balance (module docstring); value / (perfect-sink value) is then
    the attachment efficiency alpha of the cell.

    ``hydrodynamics=True``: hydrodynamic retardation near the grain
    (:mod:`foulingjax.transport.hydro`, locally planar wall, gap h = r - a_c - a_p):
    normal and tangential flow velocities f1 f2 v_n and f3 v_t, settling and colloidal
    forces through the mobilities f1 (normal) and f4 (tangential), diffusivity
    D0 [f1 n n + f4 (I - n n)] with its Ito drift D0 (f1' + 2 (f1 - f4) / r) n.
    ``hamaker`` (J): retarded sphere-plate van der Waals attraction (Gregory 1981, Henry's perspective
    form, lambda = 100 nm) as a normal force. With either, the sink sits at the gap
    ``capture_gap`` (default 1 nm, the primary-minimum region; with retardation and
    without attraction a particle never reaches contact, the mobility vanishing there).
    This is the physics of the Tufenkji-Elimelech numerical solution; the step must
    resolve the retardation layer: sqrt(2 D0 dt) <= a_p / 4 (checked)."""
    from .flows import happel_coefficients

    _check_positive(particle_radius=particle_radius, collector_radius=collector_radius,
                    approach_velocity=approach_velocity, temperature=temperature, viscosity=viscosity)
    if not 0.0 < porosity < 1.0:
        raise ValueError(f"porosity must be in (0, 1); got {porosity}")
    ap, ac, U = float(particle_radius), float(collector_radius), float(approach_velocity)
    D = BOLTZMANN * temperature / (6.0 * math.pi * viscosity * ap)
    b = ac * (1.0 - porosity) ** (-1.0 / 3.0)
    pe = U * 2.0 * ac / D
    from ..deposition import happel_parameter

    delta = ac * (float(happel_parameter(porosity)) * pe) ** (-1.0 / 3.0)  # Levich layer thickness scale
    vs = 0.0 if particle_density is None else 2.0 * ap**2 * (particle_density - fluid_density) * gravity / (9.0 * viscosity)
    hyd_on = bool(hydrodynamics) or hamaker is not None
    if hamaker is not None and not float(hamaker) > 0:
        raise ValueError(f"hamaker must be a positive Hamaker constant in J; got {hamaker}")
    if hyd_on and not interception:
        raise ValueError("hydrodynamics / hamaker need interception=True (the gap is r - a_c - a_p)")
    if hyd_on and not 0.0 < float(capture_gap) < 0.1 * ap:
        raise ValueError(f"capture_gap must be in (0, a_p/10) = (0, {0.1 * ap:.3g}) m; got {capture_gap}")
    if hyd_on and (kappa is not None or barriers_kT is not None):
        raise ValueError("the Robin energy-balance wall and hydrodynamics/hamaker are not combined")
    r_abs = ac + (ap if interception else 0.0) + (float(capture_gap) if hyd_on else 0.0)
    if window is None:
        window = window_scale * ((ap if interception else 0.0) + 12.0 * delta + 2.0 * abs(vs) * b / U)
    window = min(float(window), b - ac)
    k1, k2, k3, k4 = happel_coefficients(porosity)

    def psi_at(s):  # psi / (U a^2 / 2) at the equator, s = r / a_c
        return k1 / s + k2 * s + k3 * s**2 + k4 * s**4

    psi_b = 0.5 * U * b**2
    psi_w = min(0.5 * U * ac**2 * psi_at(1.0 + window / ac), psi_b)
    if not 0.0 < psi_w <= psi_b:
        raise ValueError(f"window {window} m gives no streamlines inside the cell")
    dt = (0.03 * delta) ** 2 / (2.0 * D) if dt is None else float(dt)
    _check_positive(dt=dt)
    if hyd_on and not adaptive_step and math.sqrt(2.0 * D * dt) > 0.25 * ap:
        raise ValueError(f"hydrodynamics/hamaker: dt must resolve the retardation layer, sqrt(2 D0 dt) <= a_p/4, "
                         f"i.e. dt <= {(0.25 * ap) ** 2 / (2 * D):.3g} s; got {dt}")
    if math.sqrt(2.0 * D * dt) > 0.2 * delta:
        raise ValueError(f"dt must resolve the diffusion layer: sqrt(2 D dt) <= 0.2 a_c (A_s Pe)^(-1/3), i.e. dt <= "
                         f"{(0.2 * delta) ** 2 / (2 * D):.3g} s; got {dt}")
    preact = _reaction_setup(kappa, barriers_kT, mass, temperature, D, dt)
    # injection: psi uniform in (0, psi_w) on the upstream cell surface (z < 0)
    ka, kb, key = jax.random.split(key, 3)
    sin2 = (psi_w / psi_b) * jax.random.uniform(ka, (n,))
    sin_t = jnp.sqrt(sin2)
    cos_t = -jnp.sqrt(1.0 - sin2)
    ph = 2.0 * math.pi * jax.random.uniform(kb, (n,))
    x0 = b * jnp.stack([sin_t * jnp.cos(ph), sin_t * jnp.sin(ph), cos_t], axis=-1) * (1.0 - 1e-9)
    vel = happel_cell(U, ac, porosity)
    s = math.sqrt(2.0 * D * dt)
    drift = jnp.asarray([[0.0, 0.0, vs]])  # (1, 3): explicit broadcasting
    if hyd_on:
        return _happel_hydro_run(key, x0, n, vel, drift, D, dt, ap, ac, b, r_abs, psi_w, U,
                                 bool(hydrodynamics), hamaker, float(capture_gap), temperature, viscosity,
                                 chunk, max_steps, 0.25 * ap if adaptive_step else None)

    @jax.jit
    def run_chunk(state, key):
        def step(st, k):
            x, alive, cap, th = st
            ka, kb = jax.random.split(k)
            u0 = vel(x) + drift
            xp = x + u0 * dt                                     # Heun predictor for the advection
            u1 = vel(xp) + drift
            x1 = x + 0.5 * (u0 + u1) * dt + s * jax.random.normal(ka, x.shape, x.dtype)
            r0 = jnp.sqrt(jnp.sum(x**2, -1))
            r1 = jnp.sqrt(jnp.sum(x1**2, -1))
            if preact is None:
                absorbed = alive & _bridge_absorbed(r0 - r_abs, r1 - r_abs, D, dt,
                                                    jax.random.uniform(kb, r0.shape, x.dtype))
            else:  # Robin wall on the sphere r = r_abs, reflected radially (locally planar)
                react, g1 = _robin_wall(r1 - r_abs, kb, preact)
                absorbed = alive & react
                x1 = x1 * ((r_abs + g1) / r1)[:, None]
                r1 = r_abs + g1
            return _cell_update(x, x1, r0, r1, absorbed, alive, cap, th, b), None

        return lax.scan(step, state, jax.random.split(key, chunk))[0]

    return _happel_result(run_chunk, x0, n, key, chunk, max_steps, psi_w, ac, U)


def _cell_update(x, x1, r0, r1, absorbed, alive, cap, th, b):
    """Happel-cell bookkeeping after a step: the upstream cell surface (z < 0, inflow)
    reflects (the neighbouring cells hold the same concentration, c = c0 there in the
    Happel model, so a particle that diffuses out is replaced by one diffusing in);
    downstream (z > 0) a particle leaves. Records captures and their polar angle."""
    refl = (r1 >= b) & (x1[..., 2] < 0.0)
    x1 = jnp.where(refl[:, None], x1 * ((2.0 * b - r1) / r1)[:, None], x1)
    gone = alive & ~absorbed & (r1 >= b) & ~refl
    cap = cap | absorbed
    th = jnp.where(absorbed, jnp.arccos(jnp.clip(x[..., 2] / r0, -1.0, 1.0)), th)
    alive = alive & ~absorbed & ~gone
    return jnp.where(alive[:, None], x1, x), alive, cap, th


def _happel_result(run_chunk, x0, n, key, chunk, max_steps, psi_w, ac, U):
    state = (x0, jnp.ones((n,), bool), jnp.zeros((n,), bool), jnp.zeros((n,)))
    state, steps = _run_chunks(run_chunk, state, key, chunk, max_steps, lambda st: st[1])
    x, alive, cap, th = (np.asarray(a) for a in state)
    f = float(cap.mean())
    se = math.sqrt(max(f * (1 - f), 1e-300) / n)
    scale = 2.0 * psi_w / (ac**2 * U)
    return SinkResult(cap, th, int(alive.sum()), f, se, steps, f * scale, se * scale)


def hydro_bd_stepper(velocity_field, settling, diffusivity, dt, particle_radius, collector_radius,
                     hydrodynamics=True, hamaker=None, gap_floor=1e-9, viscosity=8.9e-4, near_step=None):
    """One overdamped step x -> x1 of particles near a spherical collector (centre at the
    origin, radius ``collector_radius``) with hydrodynamic retardation
    (:mod:`foulingjax.transport.hydro`) and/or retarded van der Waals attraction.

    velocity_field(x) -> fluid velocity (n, 3); settling: (1, 3) settling velocity vector
    (F_g / 6 pi mu a); diffusivity: D0 (m^2/s). The gap h = r - a_c - a_p enters the
    correction functions clipped at ``gap_floor``. Drift (Heun-averaged): f1 f2 v_n n +
    f3 v_t + f1 (g_n + F_vdW / 6 pi mu a) n + f4 g_t + D0 (f1' + 2 (f1 - f4) / r) n, the
    last term the Ito drift div D of D = D0 [f1 n n + f4 (I - n n)]; noise sqrt(2 dt D)
    xi, evaluated at the start of the step. Returns step(x, key) -> (x1, f1 at x, dt used).

    ``near_step`` (m): per-particle steps. Each particle's step length sqrt(2 D0 dt_i) is
    clip(h / 4, near_step, sqrt(2 D0 dt)): a quarter of its distance to the wall, at least
    ``near_step`` (a_p / 4 resolves the retardation functions, which vary on the scale a_p
    there) and at most the far-field step. Particles then advance by different times per
    iteration, which is harmless for fates (capture or escape) of independent particles,
    and costs the fine step only near the wall."""
    from ..interactions.vdw import vdw_gregory_sphere_plate
    from .hydro import uhf

    ap, ac, D = float(particle_radius), float(collector_radius), float(diffusivity)
    gamma = 6.0 * math.pi * viscosity * ap
    s = math.sqrt(2.0 * D * dt)
    h_min = float(gap_floor)
    fvdw = (None if hamaker is None else
            jax.vmap(jax.grad(lambda h: -vdw_gregory_sphere_plate(h, ap, hamaker))))  # along +n (< 0)

    def fns(h):
        H = jnp.maximum(h, h_min) / ap
        if not hydrodynamics:
            one = jnp.ones_like(H)
            return one, one, one, one, jnp.zeros_like(H)
        df1 = jax.vmap(jax.grad(lambda q: uhf("f1", q)))(H) / ap   # d f1 / d h
        return uhf("f1", H), uhf("f2", H), uhf("f3", H), uhf("f4", H), df1

    def velocity(x):
        r = jnp.sqrt(jnp.sum(x**2, -1))
        nrm = x / r[:, None]
        h = r - ac - ap
        f1, f2, f3, f4, df1 = fns(h)
        v = velocity_field(x)
        vn = jnp.sum(v * nrm, -1)
        vt = v - vn[:, None] * nrm
        gn = jnp.sum(settling * nrm, -1)
        gt = settling - gn[:, None] * nrm
        un = f1 * f2 * vn + f1 * gn + D * (df1 + 2.0 * (f1 - f4) / r)
        if fvdw is not None:
            un = un + f1 * fvdw(jnp.maximum(h, h_min)) / gamma
        return un[:, None] * nrm + f3[:, None] * vt + f4[:, None] * gt, f1, f4, nrm

    def step(x, key):
        u0, f1, f4, nrm = velocity(x)
        if near_step is None:
            dti, si = dt, s
        else:  # per-particle step: length clip(h / 4, near_step, s) (see docstring)
            h = jnp.sqrt(jnp.sum(x**2, -1)) - ac - ap
            si = jnp.clip(0.25 * h, near_step, s)
            dti = si**2 / (2.0 * D)
            dti, si = dti[:, None], si[:, None]
        u1 = velocity(x + u0 * dti)[0]
        xi = jax.random.normal(key, x.shape, x.dtype)
        xin = jnp.sum(xi * nrm, -1)
        noise = si * (jnp.sqrt(f4)[:, None] * xi + ((jnp.sqrt(f1) - jnp.sqrt(f4)) * xin)[:, None] * nrm)
        dto = dti if near_step is None else dti[:, 0]
        return x + 0.5 * (u0 + u1) * dti + noise, f1, dto

    return step


def _happel_hydro_run(key, x0, n, vel, drift, D, dt, ap, ac, b, r_abs, psi_w, U, hydrodynamics, hamaker,
                      capture_gap, temperature, viscosity, chunk, max_steps, near_step):
    """The Happel-cell BD of :func:`happel_sink_bd` with hydrodynamic retardation and/or
    van der Waals attraction (same injection, outflow and reflection rules)."""
    stepper = hydro_bd_stepper(vel, drift, D, dt, ap, ac, hydrodynamics, hamaker, capture_gap, viscosity,
                               near_step=near_step)

    @jax.jit
    def run_chunk(state, key):
        def step(st, k):
            x, alive, cap, th = st
            ka, kb = jax.random.split(k)
            x1, f1, dti = stepper(x, ka)
            r0 = jnp.sqrt(jnp.sum(x**2, -1))
            r1 = jnp.sqrt(jnp.sum(x1**2, -1))
            # absorbed at the sink gap, or crossed it within the step (bridge with D_nn at
            # x), or the step's segment passes through the sink sphere: the van der Waals
            # drift near contact is stiff (~1/h), and a step that jumps through the grain
            # ends outside it (the steps shorter than the gap resolve the attraction; those
            # that jump reach the primary minimum either way: no barrier, a deep well)
            dx = x1 - x
            t = jnp.clip(-jnp.sum(x * dx, -1) / jnp.maximum(jnp.sum(dx * dx, -1), 1e-300), 0.0, 1.0)
            r_seg = jnp.sqrt(jnp.sum((x + t[:, None] * dx) ** 2, -1))
            absorbed = alive & (_bridge_absorbed(r0 - r_abs, r1 - r_abs, D * f1, dti,
                                                 jax.random.uniform(kb, r0.shape, x.dtype))
                                | (r_seg <= r_abs))
            return _cell_update(x, x1, r0, r1, absorbed, alive, cap, th, b), None

        return lax.scan(step, state, jax.random.split(key, chunk))[0]

    return _happel_result(run_chunk, x0, n, key, chunk, max_steps, psi_w, ac, U)
