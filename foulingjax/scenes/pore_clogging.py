"""Pore clogging by interacting colloids (``foulingjax run pore-clogging``), Agbangla et al. (2014).

Model level: overdamped (drag-dominated) DEM of colloids on jax-md neighbour lists
(:func:`foulingjax.dem.overdamped`), two-way coupled to the mesh-scale Darcy fluid
(:mod:`foulingjax.dem.darcy`); irreversible adhesion on contact. What Agbangla et al. (2014) resolves
with the force-coupling method (Stokes flow with multipole forcing, hydrodynamic
interactions between particles) is replaced by: particles move with the local
interstitial Darcy velocity plus their DLVO forces divided by the Stokes drag
6 pi mu a; the flow sees the deposit through its solid fraction (Kozeny-Carman cells in
series with the open path) and the suspended particles through the reaction of their
drag (``momentum_coupling``, :func:`foulingjax.dem.darcy.suspension_flow`: a jammed
cluster held by repulsion resists the flow, particles carried by it do not), so k/k0
includes the suspension, as the paper's FCM permeability does. Pair hydrodynamic
interactions beyond that mean-field drag, and lubrication, are not modelled: "model no
more than a scene needs" -- here, the capture kinetics and the permeability loss, not
the detailed flow around each particle.

What it reproduces of Agbangla et al. (2014) at phi_0 = 10 % (tests/test_pore_clogging.py,
tests/test_clogging_repulsion.py): higher inlet volume fraction clogs sooner; adhesive
deposits are dendritic (coordination mostly 1-2); repulsion suppresses capture (60 F_h
stalls it; with a force-resolved step, 30 F_h too). Step control: under repulsion the
net forces on the suspended particles reach ~10 U (each interacts with ~170 others
within the 12 a cut-off of the 4 a Debye length; the injected slab is pushed off the
inlet), and at a fixed dt = 0.01 many overdamped steps hit the 0.05 a displacement cap,
so the capture counts depend on dt (10 %, 30 F_h, attached by V_inj = 2: 80-122 over
three seeds at dt = 0.01 with 37 % of steps capped, 31-35 at 0.005, 16 at 0.0025 with
1 % capped; 60 F_h: 36 at both 0.01 and 0.005, yet 10 when resolved). So the step adapts (``adaptive_dt``, :class:`CapController`): a coupling
block in which more than ``cap_tolerance`` (0.2 %) of the free particle-steps were capped
is rerun at half the step, and the step grows back after 20 calm blocks. At 30 F_h it
settles at dt/8-dt/16, 60 F_h at dt/16 (capped share < 1e-5; 30 F_h, seed 0: 11 / 18 / 19
attached by V_inj = 1 / 2 / 3, against 13 / 16 / 19 at a fixed 0.0025); adhesive
runs keep dt = 0.01 but for a rare halved block. ``--fixed-dt`` keeps dt
fixed and the command warns when more than 1 % of the steps were capped
(``capped_fraction``). Over three draws (README, pore clogging), capture at 10 and 30 F_h
stays suppressed up to V_inj ~ 2; in some draws capture then picks up, as in the paper's
capture above a critical volume, but whether and how much depends on the draw. What it
does not reproduce: the repulsion does not delay the *first* capture (the slab's front,
driven ahead of the fluid, reaches the obstacle faces at V_inj ~ 0.3). A shorter Debye
length, F_h refitted to sec. 4.3, moves the first capture later at 10 F_h (0.46-0.49 at
3a, 0.91-0.94 at 2a, 2.0-2.5 at 1.5a, against 0.97-1.09 adhesive; three draws,
calibration/pore_debye.py) but it is past the adhesive one only where capture has all
but stopped (3-5 attached by V_inj 3 at 1.5a; none with the shifted 4a cut), while the
seed's 10 F_h deposit brings k/k0 to 0.4 by V_inj 1. With ``fluid = "stokes"`` at 2a
(F_h 0.140), 10 F_h delays the capture and the permeability loss as the paper's Figs. 6-7
do (13-24 attached by V_inj 2 against 56-133 adhesive, k/k0 0.4 at V_inj 2-3), but the
first capture stays at the flow's kinematic bound (1.07 against 1.02-1.38 adhesive). The denser 30 F_h
deposits of step-limited runs are an artefact of the cap. Denser repulsive deposits do
appear with ``fluid = "stokes"`` at 10 F_h, in two of three draws, where a jammed plug is
captured at once (mean coordination 2.86 / 3.09 against 1.92-1.97 adhesive; README).

Units: lengths in particle radii a, velocities in the reference inlet velocity U_ref,
viscosity 1, so time is in a/U_ref and forces in mu a U_ref. Force scale F_h: the
seed's F_h = 4 rho U^2 pi a^2 estimates the hydrodynamic force on a particle at the pore
entrance in its FCM flow; its ratio to the Stokes drag of this drag-dominated model is
the one number the paper leaves open. It is fixed (``force_scale``, :meth:`PoreScene.f_h`: F_h =
0.065 x 6 pi mu a U_ref in the Darcy flow, 0.0975 in the Stokes flow) from the paper's own sec. 4.3 statement, the only quantitative
one: a single particle with F_pw = 30 F_h stops in front of the pore at U = 1 and passes
at U = 1.5. With 0.065 the critical F_pw on the pore axis is 23.6 F_h at U = 1 and
35.7 F_h at U = 1.5 (:func:`critical_wall_repulsion`), a critical normalised velocity
~1.25; the tests check both sides. F_pp, F_pw and A_h are fixed forces: raising --velocity raises
the drag, not them.

Geometry (Agbangla et al. (2014) sec. 2.5): domain 40.32a x 24.96a x 10.24a (x streamwise), periodic in
y and z; two obstacles leave a pore of width 8a (pore/particle = 4) and length
``pore_length`` starting at ``pore_start`` (the paper's figure is missing: these two are
our choice, 8a from L = 20.16a); inlet face x = 0 at uniform velocity U, outlet x = X.
Particles are injected one every t_injec = (4/3 pi a^3) / (phi_0 S U) (Agbangla et al. (2014)) at a
random non-overlapping (y, z) in the inlet slab, are held in by the inlet plane (a
barrier: particle-tight, fluid-permeable, contact force only; the repulsion of a
suspension with F_pp > 0 would otherwise push fresh particles back out upstream, and
the domain would never hold the inlet volume fraction), leave at the outlet, and are fixed for
good when their gap to a wall or to a fixed particle falls below ``capture_gap`` a
(the paper's 1e-5 a needs a resolved approach; a step of the overdamped model moves up
to 0.05 a, so the default capture distance is 0.02 a).

Forces (Agbangla et al. (2014) eqs 10-14, :mod:`foulingjax.interactions`): van der Waals
(Feke-Schowalter sphere-sphere and sphere-plate, A_h / a = F_h / 125, cut at 0.1 a as
the paper's interaction length of the attraction), double-layer repulsion with
prefactor eps psi^2 = F_pp (particles) or F_pw (walls) in units of F_h, Debye length
4a (the paper: "an interaction distance equal to 4a which is fixed by choosing the Debye
length"), cut at 12a (5 % of the contact value; ``edl_range``, and ``edl_shift`` for a
force shifted to vanish at the cut); and the non-overlap force eq 14 (F0 = F_h,
r_c = 0.01). Another Debye length or cut refits F_h to sec. 4.3
(:func:`fitted_force_scale`): 0.070 / 0.091 / 0.128 at 3 / 2 / 1.5 a (cut at 3
Debye lengths), 1.20 with the 4a Debye length shifted to vanish at a 4a gap; with a cut
below the 3a gap between a particle on the pore axis and the pore walls no F_pw stops
it and the fit fails. The van der Waals force saturates
at the capture distance (see :func:`_pair_force_fns`).

Observables (per coupling step): normalised injected volume V_inj = U t / L, number
attached, k/k0 (Darcy, Agbangla et al. (2014) eq 17), additional resistance k0/k - 1 (in units of
1/k0); every ``porosity_every`` coupling intervals (of dt) the mean coordination number of the
attached particles (particle-particle bonds closer than 2 x capture_gap) and the
deposit porosity (:func:`deposit_porosity`: the mean local porosity within 3a of each
attached particle, obstacles excluded); at the end (and at ``coordination_at``
attached) the coordination histogram; snapshots of positions; where the deposit sits
(:func:`deposit_regions`: upstream, on the obstacle faces, in the pore mouth, in the
pore, downstream).

The fluid sees each particle spread over its ball (``radii`` of
:func:`darcy.solid_fraction_cic`): the cells are as wide as a particle's radius, and a
particle CIC'd from its centre resisted the flow 6x more or less as it sat at a cell
corner or centre. What the mesh-scale Darcy flow cannot give is the Stokes drag of a
particle in open fluid: it lets the flow go round an attached particle at the cost of
the potential-flow pressure force (~1.5 V_p mu U / k_open for a dilute impermeable
sphere, Maxwell), where in Stokes flow it costs 6 pi mu a U. Measured here, one attached
particle adds 1.2e-3 to k0/k - 1 upstream and 1.2e-2 in the pore, against 1.6e-2 and
0.15 for its Stokes drag over the slit-Poiseuille resistance of the empty pore: the
deposit's resistance per particle is ~12x below the paper's (its additional resistance
at 100 attached: 1 dendritic, 2.5 compact; calibration/pore_agbangla2014.py). Time: a
force-free particle from the injection slab reaches a wall at V_inj = 0.92 at the
earliest (:func:`kinematic_first_capture`), the paper's first capture is at 0.45, so
the paper's V_inj runs about twice as fast as U t / 20.16 a.

Stokes flow (:mod:`foulingjax.dem.stokes`, the paper's own force-coupling method at the
monopole level, on cells of a/2). Two uses:
- ``stokes_grid`` > 0 (``--stokes-grid 0.5``): each deposit snapshot of a Darcy-coupled run
  is also put in Stokes flow (resistance problem of Agbangla et al. (2014) sec. 2.4, fixed particles
  only), giving ``stokes_k_over_k0`` beside the Darcy ``k_over_k0``. Per particle, Stokes
  flow charges 16-27x more than the Darcy coupling in open fluid, 7x at the pore walls
  (:func:`single_particle_resistance`).
- ``fluid = "stokes"`` (``--fluid stokes``): the particles move in that Stokes flow round
  the deposit, solved again every ``stokes_every`` coupling blocks once the deposit grew,
  and k/k0 is the Stokes one (piecewise constant between solves). The suspended particles
  carry no force into the flow (no momentum coupling). Host SciPy, not differentiable;
  about 2x the Darcy run's time.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from functools import lru_cache, partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import dem
from .. import simulation as sim
from ..simulation import CapController
from ..declare import param, validate
from ..dem import darcy, forces

__all__ = ["PoreScene", "CapController", "PoreCloggingResult", "run_pore_clogging", "pore_walls", "coordination_numbers", "deposit_porosity",
           "deposit_regions", "empty_pore_flow", "kinematic_first_capture", "stokes_pore", "single_particle_resistance",
           "fitted_force_scale"]

# F_h / (6 pi mu a U_ref) fitted to Agbangla et al. (2014) sec. 4.3 in each fluid (PoreScene.f_h)
FORCE_SCALE = {"darcy": 0.065, "stokes": 0.0975}
# the EDL law those two were fitted with: (debye_length, edl_range, edl_shift)
DEFAULT_EDL = (4.0, 12.0, False)


@dataclass(frozen=True)
class PoreScene:
    """The pore of Agbangla, Climent & Bacchin (2014). Lengths in particle radii a,
    velocities in the inlet velocity scale U_ref, forces in their force scale F_h."""

    volume_fraction: float = param(0.10, range="(0, 0.4]", help="inlet volume fraction phi_0")
    f_pp: float = param(0.0, unit="F_h", range="[0, 1e4]", help="particle-particle repulsion")
    f_pw: float = param(0.0, unit="F_h", range="[0, 1e4]", help="particle-wall repulsion")
    velocity: float = param(1.0, unit="U_ref", range="(0, 100]", help="inlet velocity")
    n_max: int = param(0, range="[0, 20000]", static=True,
                       help="particle buffer capacity (0: 3x what the domain holds at phi_0)")
    v_inj_max: float = param(3.0, range="(0, 1000]", help="stop at this injected volume U t / L")
    k_stop: float = param(0.02, range="[0, 1)", help="stop when k/k0 falls below")
    seed: int = param(0, range="[0, 4294967295]", static=True, help="random seed of the injection")
    length: float = param(40.32, unit="a", range="[10, 1000]", static=True, help="domain length")
    width: float = param(24.96, unit="a", range="[4, 1000]", static=True, help="domain width (periodic)")
    depth: float = param(10.24, unit="a", range="[2.5, 1000]", static=True, help="domain depth (periodic)")
    pore_width: float = param(8.0, unit="a", range="(2, 1000]", static=True,
                              help="pore width (8: pore/particle 4); below the domain width")
    pore_start: float = param(20.16, unit="a", range="(0, 1000]", static=True,
                              help="distance from the inlet to the pore entrance (the V_inj length)")
    pore_length: float = param(8.0, unit="a", range="(0, 1000]", static=True, help="streamwise obstacle length")
    hamaker_over_a: float = param(1.0 / 125.0, unit="F_h", range="[0, 10]",
                                  help="Hamaker constant over the radius, A_h / a")
    force_scale: float = param(0.0, unit="6 pi mu a U_ref", range="[0, 100]",
                               help="F_h (0: fitted to the critical velocity of the source, sec. 4.3, for the "
                                    "fluid and EDL law)")
    vdw_range: float = param(0.1, unit="a", range="(0, 10]", help="gap beyond which the attraction is cut")
    debye_length: float = param(4.0, unit="a", range="[0.01, 100]",
                                help="Debye length (4: the source's interaction distance 4a); another EDL law "
                                     "refits F_h first unless force_scale is given")
    edl_range: float = param(12.0, unit="a", range="(0, 100]",
                             help="gap beyond which the EDL force is cut (12: 5 % of its contact value at 4 a); "
                                  "at least vdw_range")
    edl_shift: bool = param(False, help="shift the EDL force by its value at edl_range so it vanishes there")
    capture_gap: float = param(0.02, unit="a", range="(0, 0.5)", help="gap for irreversible capture")
    dt: float = param(0.01, unit="a/U_ref", range="(0, 1]",
                      help="largest time step (adaptive: halved where the 0.05 a displacement cap binds)")
    adaptive_dt: bool = param(True, help="halve the step for blocks where the displacement cap binds")
    cap_tolerance: float = param(0.002, range="(0, 1)",
                                 help="largest share of capped particle-steps in a block before the step halves")
    grid_spacing: float = param(1.0, unit="a", range="[0.25, 4]", static=True, help="Darcy cell size")
    coupling_interval: int = param(20, range="[1, 10000]", static=True, help="steps between Darcy solves")
    snapshots: int = param(6, range="[0, 1000]", static=True, help="position snapshots stored")
    injection_distance: float = param(2.05, unit="a", range="[2, 6]",
                                      help="smallest centre distance of an injected particle to the others")
    coordination_at: int = param(100, range="[1, 20000]",
                                 help="also report the coordination histogram when this many are attached")
    porosity_every: int = param(10, range="[1, 100000]",
                                help="coupling intervals between deposit porosity and coordination records")
    momentum_coupling: bool = param(True, static=True, help="suspended particles push on the Darcy fluid")
    inlet_barrier: bool = param(True, static=True,
                                help="particle-tight, fluid-permeable inlet plane (--no-inlet-barrier: off)")
    stokes_grid: float = param(0.0, unit="a", range="[0, 1]",
                               help="also the deposit's Stokes-flow k/k0 at each snapshot on cells of this size "
                                    "(0: off; else at least 0.25)")
    fluid: str = param("darcy", choices=("darcy", "stokes"), static=True,
                       help="darcy (two-way coupled, differentiable) or stokes (flow round the deposit, host)")
    stokes_every: int = param(10, range="[1, 100000]", help="fluid stokes: coupling blocks between Stokes solves")

    def f_h(self):
        """F_h / (6 pi mu a U_ref) in use: ``force_scale``, or where it is 0 the value that
        puts Agbangla et al. (2014) sec. 4.3 in this fluid (a particle with F_pw = 30 F_h stops in front
        of the pore at U = 1 and passes at U = 1.5; critical F_pw = 30 F_h at U = 1.25):
        0.065 in the Darcy flow, 0.0975 in the Stokes flow (which peaks on the pore axis,
        1.5x its mean in a slit, where the Darcy flow is plug flow: with 0.065 the critical
        F_pw there is 36.3 F_h at U = 1 and 54.3 F_h at U = 1.5). With another EDL law
        (``debye_length``, ``edl_range``, ``edl_shift``) the same statement is refitted
        (:func:`fitted_force_scale`, a bisection of 13 single-particle runs sharing one compilation, ~2 s; cached)."""
        if self.force_scale:
            return self.force_scale
        if (self.debye_length, self.edl_range, self.edl_shift) == DEFAULT_EDL:
            return FORCE_SCALE[self.fluid]
        return fitted_force_scale(self)

    def validate(self):
        """Check every declared field and the constraints between fields; returns self.

        Raises:
            ValueError: a field out of its range, a pore wider than the domain, an EDL
                cut-off below the van der Waals one.
            StabilityError: a step that carries a particle more than 0.1 a in the pore.
        """
        validate(self)
        if not self.pore_width < self.width:
            raise ValueError(f"pore_width must be below the domain width {self.width} a; got {self.pore_width!r}")
        if self.edl_range < self.vdw_range:
            raise ValueError(f"edl_range must be at least vdw_range = {self.vdw_range} a; got {self.edl_range!r}")
        if 0 < self.stokes_grid < 0.25:
            raise ValueError(f"stokes_grid must be 0 (off) or in [0.25, 1] a; got {self.stokes_grid!r}")
        # stability: a step may carry a particle at most 0.1 a at the pore velocity
        u_pore = self.velocity * self.width / self.pore_width
        if self.dt * u_pore > 0.1:
            raise dem.StabilityError(
                f"dt = {self.dt:g} moves a particle {self.dt * u_pore:.3g} a per step in the pore "
                f"(velocity {u_pore:.3g} U_ref); the limit is 0.1 a: dt <= {0.1 / u_pore:.3g}")
        return self


def pore_walls(s: PoreScene):
    """The two obstacles of Agbangla et al. (2014) as one solid box, periodic in y: it fills
    y outside the pore [(W - w)/2, (W + w)/2] between x = pore_start and pore_start +
    pore_length, all z."""
    y0 = 0.5 * (s.width + s.pore_width)  # obstacle from y0 to y0 + (W - w), wrapping
    return (dem.Box((s.pore_start, y0, -1e3), (s.pore_start + s.pore_length, y0 + s.width - s.pore_width, 1e3),
                    periodic=(None, s.width, None)),)


def _pair_force_fns(s: PoreScene):
    fh = s.f_h() * 6.0 * math.pi  # F_h in scene units (mu = a = U_ref = 1)
    ham = s.hamaker_over_a * fh  # A_h (a = 1)
    kappa = 1.0 / s.debye_length
    # the van der Waals force saturates at the capture distance (its value there is kept
    # below it, the kernels' flat continuation): the 1/h^2 Hamaker divergence would
    # otherwise pull two free particles through each other in an explicit overdamped
    # step, while the non-overlap force (1/h) and the contact spring hold them apart
    common = dict(f0=fh, r_c=0.01, h_floor=1e-3, vdw_range=s.vdw_range, vdw_floor=s.capture_gap)
    pair = forces.agbangla_pair_force(ham, s.f_pp * fh, kappa, **common)
    wall = forces.agbangla_wall_force(ham, s.f_pw * fh, kappa, **common)
    rng = s.edl_range if (s.f_pp > 0 or s.f_pw > 0) else s.vdw_range
    if s.edl_shift and (s.f_pp > 0 or s.f_pw > 0):
        # shifted-force cut: the EDL force minus its value at the cut-off gap, so that the
        # force goes to zero continuously there (the engine drops it beyond ``range``);
        # the van der Waals and non-overlap parts are far shorter ranged and left as they are.
        # The paper's EDL forms (eqs 11, 13) are linear in the radius: the shift is one
        # number per unit radius, computed once here rather than per pair on the hot path
        cut = jnp.asarray(s.edl_range)
        pair_cut = float(forces.agbangla_pair_force(0.0, s.f_pp * fh, kappa, h_floor=1e-3)(cut, 1.0, 1.0))
        wall_cut = float(forces.agbangla_wall_force(0.0, s.f_pw * fh, kappa, h_floor=1e-3)(cut, 1.0))
        pair0, wall0 = pair, wall
        pair = lambda h, ri, rj: pair0(h, ri, rj) - pair_cut * ri  # noqa: E731
        wall = lambda h, ri: wall0(h, ri) - wall_cut * ri  # noqa: E731
    return pair, wall, max(rng, s.vdw_range)


def _deposit_permeability(grid, obstacle, pos, fixed, a=1.0, k_open=1.0):
    """(cell permeability, porosity floored at 0.3) of the Darcy grid with the obstacles
    and the ``fixed`` particles as Kozeny-Carman solid fraction, each particle spread over
    its ball."""
    n = pos.shape[0]
    radii = a * jnp.ones(n, pos.dtype)
    vol = 4.0 / 3.0 * math.pi * a**3
    phi_dep = darcy.solid_fraction_cic(pos, vol * jnp.ones(n), grid, mask=fixed.astype(pos.dtype), radii=radii)
    phi = jnp.clip(obstacle + phi_dep, 0.0, 1.0)
    perm = darcy.cell_permeability(phi, 2 * a, k_open)
    perm = jnp.where(obstacle > 0.99, 1e-8 * k_open, perm)
    return perm, jnp.maximum(1.0 - phi, 0.3)


def single_particle_resistance(s: PoreScene, centre, stokes_cell=0.5):
    """Additional resistance k0/k - 1 of one particle held at ``centre`` in the empty
    pore: (mesh-scale Darcy as the coupled runs see it, Stokes flow by the FCM resistance
    problem). Where they differ is the fluid model's part of the gap to Agbangla et al. (2014)."""
    grid, obstacle = _flow_grid(s)
    one = jnp.asarray(np.atleast_2d(np.asarray(centre, float)))

    def k_darcy(fixed):
        perm, _ = _deposit_permeability(grid, obstacle, one, fixed)
        return float(darcy.darcy_solve(perm, grid, viscosity=1.0, dp=1.0, tol=1e-10).flow_rate)

    r_darcy = k_darcy(jnp.zeros(1, bool)) / k_darcy(jnp.ones(1, bool)) - 1.0
    S = stokes_pore(s, cell=stokes_cell)
    return r_darcy, 1.0 / S.permeability_ratio(np.asarray(one), 1.0, inlet_velocity=s.velocity) - 1.0


def coordination_numbers(pos, fixed, radius, box, gap):
    """Particle-particle bonds of each fixed particle (gap < ``gap``), NumPy."""
    p = pos[fixed]
    if len(p) == 0:
        return np.zeros(0, int)
    d = p[:, None, :] - p[None, :, :]
    for a in (1, 2):
        d[..., a] -= box[a] * np.round(d[..., a] / box[a])
    r = np.sqrt((d**2).sum(-1))
    np.fill_diagonal(r, np.inf)
    return ((r - 2 * radius) < gap).sum(1)


def deposit_regions(pos, fixed, s: PoreScene):
    """Where the attached particles sit, by centre, NumPy: ``in_pore`` (pore_start <= x
    <= pore_start + pore_length), ``mouth`` (within one pore width upstream of the pore,
    in front of its opening: |y - W/2| < w/2), ``faces`` (the same slab in front of the
    obstacles' upstream faces), ``upstream`` (further up) and ``downstream`` (past the
    pore). Agbangla et al. (2014) describes first captures at the pore corners, then arches across the
    mouth and a cake growing upstream: these counts show whether a deposit blocks the
    mouth (where it costs permeability) or grows off the faces. Returns {region: count}."""
    p = np.asarray(pos, float)[np.asarray(fixed, bool)]
    x = p[:, 0]
    dy = np.abs(np.mod(p[:, 1], s.width) - 0.5 * s.width)
    x0, x1, w = s.pore_start, s.pore_start + s.pore_length, s.pore_width
    front = (x >= x0 - w) & (x < x0)
    return {"upstream": int(np.sum(x < x0 - w)), "faces": int(np.sum(front & (dy >= 0.5 * w))),
            "mouth": int(np.sum(front & (dy < 0.5 * w))), "in_pore": int(np.sum((x >= x0) & (x <= x1))),
            "downstream": int(np.sum(x > x1))}


@partial(jax.jit, static_argnums=0)
def _outside_wall(wall, pts):
    return wall.distance(pts)[0] > 0


def deposit_porosity(pos, fixed, radius, box, walls=(), probe=3.0, n_points=400):
    """Mean local porosity of the deposit (host, NumPy/SciPy): around each attached
    particle, the share of the fluid part of a ball of radius ``probe`` x ``radius``
    (the part outside the ``walls``/obstacles) that no attached particle occupies,
    averaged over the attached particles. A lone particle reads 1 - probe^-3 (0.963 for
    3); a dendrite (chains, coordination ~2) stays high, a compact cluster falls towards
    the packing's 1 - phi. Monte Carlo with the same ``n_points`` points (fixed seed) in
    every ball, so the number is deterministic; periodic images through ``box``.
    scipy's cKDTree (scipy comes with jax) finds the nearest attached centre."""
    from scipy.spatial import cKDTree

    p = np.asarray(pos, float)[np.asarray(fixed, bool)]
    if len(p) == 0:
        return float("nan")
    rng = np.random.default_rng(12345)
    u = rng.normal(size=(n_points, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    ball = u * (probe * radius * rng.uniform(size=n_points) ** (1.0 / 3.0))[:, None]
    pts = (p[:, None, :] + ball[None, :, :]).reshape(-1, 3)
    L = np.asarray(box, float)
    tree = cKDTree(np.mod(p, L), boxsize=L)
    d, _ = tree.query(np.mod(pts, L), k=1, distance_upper_bound=radius)
    solid = np.isfinite(d)
    fluid = np.ones(len(pts), bool)
    if walls:
        # padded to a power of two and jitted per wall: the point count changes with
        # every new attached particle, and eager jnp ops would compile anew each time
        m = len(pts)
        padded = np.zeros((1 << (m - 1).bit_length(), 3), pts.dtype)
        padded[:m] = pts
        for w in walls:
            fluid &= np.asarray(_outside_wall(w, jnp.asarray(padded)))[:m]
    per = fluid.reshape(len(p), n_points).sum(1)
    sol = (solid & fluid).reshape(len(p), n_points).sum(1)
    return float(1.0 - np.mean(sol / np.maximum(per, 1)))


def run_pore_clogging(s: PoreScene, progress=None):
    """Run the pore-clogging scene (Agbangla, Climent & Bacchin 2014) on the simulation
    layer (:func:`foulingjax.simulation.simulate`).

    Args:
        s: the :class:`PoreScene` (lengths in particle radii a, velocities in U_ref).
        progress: optional ``progress(done, total)`` callback.

    Returns:
        :class:`PoreCloggingResult`: time series against the injected volume V_inj
        (``v_inj``, ``n_attached``, ``k_over_k0``, ``n_injected``, ``n_in_domain``,
        ``dt``), deposit statistics (coordination, porosity, regions), snapshots and run
        statistics (``stop_reason``, ``capped_fraction``, ``rejected_blocks``, ...).
    """
    s.validate()
    t0 = time.perf_counter()
    a = 1.0
    # auto buffer: the particles a domain full of inlet suspension holds, 3x over (the
    # deposit keeps its slots for good)
    n = s.n_max or int(3.0 * s.volume_fraction * s.length * s.width * s.depth / (4.0 / 3.0 * math.pi)) + 50
    pair, wall, rng_ = _pair_force_fns(s)
    cutoff = 2 * a + rng_
    max_step = 0.05
    block = s.coupling_interval
    # the overdamped step moves a particle at most max_step a, so a skin of twice the
    # largest displacement in one block can never be crossed unseen
    skin = 2.0 * max_step * block + 0.1
    spacing = cutoff + skin + 0.5
    # reservoir beyond the outlet: parked particles on a lattice spaced wider than the cutoff
    park, x_last = sim.park_lattice(n, s.length + spacing, s.width, s.depth, spacing)
    box = (x_last + spacing, s.width, s.depth)

    # Darcy grid over the physical domain, obstacles as (almost) solid cells
    grid, obstacle = _flow_grid(s)
    walls = pore_walls(s)
    k_open = 1.0
    vol = 4.0 / 3.0 * math.pi * a**3

    gam_p = 6.0 * math.pi * 1.0 * a  # Stokes drag coefficient (mu = 1)
    S_in = s.width * s.depth

    @jax.jit
    def flow(pos, fixed, mobile, vel):
        """Interstitial velocity on the grid and the flow rate per unit pressure drop.
        The deposit (``fixed``) enters as a Kozeny-Carman solid fraction; with
        ``momentum_coupling`` the ``mobile`` particles push on the fluid with the
        reaction of their Stokes drag (:func:`darcy.suspension_flow`)."""
        # each particle spread over its ball, not CIC'd from its centre: a particle of
        # radius a on cells of a would otherwise resist 6x more or less as it sits at a
        # cell corner or centre (darcy.solid_fraction_cic)
        radii = a * jnp.ones(n, pos.dtype)
        perm, eps = _deposit_permeability(grid, obstacle, pos, fixed, a, k_open)
        Q = s.velocity * S_in
        if not s.momentum_coupling:
            r = darcy.darcy_solve(perm, grid, viscosity=1.0, dp=1.0, tol=1e-8)
            # scale to inlet superficial velocity U; interstitial = superficial / porosity
            u = r.velocity * (Q / r.flow_rate) / eps[..., None]
            return u, r.flow_rate
        inside = (pos[:, 0] >= 0) & (pos[:, 0] <= s.length)
        m = (mobile & inside).astype(pos.dtype)
        u, cond, _ = darcy.suspension_flow(perm, eps, grid, pos, gam_p * jnp.ones(n), vel, m, Q, tol=1e-8,
                                           radii=radii)
        return u, cond

    # fluid = "stokes": the particles move in the Stokes flow round the deposit (FCM
    # resistance problem, fixed particles only), on the Stokes grid's cell centres,
    # solved again every stokes_every blocks once the deposit has grown; the suspended
    # particles do not push on that flow (no momentum coupling). Host-side SciPy, not
    # differentiable
    stk = stokes_pore(s) if s.fluid == "stokes" else None
    vgrid = grid
    if stk is not None:
        vgrid = darcy.DarcyGrid(stk.shape, (s.length, s.width, s.depth), axis=0, periodic=(False, True, True))
        stk_dp0 = stk.pressure_drop(stk.solve(inlet_velocity=s.velocity)[3])
        stk_forces = {}  # slot -> force of a fixed particle at the last solve (CG warm start)

    def stokes_flow(pos, fixed_mask, dtype):
        ids = np.nonzero(fixed_mask)[0]
        if len(ids) == 0:
            vel = stk.solve(inlet_velocity=s.velocity)[:3]
            return jnp.asarray(stk.cell_velocity(vel, s.velocity), dtype), 1.0
        x0 = np.array([stk_forces.get(int(i), np.zeros(3)) for i in ids])
        F, p, vel, _ = stk.resistance(np.asarray(pos)[ids], a, inlet_velocity=s.velocity, x0=x0)
        stk_forces.clear()
        stk_forces.update({int(i): f for i, f in zip(ids, F)})
        return jnp.asarray(stk.cell_velocity(vel, s.velocity), dtype), stk_dp0 / stk.pressure_drop(p)

    def fluid_velocity(x, ugrid):
        inside = (x[:, 0] >= 0) & (x[:, 0] <= s.length)
        u = darcy.interpolate_velocity(ugrid, jnp.clip(x, 0.0, jnp.asarray(
            [s.length, s.width, s.depth])[None, :]), vgrid)
        return jnp.where(inside[:, None], u, jnp.asarray([s.velocity, 0.0, 0.0])[None, :])

    law = dem.ContactLaw("hooke", stiffness=1e3, restitution=1.0)
    # the inlet plane holds the particles in (fluid passes): without it the repulsion of a
    # suspension with F_pp > 0 pushes freshly injected particles back out through x = 0
    # (the periodic box wraps them into the outlet reservoir), and the domain never holds
    # the inlet volume fraction -- at F_pp = 30 F_h it held a tenth of it
    inlet = dem.Plane((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    field_ = dem.ForceField(contact=law, walls=walls, pair_force=pair, wall_force=wall, range=rng_,
                            drag=dem.Drag(viscosity=1.0, fluid_velocity=fluid_velocity),
                            barriers=(inlet,) if s.inlet_barrier else ())
    parts = dem.make_particles(jnp.full(n, a), 1.0)
    disp, shift = dem.make_space(jnp.asarray(box))
    nfn = dem.make_neighbor_fn(disp, box, cutoff, skin, capacity_multiplier=2.0)
    pos0 = jnp.asarray(park)
    # sized at the start for a deposit (solid fraction ~0.35: dendrites and plugs) within
    # contact range plus the skin, so that an adhesive run's list does not grow (and the
    # runner recompile, ~4 s a time) as the empty domain fills (measured at 20 %: 1 -> 8
    # -> 22 -> 50 slots, 4 compiles, without it). Not for the long-range suspension
    # (EDL cut-off 12 a): a list sized for it at phi_0 (340 slots) doubled the step cost
    # of a 30 F_h run against the list grown on overflow (106 slots by V_inj = 1)
    ext = (s.length, s.width, s.depth)
    k_run = dem.expected_neighbors(0.35, 2 * a + s.vdw_range + skin, a, ext, 2.0) + 4
    nbrs = nfn.allocate(pos0, min_capacity=k_run)
    active = jnp.zeros(n, bool)
    fixed = jnp.zeros(n, bool)
    u0, q0 = flow(pos0, fixed, active, jnp.zeros_like(pos0))
    if stk is not None:
        u0, _ = stokes_flow(pos0, np.zeros(n, bool), pos0.dtype)
    st = dem.init_state(pos0, nbrs, len(walls), active=active, fixed=fixed, fluid=u0)
    _, step = dem.overdamped(field_, box, shift, parts, s.dt, max_step=max_step, stick_gap=s.capture_gap)
    system = sim.ParticleSystem(dem.make_runner(step, nfn, box, block), nfn, s.dt, block,
                                reinit=lambda st_: st_._replace(velocity=jnp.zeros_like(st_.position)),
                                label="pore-clogging")

    class Coupling:
        """Two-way coupling after each block: the flow sees the deposit (Darcy), or the
        Stokes flow round the deposit is solved again every stokes_every blocks."""

        def __init__(self):
            self.k_rel, self.n_fixed, self.blocks = 1.0, 0, 0

        def __call__(self, st_, t):
            if stk is None:
                u, q = flow(st_.position, st_.fixed & st_.active, st_.active & ~st_.fixed, st_.velocity)
                st_ = st_._replace(fluid=u)
                self.k_rel = float(q / q0)
            else:
                fixed_np = np.asarray(st_.fixed & st_.active)
                self.blocks += 1
                if self.blocks >= s.stokes_every and int(fixed_np.sum()) != self.n_fixed:
                    u, self.k_rel = stokes_flow(st_.position, fixed_np, st_.position.dtype)
                    st_ = st_._replace(fluid=u)
                    self.n_fixed, self.blocks = int(fixed_np.sum()), 0
            return st_, {"k_over_k0": self.k_rel}

    def sample(rng):
        return np.array([rng.uniform(a, 3 * a), rng.uniform(0, s.width), rng.uniform(0, s.depth)]), None

    L_ref = s.pore_start
    t_end = s.v_inj_max * L_ref / s.velocity
    injection = sim.Injection(vol / (s.volume_fraction * S_in * s.velocity), sample, s.injection_distance * a,
                              periodic=(None, s.width, s.depth), tries=200, patience=50)
    outlet = sim.Outlet(s.length - a, park)

    def v_inj(st_, info):
        return s.velocity * info["t"] / L_ref

    def fixed_of(st_):
        return np.asarray(st_.fixed & st_.active)

    def coordination(st_, info):
        return coordination_numbers(np.asarray(st_.position), fixed_of(st_), a, box, 2 * s.capture_gap)

    series = sim.SaveSeries({
        "v_inj": v_inj, "n_attached": lambda st_, info: int(fixed_of(st_).sum()),
        "k_over_k0": lambda st_, info: info["k_over_k0"], "n_injected": lambda st_, info: int(info["n_injected"]),
        "n_in_domain": lambda st_, info: int(np.asarray(st_.active).sum()), "dt": lambda st_, info: info["dt"]})
    # every porosity_every coupling intervals of the largest step (block x dt) of time,
    # so that a run whose step was halved does not record (and pay for) more
    deposit = sim.SaveEvery(
        s.porosity_every * block * s.dt * (1.0 - 1e-9),
        {"v_inj": v_inj,
         "porosity": lambda st_, info: deposit_porosity(np.asarray(st_.position), fixed_of(st_), a, box, walls),
         "coordination": lambda st_, info: float(coordination(st_, info).mean())},
        when=lambda st_, info: fixed_of(st_).any(), name="deposit")
    at_n = sim.SaveOnce(lambda st_, info: fixed_of(st_).sum() >= s.coordination_at,
                        {"coordination": coordination, "v_inj": v_inj,
                         "deposit": lambda st_, info: np.asarray(st_.position)[fixed_of(st_)]}, name="at_n")
    snapshots = sim.SaveAt(
        list(np.linspace(0, t_end, s.snapshots + 1)[1:]) if s.snapshots else [],
        {"positions": lambda st_, info: np.where(np.asarray(st_.active)[:, None], np.asarray(st_.position), np.nan),
         "v_inj": v_inj, "fixed": lambda st_, info: fixed_of(st_).copy()})
    sol = sim.simulate(system, st, nbrs, t_end, events=(injection, outlet),
                       controller=sim.CapController(s.cap_tolerance) if s.adaptive_dt else sim.ConstantStep(),
                       couplings=(Coupling(),), save=(series, deposit, at_n, snapshots),
                       stop=(sim.StopWhen(lambda st_, info: info["k_over_k0"] < s.k_stop, "k_stop"),),
                       rng=np.random.default_rng(s.seed), progress=progress)
    st = sol.state
    stop = {"t_end": "v_inj_max"}.get(sol.stop_reason, sol.stop_reason)
    rec = sol.series("series")
    dep = sol.saved["deposit"]
    once = sol.saved["at_n"]
    snaps = sol.saved["snapshots"]
    pos = np.asarray(st.position)
    fixed_np = np.asarray(st.fixed & st.active)
    coord = coordination_numbers(pos, fixed_np, a, box, 2 * s.capture_gap)
    hist = np.bincount(coord, minlength=7)[:7] if len(coord) else np.zeros(7, int)
    v = rec["v_inj"]
    na = rec["n_attached"]
    first = float(v[np.argmax(na > 0)]) if (na > 0).any() else None
    kk = rec["k_over_k0"]
    free_steps = int(np.sum(block * (rec["n_in_domain"] - rec["n_attached"]))) if len(v) else 0
    coord_at = once["coordination"]
    out = PoreCloggingResult(rec)
    out.update({
        "additional_resistance": 1.0 / np.maximum(kk, 1e-12) - 1.0,
        "coordination_histogram": hist, "coordination_numbers": coord,
        "mean_coordination": float(coord.mean()) if len(coord) else float("nan"),
        "deposit_porosity": deposit_porosity(pos, fixed_np, a, box, walls),
        "deposit_regions": deposit_regions(pos, fixed_np, s),
        "v_inj_first_capture": first,
        # the deposit when it first held coordination_at particles (None if it never did)
        "coordination_histogram_at_n": (np.bincount(coord_at, minlength=7)[:7] if coord_at is not None
                                        else None),
        "mean_coordination_at_n": float(coord_at.mean()) if coord_at is not None else None,
        "v_inj_at_n": once["v_inj"],
        # every porosity_every coupling steps once something is attached
        "deposit_v_inj": np.asarray(dep["v_inj"]),
        "deposit_porosity_series": np.asarray(dep["porosity"]),
        "mean_coordination_series": np.asarray(dep["coordination"]),
        "snapshots": np.asarray(snaps["positions"]) if snaps["positions"] else np.zeros((0, n, 3)),
        "snapshot_v_inj": np.asarray(snaps["v_inj"]),
        "snapshot_fixed": np.asarray(snaps["fixed"]) if snaps["fixed"] else np.zeros((0, n), bool),
        "final_positions": np.where(np.asarray(st.active)[:, None], pos, np.nan),
        "final_fixed": fixed_np,
        "stop_reason": stop, "n_capped_steps": int(st.n_capped),
        # share of the free particle-steps whose displacement hit the cap (max_step = 0.05 a):
        # above ~1 % the dynamics is limited by the step, not by the forces, and the
        # capture counts depend on dt (measured at 30 F_h, 10 %: 132 attached by V_inj = 3
        # at dt = 0.01 with 37 % capped, 45 at dt = 0.005 with 21 %)
        "capped_fraction": float(st.n_capped) / max(free_steps, 1),
        "neighbor_reallocations": sol.reallocations, "t_injec": injection.interval,
        # adaptive_dt: blocks rerun at half the step because the cap bound, and the
        # smallest step taken
        "rejected_blocks": sol.rejected_blocks,
        "dt_min": float(min(rec["dt"])) if len(rec["dt"]) else s.dt,
        "wall_time_s": time.perf_counter() - t0,
        "scene": {k: v for k, v in asdict(s).items()},
        # F_h / (6 pi mu a U_ref) in use (force_scale, or the fitted value where it is 0)
        "force_scale_used": float(s.f_h()),
    })
    if s.stokes_grid > 0:
        out.update(_stokes_diagnostic(s, list(out["snapshots"]), list(out["snapshot_fixed"]),
                                      list(out["snapshot_v_inj"]), pos, fixed_np,
                                      out["v_inj"][-1] if len(v) else 0.0, once["deposit"]))
        out["wall_time_s"] = time.perf_counter() - t0
    if progress:
        progress(100, 100)
    return out


class PoreCloggingResult(sim.DepositResult):
    """Result of :func:`run_pore_clogging` (a dict; see there for the keys);
    ``plot(path)`` draws :func:`plot_clogging`."""

    def _plot(self, path, title="pore clogging"):
        return plot_clogging(self, path, title=title)


def stokes_pore(s: PoreScene, cell=None):
    """The empty Agbangla et al. (2014) pore as a :class:`foulingjax.dem.stokes.StokesChannel` with
    cells of about ``cell`` (default ``s.stokes_grid``, else 0.5) particle radii. The
    channel is read-only once built, so one per geometry is kept (its SuperLU
    factorisation, 2.5 s on the default pore, is then paid once per process: a
    bisection on the single-particle passage or a series of runs reuses it)."""
    h = cell or s.stokes_grid or 0.5
    return _stokes_channel(s.length, s.width, s.depth, s.pore_width, s.pore_start, s.pore_length, float(h))


@lru_cache(maxsize=4)
def _stokes_channel(length, width, depth, pore_width, pore_start, pore_length, cell):
    from ..dem.stokes import StokesChannel

    x0, x1, half = pore_start, pore_start + pore_length, 0.5 * pore_width

    def solid(x, y):
        return (x >= x0) & (x <= x1) & (np.abs(np.mod(y, width) - 0.5 * width) >= half)

    shape = tuple(max(8, int(round(L / cell))) for L in (length, width, depth))
    return StokesChannel(shape, (length, width, depth), solid)


def _stokes_diagnostic(s, snaps, snap_fixed, snap_v, pos, fixed, v_end, deposit_at):
    """k/k0 of the deposit in Stokes flow (FCM resistance problem, Agbangla et al. (2014) sec. 2.4)
    at each snapshot, at the end and when ``coordination_at`` were first attached:
    the fixed particles only (the suspended ones carry no force in this diagnostic)."""
    S = stokes_pore(s)
    dp0 = S.pressure_drop(S.solve(inlet_velocity=s.velocity)[3])

    def k_of(p):
        if len(p) == 0:
            return 1.0
        _, pr, _, _ = S.resistance(p, 1.0, inlet_velocity=s.velocity)
        return dp0 / S.pressure_drop(pr)

    vs, ks, ns = [], [], []
    for sn, fx, vv in zip(snaps, snap_fixed, snap_v):
        p = np.asarray(sn)[np.asarray(fx)]
        vs.append(vv), ks.append(k_of(p)), ns.append(len(p))
    if not vs or vs[-1] < v_end - 1e-9:
        p = np.asarray(pos)[np.asarray(fixed)]
        vs.append(v_end), ks.append(k_of(p)), ns.append(len(p))
    return {"stokes_v_inj": np.asarray(vs), "stokes_k_over_k0": np.asarray(ks), "stokes_n_attached": np.asarray(ns),
            "stokes_k_over_k0_at_n": None if deposit_at is None else k_of(deposit_at)}


def plot_clogging(res, path, title="pore clogging"):
    """Four panels (attached vs injected volume, k/k0, additional resistance vs attached,
    coordination histogram) and a 3D view of the final deposit beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 6.5))
    ax = fig.add_subplot(2, 3, 1)
    ax.plot(res["v_inj"], res["n_attached"])
    ax.set_xlabel("normalised injected volume V_inj = U t / L")
    ax.set_ylabel("particles attached")
    ax = fig.add_subplot(2, 3, 2)
    line, = ax.plot(res["v_inj"], res["k_over_k0"])
    if "stokes_k_over_k0" in res:
        line.set_label("Darcy (coupled)")
        ax.plot(res["stokes_v_inj"], res["stokes_k_over_k0"], "o", label="deposit in Stokes flow (FCM)")
        ax.legend(fontsize=7)
    ax.set_xlabel("V_inj")
    ax.set_ylabel("k / k0 (Darcy, Agbangla et al. (2014) eq 17)")
    if len(res.get("deposit_porosity_series", ())):
        tw = ax.twinx()
        tw.plot(res["deposit_v_inj"], res["deposit_porosity_series"], "C1.", ms=3)
        tw.set_ylabel("deposit porosity within 3a", color="C1")
    ax = fig.add_subplot(2, 3, 4)
    ax.plot(res["n_attached"], res["additional_resistance"], ".")
    ax.set_xlabel("particles attached")
    ax.set_ylabel("additional resistance k0/k - 1")
    ax = fig.add_subplot(2, 3, 5)
    h = np.asarray(res["coordination_histogram"])
    ax.bar(np.arange(len(h)), h)
    ax.set_xlabel("coordination number (attached particles)")
    ax.set_ylabel("count")
    ax = fig.add_subplot(1, 3, 3, projection="3d")
    p = np.asarray(res["final_positions"])
    fx = np.asarray(res["final_fixed"])
    ok = np.isfinite(p[:, 0])
    ax.scatter(p[ok & fx, 0], p[ok & fx, 1], p[ok & fx, 2], s=30, c="C3", label="attached")
    ax.scatter(p[ok & ~fx, 0], p[ok & ~fx, 1], p[ok & ~fx, 2], s=8, c="C0", alpha=0.4, label="flowing")
    sc = res["scene"]
    ax.set_xlim(0, sc.get("length", p[ok, 0].max() if ok.any() else 1))
    ax.set_xlabel("x / a")
    ax.set_ylabel("y / a")
    ax.set_zlabel("z / a")
    ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    from ..io import atomic_savefig
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def single_particle_passage(s: PoreScene, y0=None, z0=None, x0=6.0, t_max=None):
    """Agbangla et al. (2014) sec. 4.3: one particle released at (x0, y0, z0) (default: on the
    symmetry axis of the pore) with the scene's F_pw; returns (passed, x_final): passed
    when it clears the pore, False when it comes to rest in front of it (or is captured)."""
    y0 = 0.5 * s.width if y0 is None else y0
    z0 = 0.5 * s.depth if z0 is None else z0
    t_max = (3.0 * s.length / s.velocity) if t_max is None else t_max
    one = PoreScene(**{**asdict(s), "volume_fraction": 1e-6, "n_max": 1, "v_inj_max": 1e-9, "snapshots": 0})
    return _single(one, jnp.asarray([[x0, y0, z0]]), t_max)


def _flow_grid(s: PoreScene):
    """(Darcy grid over the domain, obstacle solid fraction per cell)."""
    walls = pore_walls(s)
    gshape = tuple(max(3, int(round(L / s.grid_spacing))) for L in (s.length, s.width, s.depth))
    grid = darcy.DarcyGrid(gshape, (s.length, s.width, s.depth), axis=0, periodic=(False, True, True))
    cc = np.stack(np.meshgrid(*[(np.arange(m) + 0.5) * h for m, h in zip(gshape, grid.spacing)],
                              indexing="ij"), -1)
    s_wall = np.asarray(walls[0].distance(jnp.asarray(cc.reshape(-1, 3)))[0]).reshape(gshape)
    obstacle = jnp.asarray(np.clip(0.5 - s_wall / min(grid.spacing), 0.0, 1.0))  # solid fraction of cut cells
    return grid, obstacle


def empty_pore_flow(s: PoreScene):
    """(grid, interstitial velocity on it) of the particle-free pore at the inlet velocity
    U: the Darcy solve of the obstacles alone, as a single particle sees it; with
    ``s.fluid == "stokes"`` the Stokes solve (no-slip obstacles) on its own grid."""
    if s.fluid == "stokes":
        stk = stokes_pore(s)
        vel = stk.solve(inlet_velocity=s.velocity)[:3]
        grid = darcy.DarcyGrid(stk.shape, (s.length, s.width, s.depth), axis=0, periodic=(False, True, True))
        return grid, jnp.asarray(stk.cell_velocity(vel, s.velocity))
    grid, obstacle = _flow_grid(s)
    perm = jnp.where(obstacle > 0.99, 1e-8, darcy.cell_permeability(obstacle, 2.0, 1.0))
    r = darcy.darcy_solve(perm, grid, tol=1e-8)
    u = r.velocity * (s.velocity * s.width * s.depth / r.flow_rate) / jnp.maximum(1.0 - obstacle, 0.3)[..., None]
    return grid, u


def kinematic_first_capture(s: PoreScene, n_lines=400, x0=3.0, dt=0.01):
    """The earliest V_inj = U t / pore_start at which a force-free particle released at
    x0 (default: the downstream edge of the injection slab [a, 3a]) on one of ``n_lines``
    evenly spaced y reaches a wall (gap < ``capture_gap``), carried by the particle-free
    flow (:func:`empty_pore_flow`, Darcy or Stokes; it does not vary in z); and the share of
    those lines that end on a wall. The first capture of a dilute adhesive run cannot come
    much earlier: it is the transit along the fastest trajectory that ends on the
    obstacles (near a pore corner). Forward Euler on the interpolated velocity."""
    grid, u = empty_pore_flow(s)
    wall = pore_walls(s)[0]
    hi = jnp.asarray([s.length, s.width, s.depth])
    ys = (np.arange(n_lines) + 0.5) * s.width / n_lines
    p0 = jnp.asarray(np.stack([np.full(n_lines, x0), ys, np.full(n_lines, 0.5 * s.depth)], 1))
    n_steps = int(3.0 * s.length / (s.velocity * dt))

    @jax.jit
    def run(p0):
        def body(c, _):
            p, tc, t = c
            q = p + dt * darcy.interpolate_velocity(u, jnp.clip(p, 0.0, hi[None, :]), grid)
            q = q.at[:, 1].set(jnp.mod(q[:, 1], s.width))
            hit = (wall.distance(q)[0] - 1.0 < s.capture_gap) & (tc < 0) & (q[:, 0] < s.length)
            tc = jnp.where(hit, t + dt, tc)
            return (jnp.where((tc >= 0)[:, None], p, q), tc, t + dt), None
        (_, tc, _), _ = jax.lax.scan(body, (p0, -jnp.ones(n_lines, p0.dtype), 0.0), None, length=n_steps)
        return tc

    tc = np.asarray(run(p0))
    hit = tc > 0
    v = float(s.velocity * tc[hit].min() / s.pore_start) if hit.any() else None
    return v, float(hit.mean())


def _single(s, pos0, t_max):
    n_steps = int(t_max / s.dt)
    # the runner is compiled once per scene up to F_pw (which enters as a traced number):
    # a bisection on F_pw (critical_wall_repulsion, fitted_force_scale) then reuses it
    key = PoreScene(**{**asdict(s), "f_pw": 1.0, "f_pp": 0.0, "force_scale": s.f_h()})
    pos0 = jnp.asarray(pos0)
    st = _single_runner(key, n_steps)(pos0, jnp.asarray(s.f_pw, pos0.dtype))
    x = float(st.position[0, 0])
    return bool(x > s.pore_start + s.pore_length + 1.0 and not bool(st.fixed[0])), x


@lru_cache(maxsize=8)
def _single_runner(s: PoreScene, n_steps: int):
    """jit(run(pos0, f_pw)) for one particle in the empty pore of ``s``: the wall force is
    the F_pw-free part (van der Waals, non-overlap) plus F_pw times the EDL force at
    F_pw = 1 F_h (Agbangla et al. (2014) eq 13 is linear in eps psi^2 = F_pw F_h, the shift too)."""
    _, wall0, _ = _pair_force_fns(PoreScene(**{**asdict(s), "f_pw": 0.0}))
    _, wall1, rng_ = _pair_force_fns(s)
    walls = pore_walls(s)
    box = (s.length + 20.0, s.width, s.depth)
    grid, u = empty_pore_flow(s)

    def fluid_velocity(x, ug):
        inside = (x[:, 0] >= 0) & (x[:, 0] <= s.length)
        v = darcy.interpolate_velocity(ug, jnp.clip(x, 0.0, jnp.asarray([s.length, s.width, s.depth])[None, :]),
                                       grid)
        # beyond the outlet the particle is at rest (no wrap-around into the inlet)
        return jnp.where(inside[:, None], v, 0.0)

    parts = dem.make_particles(jnp.full(1, 1.0), 1.0)
    _, shift = dem.make_space(jnp.asarray(box))
    nbrs = jnp.ones((1, 0), jnp.int32)  # one particle: no neighbour slots

    @jax.jit
    def run(pos0, f_pw):
        def wall(h, ri):
            w0 = wall0(h, ri)
            return w0 + f_pw * (wall1(h, ri) - w0)

        field_ = dem.ForceField(contact=dem.ContactLaw("hooke", stiffness=1e3, restitution=1.0), walls=walls,
                                pair_force=None, wall_force=wall, range=rng_,
                                drag=dem.Drag(viscosity=1.0, fluid_velocity=fluid_velocity))
        _, step = dem.overdamped(field_, box, shift, parts, s.dt, max_step=0.05, stick_gap=s.capture_gap)
        st = dem.init_state(pos0, nbrs, len(walls), fluid=u)
        return jax.lax.fori_loop(0, n_steps, lambda i, c: step(c), st)

    return run


def fitted_force_scale(s: PoreScene, u_mid=1.25, f_target=30.0, base=0.065):
    """F_h / (6 pi mu a U_ref) that puts Agbangla et al. (2014) sec. 4.3 in the scene's fluid with its
    EDL law: the critical F_pw on the pore axis at U = ``u_mid`` (between the paper's stop
    at U = 1 and pass at 1.5) equals ``f_target`` F_h. Every non-hydrodynamic force of the
    scene (van der Waals A_h = F_h a / 125, the EDL prefactor F_pw F_h, the non-overlap
    F0 = F_h) is proportional to F_h and the drag is not, so the critical F_pw times F_h
    is a constant of the flow and the EDL law: one bisection at ``base`` fixes it
    (critical F_pw (base) x base / f_target). Cached per fluid, EDL law and geometry."""
    keep = {k: v for k, v in asdict(s).items() if k in _FIT_FIELDS}
    return _fitted_force_scale(tuple(sorted(keep.items())), float(u_mid), float(f_target), float(base))


# the scene fields a single-particle passage depends on (the fit's cache key)
_FIT_FIELDS = ("length", "width", "depth", "pore_width", "pore_start", "pore_length", "hamaker_over_a", "vdw_range",
               "debye_length", "edl_range", "edl_shift", "capture_gap", "dt", "grid_spacing", "fluid")


@lru_cache(maxsize=16)
def _fitted_force_scale(key, u_mid, f_target, base):
    s = PoreScene(**dict(key), velocity=u_mid, force_scale=base).validate()
    hi = 200.0
    while single_particle_passage(PoreScene(**{**asdict(s), "f_pw": hi}))[0]:
        hi *= 2.0
        if hi > 1e5:
            raise ValueError(f"no F_pw up to 1e5 F_h stops a particle at U = {u_mid} with debye_length = "
                             f"{s.debye_length}, edl_range = {s.edl_range}: the fit of the force scale fails")
    return critical_wall_repulsion(s, hi=hi, iters=12) * base / f_target


def critical_wall_repulsion(s: PoreScene, lo=0.0, hi=None, iters=10):
    """Smallest F_pw (units of F_h) that stops a single particle on the pore axis at
    the scene's velocity, by bisection on :func:`single_particle_passage`."""
    hi = hi if hi is not None else 200.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        passed, _ = single_particle_passage(PoreScene(**{**asdict(s), "f_pw": mid}))
        lo, hi = (mid, hi) if passed else (lo, mid)
    return 0.5 * (lo + hi)
