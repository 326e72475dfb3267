"""Aggregation and wall deposition of adhesive microparticles in a cylindrical
microchannel (``foulingjax run microchannel``), the JKR microchannel study case A.1, reduced.

Model level: inertial DEM (velocity Verlet, :func:`foulingjax.dem.velocity_verlet`) of
rigid spheres on jax-md neighbour lists, JKR adhesive contacts between particles
(the JKR microchannel study eqs 6-10, hysteresis kept per pair), Stokes drag from the one-way-coupled
Poiseuille flow u(r) = 2 u_avg (1 - r^2 / R^2) (the JKR microchannel study case A is one-way coupled),
and the paper's "freeze" rule: a particle touching the channel wall stays there.
Rotation, sliding and rolling are neglected as in the JKR microchannel study (its eq 1 only).

Case A.1 of the JKR microchannel study: d = 10 um, rho_p = rho_f = 1000 kg/m^3, mu = 1e-3 Pa s,
u_avg = 2.91 mm/s, 3D volume fraction 0.05, adhesion parameter 15. The paper does not
define its adhesion parameter in the surviving text; here it is taken as
Ad = gamma / (rho_f u_avg^2 d) (Marshall 2007's form), giving gamma = 1.27e-6 J/m^2.
Reduced for a quick default run: channel radius 30 um and length 0.3 mm (the paper's
are 125 um and 2 mm) and Young's modulus 1 MPa instead of 1 GPa: the JKR pull-off
force 3 pi gamma R does not depend on E, while the contact time, which sets the time
step, grows as E^(-1/3)... a standard DEM speed-up whose effect on the aggregates is not
checked here.

The channel permeability k/k0 is a diagnostic: the deposit's solid fraction on a grid
inside the tube, Kozeny-Carman cells, the Darcy solve of :mod:`foulingjax.dem.darcy`
(the flow the particles see stays the analytic Poiseuille one, as in the paper's one-way
case).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import dem
from .. import simulation as sim
from ..declare import param, validate
from ..dem import darcy
from ..interactions import contact as ck

__all__ = ["MicrochannelScene", "MicrochannelResult", "run_microchannel"]


@dataclass(frozen=True)
class MicrochannelScene:
    """Case A.1 of the JKR microchannel study, reduced (module docstring). SI units."""

    particle_diameter: float = param(10e-6, unit="m", range="(0, 1e-3]", help="particle diameter d")
    density: float = param(1000.0, unit="kg/m^3", range="(0, 1e5]", help="particle density")
    fluid_density: float = param(1000.0, unit="kg/m^3", range="(0, 1e5]", help="fluid density rho_f")
    viscosity: float = param(1e-3, unit="Pa s", range="(0, 10]", help="fluid dynamic viscosity")
    mean_velocity: float = param(2.91e-3, unit="m/s", range="(0, 10]", aliases=("--velocity",),
                                 help="mean fluid velocity u_avg")
    volume_fraction: float = param(0.05, range="(0, 0.3]", help="inlet volume fraction")
    adhesion_parameter: float = param(15.0, range="[0, 1e6]",
                                      help="Ad = gamma / (rho_f u_avg^2 d) (15: case A.1)")
    youngs_modulus: float = param(1e6, unit="Pa", range="(0, 1e12]", help="Young's modulus (1 MPa: reduced)")
    poisson_ratio: float = param(0.3, range="[0, 0.5)", help="Poisson's ratio")
    restitution: float = param(0.5, range="(0, 1]", help="normal restitution coefficient")
    channel_radius: float = param(30e-6, unit="m", range="(0, 0.1]", help="channel radius")
    channel_length: float = param(0.3e-3, unit="m", range="(0, 1]", help="channel length")
    n_max: int = param(150, range="[2, 20000]", static=True, help="particle buffer capacity")
    v_inj_max: float = param(0.5, range="(0, 1e4]", help="stop after this many channel volumes (u_avg t / L)")
    dt_fraction: float = param(0.1, range="(0, 1]",
                               help="time step over the JKR contact time (stable up to 0.1)")
    seed: int = param(0, range="[0, 4294967295]", static=True, help="random seed of the injection")
    snapshots: int = param(4, range="[0, 1000]", static=True, help="position snapshots stored")

    def validate(self):
        """Check every field (ranges above) and the stability limits; returns self."""
        if isinstance(self.dt_fraction, float) and math.isfinite(self.dt_fraction) and self.dt_fraction > 0.1:
            raise dem.StabilityError(
                f"dt_fraction = {self.dt_fraction} of the contact time exceeds the limit 0.1 "
                "(velocity Verlet needs >= 10 steps per JKR contact)")
        validate(self)
        if self.channel_radius < 2 * self.particle_diameter:
            raise ValueError(f"channel_radius must be at least two particle diameters "
                             f"({2 * self.particle_diameter:.3g} m); got {self.channel_radius!r}")
        return self


def _clusters(n, bonds):
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in bonds:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[ri] = rj
    return [find(i) for i in range(n)]


def run_microchannel(s: MicrochannelScene, progress=None):
    """Run the microchannel scene on the simulation layer
    (:func:`foulingjax.simulation.simulate`).

    Args:
        s: the :class:`MicrochannelScene` (SI units).
        progress: optional ``progress(done, total)`` callback.

    Returns:
        :class:`MicrochannelResult`: series against the injected channel volumes
        (``v_inj``, ``n_attached``, ``n_in_channel``, ``k_over_k0``, ``n_bonds``), the
        coordination and aggregate-size histograms, snapshots and run statistics.

    Raises:
        StabilityError: when the velocity-Verlet step (``dt_fraction`` of the JKR contact
            time) exceeds the particle relaxation time.
    """
    s.validate()
    t0 = time.perf_counter()
    a = 0.5 * s.particle_diameter
    R, L = s.channel_radius, s.channel_length
    n = s.n_max
    gamma = s.adhesion_parameter * s.fluid_density * s.mean_velocity**2 * s.particle_diameter
    e_star = s.youngs_modulus / (2.0 * (1.0 - s.poisson_ratio**2))
    law = dem.ContactLaw("jkr", modulus=e_star, surface_energy=gamma, restitution=s.restitution)
    parts = dem.make_particles(jnp.full(n, a), s.density)
    m = float(parts.mass[0])
    tc = dem.contact_time(law, a / 2, m / 2)
    dt = s.dt_fraction * tc
    tau_p = m / (6 * math.pi * s.viscosity * a)
    sim.check_step_limits(dt, {"particle relaxation time": (tau_p, 1.0)}, "microchannel")
    # the channel axis is x, centred in a periodic box with room for the reservoir
    dc = float(ck.jkr_critical_overlap(gamma, a / 2, e_star))
    cutoff = 2 * a + 2 * dc
    skin = 0.5 * a
    spacing = cutoff + skin + 0.5 * a
    side = 2 * R + 2 * spacing
    park, x_last = sim.park_lattice(n, L + spacing, side, side, spacing, pitch=spacing)
    box = (x_last + spacing, side, side)
    c = 0.5 * side
    walls = (dem.CylinderChannel(R, axis=0, center=(c, c)),)

    def fluid_velocity(x, _):
        r2 = (x[:, 1] - c) ** 2 + (x[:, 2] - c) ** 2
        u = 2.0 * s.mean_velocity * jnp.maximum(1.0 - r2 / R**2, 0.0)
        inside = x[:, 0] <= L
        return jnp.stack([jnp.where(inside, u, 0.0), 0.0 * u, 0.0 * u], 1)

    field_ = dem.ForceField(contact=law, walls=walls,
                            drag=dem.Drag(viscosity=s.viscosity, fluid_velocity=fluid_velocity))
    disp, shift = dem.make_space(jnp.asarray(box))
    nfn = dem.make_neighbor_fn(disp, box, cutoff, skin, capacity_multiplier=2.0)
    pos0 = jnp.asarray(park)
    nbrs = nfn.allocate(pos0)
    st = dem.init_state(pos0, nbrs, 1, active=jnp.zeros(n, bool))
    init, step = dem.velocity_verlet(field_, box, shift, parts, dt, freeze_on_wall=True)
    # a block spans ~ the time the fastest particle needs to move skin/4
    block = int(max(10, min(2000, 0.25 * skin / (2 * s.mean_velocity * dt))))
    system = sim.ParticleSystem(dem.make_runner(step, nfn, box, block), nfn, dt, block, reinit=init,
                                label="microchannel")

    # diagnostic Darcy grid over the tube's bounding box
    ng = max(4, int(round(2 * R / (2 * a))))
    nx = max(4, int(round(L / (2 * a))))
    grid = darcy.DarcyGrid((nx, ng, ng), (L, 2 * R, 2 * R), axis=0, periodic=(False, False, False))
    cy = (np.arange(ng) + 0.5) * 2 * R / ng - R
    outside = (cy[:, None] ** 2 + cy[None, :] ** 2 > R**2).astype(float)
    outside = jnp.asarray(np.broadcast_to(outside[None], grid.shape))
    vol = 4.0 / 3.0 * math.pi * a**3
    k_open = R**2 / 8.0  # Poiseuille permeability of the tube

    @jax.jit
    def perm_ratio(pos, mask):
        shifted = pos - jnp.asarray([0.0, c - R, c - R])[None, :]
        phi = darcy.solid_fraction_cic(shifted, vol * jnp.ones(n), grid, mask=mask)
        perm = darcy.cell_permeability(jnp.clip(phi, 0, 1), 2 * a, k_open)
        perm = jnp.where(outside > 0, 1e-8 * k_open, perm)
        return darcy.darcy_solve(perm, grid, viscosity=s.viscosity, tol=1e-8).permeability

    k0 = float(perm_ratio(pos0, jnp.zeros(n)))

    def sample(rng):
        r = (R - 1.05 * a) * math.sqrt(rng.uniform())
        th = rng.uniform(0, 2 * math.pi)
        return (np.array([1.05 * a, c + r * math.cos(th), c + r * math.sin(th)]),
                np.array([2 * s.mean_velocity * (1 - r**2 / R**2), 0.0, 0.0]))

    injection = sim.Injection(vol / (s.volume_fraction * math.pi * (R - a) ** 2 * s.mean_velocity), sample,
                              2.05 * a, tries=50, patience=50)
    t_end = s.v_inj_max * L / s.mean_velocity

    def v_inj(st_, info):
        return s.mean_velocity * info["t"] / L

    def fixed_of(st_):
        return np.asarray(st_.fixed) & np.asarray(st_.active)

    series = sim.SaveSeries({
        "v_inj": v_inj, "n_attached": lambda st_, info: int(fixed_of(st_).sum()),
        "n_in_channel": lambda st_, info: int(np.asarray(st_.active).sum()),
        "k_over_k0": lambda st_, info: float(perm_ratio(st_.position, jnp.asarray(fixed_of(st_), float))) / k0,
        "n_bonds": lambda st_, info: int(np.asarray(st_.touching).sum()) // 2,
        "n_injected": lambda st_, info: info["n_injected"], "n_left": lambda st_, info: info["n_left"]})
    snapshots = sim.SaveAt(
        list(np.linspace(0, t_end, s.snapshots + 1)[1:]) if s.snapshots else [],
        {"positions": lambda st_, info: np.where(np.asarray(st_.active)[:, None], np.asarray(st_.position), np.nan),
         "v_inj": v_inj})
    sol = sim.simulate(system, st, nbrs, t_end, events=(injection, sim.Outlet(L, park)),
                       save=(series, snapshots), rng=np.random.default_rng(s.seed), progress=progress)
    st = sol.state
    stop = {"t_end": "v_inj_max"}.get(sol.stop_reason, sol.stop_reason)
    snaps, snap_v = sol.saved["snapshots"]["positions"], sol.saved["snapshots"]["v_inj"]
    series = sol.series("series")
    act = np.asarray(st.active)
    idx = np.asarray(st.idx)
    touch = np.asarray(st.touching)
    bonds = [(i, int(j)) for i in range(n) for k, j in enumerate(idx[i]) if j < n and touch[i, k] and i < j]
    coord = np.bincount([b for bb in bonds for b in bb], minlength=n)[act]
    roots = _clusters(n, bonds)
    sizes = np.bincount(np.bincount([roots[i] for i in range(n) if act[i]]))[1:] if act.any() else np.zeros(0)
    kk = np.asarray(series["k_over_k0"])
    out = MicrochannelResult(series)
    out.update({
        "additional_resistance": 1.0 / np.maximum(kk, 1e-12) - 1.0,
        "coordination_histogram": np.bincount(coord, minlength=7)[:7] if len(coord) else np.zeros(7, int),
        "aggregate_size_histogram": sizes, "surface_energy_J_m2": gamma, "dt_s": dt,
        "channel_center_yz": np.asarray([c, c]),
        "contact_time_s": tc, "final_positions": np.where(act[:, None], np.asarray(st.position), np.nan),
        "final_fixed": np.asarray(st.fixed) & act, "snapshots": np.asarray(snaps) if snaps else np.zeros((0, n, 3)),
        "snapshot_v_inj": np.asarray(snap_v), "stop_reason": stop, "wall_time_s": time.perf_counter() - t0,
        "scene": asdict(s), "neighbor_reallocations": sol.reallocations,
    })
    out["mean_coordination"] = float(coord.mean()) if len(coord) else float("nan")
    out["deposit_porosity"] = float("nan")
    out["v_inj_first_capture"] = (float(out["v_inj"][np.argmax(out["n_attached"] > 0)])
                                  if (out["n_attached"] > 0).any() else None)
    if progress:
        progress(100, 100)
    return out


class MicrochannelResult(sim.DepositResult):
    """Result of :func:`run_microchannel` (a dict; see there for the keys);
    ``plot(path)`` draws the deposit and the series (:func:`plot_clogging`)."""

    def _plot(self, path, title="microchannel"):
        from .pore_clogging import plot_clogging
        res = dict(self, scene=dict(self["scene"], length=self["scene"]["channel_length"]))
        return plot_clogging(res, path, title=title)
