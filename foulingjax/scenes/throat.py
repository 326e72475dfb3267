"""Colloids with van der Waals attraction clogging a pore throat (``foulingjax run
throat``): the geometry and injection rates of Amir Hosseini & Tahmasebi (2023, CFD-DEM
with DLVO in a pore throat), composed on the simulation layer.

Model level: overdamped DEM (the particles' Stokes number is ~1e-8 at these rates, so
inertia is dropped) on jax-md neighbour lists; a linear contact spring against overlap;
the Hamaker sphere-sphere attraction of their eq. (6) in its dimensionally consistent
Derjaguin form, F = -A a_i a_j / (6 h^2 (a_i + a_j)) (Hamaker 1937), cut beyond
``vdw_cutoff`` and saturated below ``min_separation``; Stokes drag in the Darcy flow
of the empty channel (one-way coupling, as their CFD cells are coarser than the
particles); walls are contact only. There is no irreversible adhesion: a bond holds
while the attraction beats the drag, so the ratio A / (mu a^2 U) sets whether
aggregates survive the throat, which is the injection-rate effect the study reports.

Geometry (their Table 2, um): 300 before the throat, a throat 10 wide and 150 long,
200 after, in a channel 100 wide and 40 high; particles 6 um, density equal to the
fluid's (their Table 4), water (their Table 3); injection rates of cases 1-10 (their
Table 5, 0.12-1.2 um/s). The study gives neither the Hamaker constant, the cut-off,
nor the particle concentration: the defaults below (1e-20 J, 0.5 um, 1 %) are this
package's choices and are marked so. The default run shortens the lengths before,
inside and after the throat five-fold (``length_factor`` 0.2; the widths and the
particle-to-throat ratio 0.6 stay) so that it takes about a minute; ``--length-factor 1``
runs the full channel. Internally lengths are in particle radii, velocities in the
injection rate and forces in mu a U (the Darcy flow and the overdamped step are those
of the pore-clogging scene).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import dem
from .. import simulation as sim
from ..declare import param, validate
from ..errors import StabilityError
from ..dem import darcy

__all__ = ["ThroatScene", "ThroatResult", "INJECTION_RATES", "run_throat"]

# Amir Hosseini & Tahmasebi (2023), Table 5: injection rate of cases 1-10, um/s
INJECTION_RATES = (0.12, 0.18, 0.24, 0.30, 0.36, 0.42, 0.48, 0.54, 0.60, 1.2)
# the contact spring in units of mu U (overdamped: it only keeps the spheres apart)
CONTACT_STIFFNESS = 5e3


@dataclass(frozen=True)
class ThroatScene:
    """The pore-throat scene (SI at this interface)."""

    case: int = param(6, range="[1, 10]", static=True, help="injection-rate case of Table 5 (6: 0.42 um/s)")
    dlvo: bool = param(True, static=True, help="van der Waals attraction between particles (--no-dlvo: off)")
    particle_diameter: float = param(6e-6, unit="m", range="[1e-7, 1e-4]", help="particle diameter")
    viscosity: float = param(1e-3, unit="Pa s", range="(0, 10]", help="fluid dynamic viscosity")
    hamaker: float = param(1e-20, unit="J", range="[0, 1e-18]", help="Hamaker constant (package's choice)")
    vdw_cutoff: float = param(0.5e-6, unit="m", range="(0, 1e-5]", help="gap beyond which the attraction is cut "
                              "(package's choice)")
    min_separation: float = param(0.2e-6, unit="m", range="[1e-10, 1e-6]",
                                  help="gap below which the attraction saturates: sets the bond strength "
                                  "(package's choice; the explicit step needs it above a stability limit)")
    volume_fraction: float = param(0.01, range="(0, 0.2]", help="inlet volume fraction (package's choice)")
    length_factor: float = param(0.2, range="[0.05, 1]", static=True,
                                 help="lengths before, in and after the throat times this (1: Table 2)")
    injected_volumes: float = param(1.5, range="(0, 100]", help="run until this many channel volumes passed")
    n_max: int = param(400, range="[10, 20000]", static=True, help="particle buffer capacity")
    dt: float = param(0.004, unit="a/U", range="(0, 0.005]", help="largest time step in particle radii "
                      "over the injection rate (the throat's 10x faster flow moves 0.05 a per step at 0.005)")
    seed: int = param(0, range="[0, 4294967295]", static=True, help="random seed of the injection")

    def validate(self):
        """Check the declared ranges and the stability of the explicit overdamped step:
        dt |dF/dh| / (6 pi mu a) < 2 for the contact spring and for the attraction at
        ``min_separation`` (the stiffest point of the saturated well)."""
        validate(self)
        a = 0.5 * self.particle_diameter
        gamma = 6.0 * math.pi
        if self.dt * CONTACT_STIFFNESS / gamma >= 2.0:
            raise StabilityError(f"dt = {self.dt} a/U is too large for the contact spring: the limit is "
                                 f"{2.0 * gamma / CONTACT_STIFFNESS:.3g}")
        if self.dlvo and self.hamaker > 0:
            ham = self.hamaker / (self.viscosity * a**2 * self.velocity)
            h_min = (2.0 * ham * self.dt / (12.0 * 2.0 * gamma)) ** (1.0 / 3.0)
            if self.min_separation / a < h_min:
                raise StabilityError(
                    f"min_separation = {self.min_separation:.3g} m makes the attraction too stiff for the "
                    f"explicit step dt = {self.dt} a/U at this injection rate; the smallest stable value is "
                    f"{h_min * a:.3g} m (or lower dt)")
        return self

    @property
    def velocity(self):
        """The injection rate (m/s) of the case."""
        return INJECTION_RATES[self.case - 1] * 1e-6


def run_throat(s: ThroatScene, progress=None):
    """Run the throat scene; returns a :class:`ThroatResult` with the series
    ``v_inj`` (channel volumes), ``n_before``, ``n_throat``, ``n_after``,
    ``concentration_before_throat`` (share of the injected particles upstream of the
    throat), ``permeability_ratio`` (k/k0 with every particle in the channel as
    Kozeny-Carman solid) and ``clogged`` (k/k0 below 0.5 at the end)."""
    s.validate()
    a = 0.5 * s.particle_diameter
    lb, lt, la = (f * s.length_factor * 1e-6 / a for f in (300.0, 150.0, 200.0))
    wc, hc, wt = 100e-6 / a, 40e-6 / a, 10e-6 / a
    length = lb + lt + la
    ham = s.hamaker / (s.viscosity * a**2 * s.velocity) if s.dlvo else 0.0  # A / (mu a^2 U)
    h0, cut = s.min_separation / a, s.vdw_cutoff / a
    half = 0.5 * (wc - wt)
    throat = (dem.Box((lb, -1.0, -1.0), (lb + lt, half, hc + 1.0)),
              dem.Box((lb, wc - half, -1.0), (lb + lt, wc + 1.0, hc + 1.0)))
    walls = (dem.Plane((0, 0, 0), (0, 0, 1)), dem.Plane((0, 0, hc), (0, 0, -1)),
             dem.Plane((0, 0, 0), (0, 1, 0)), dem.Plane((0, wc, 0), (0, -1, 0))) + throat
    # the empty channel's Darcy flow, cells of one radius; interstitial velocity in U
    shape = tuple(max(3, int(round(x))) for x in (length, wc, hc))
    grid = darcy.DarcyGrid(shape, (length, wc, hc), axis=0, periodic=(False, False, False))
    cc = np.stack(np.meshgrid(*[(np.arange(m) + 0.5) * h for m, h in zip(shape, grid.spacing)], indexing="ij"), -1)
    sdf = np.min([np.asarray(w.distance(jnp.asarray(cc.reshape(-1, 3)))[0]) for w in throat], 0).reshape(shape)
    solid = jnp.asarray(np.clip(0.5 - sdf, 0.0, 1.0))

    @jax.jit
    def permeability(pos, mask):
        phi = jnp.clip(solid + darcy.solid_fraction_cic(pos, 4.0 / 3.0 * math.pi * jnp.ones(len(pos)), grid,
                                                        mask=mask, radii=jnp.ones(len(pos))), 0.0, 1.0)
        perm = jnp.where(solid > 0.99, 1e-8, darcy.cell_permeability(phi, 2.0, 1.0))
        r = darcy.darcy_solve(perm, grid, tol=1e-8)
        return r, jnp.maximum(1.0 - phi, 0.3)

    n = s.n_max
    r0, eps0 = permeability(jnp.zeros((n, 3)), jnp.zeros(n))
    u_grid = r0.velocity * (wc * hc / r0.flow_rate) / eps0[..., None]
    spacing = 2.0 + cut + 1.0
    park, x_last = sim.park_lattice(n, length + spacing, wc, hc, spacing)
    box = (x_last + spacing, wc + 2 * spacing, hc + 2 * spacing)

    def fluid_velocity(x, _):
        inside = x[:, 0] <= length
        u = darcy.interpolate_velocity(u_grid, jnp.clip(x, 0.0, jnp.asarray([length, wc, hc])[None, :]), grid)
        return jnp.where(inside[:, None], u, jnp.asarray([1.0, 0.0, 0.0])[None, :])

    def pair(h, ri, rj):  # Derjaguin Hamaker, cut at the cut-off, saturated at min_separation
        hh = jnp.maximum(h, h0)
        return jnp.where(h < cut, -ham * ri * rj / (6.0 * hh**2 * (ri + rj)), 0.0)

    field_ = dem.ForceField(contact=dem.ContactLaw("hooke", stiffness=CONTACT_STIFFNESS, restitution=1.0), walls=walls,
                            pair_force=pair if s.dlvo else None, range=cut,
                            drag=dem.Drag(viscosity=1.0, fluid_velocity=fluid_velocity))
    parts = dem.make_particles(jnp.ones(n), 1.0)
    disp, shift = dem.make_space(jnp.asarray(box))
    block = 20
    skin = 2.0 * 0.05 * block + 0.1
    nfn = dem.make_neighbor_fn(disp, box, 2.0 + cut, skin, capacity_multiplier=2.0)
    pos0 = jnp.asarray(park)
    nbrs = nfn.allocate(pos0, min_capacity=8)
    st = dem.init_state(pos0, nbrs, len(walls), active=jnp.zeros(n, bool))
    _, step = dem.overdamped(field_, box, shift, parts, s.dt, max_step=0.05)
    system = sim.ParticleSystem(dem.make_runner(step, nfn, box, block), nfn, s.dt, block, label="throat")
    injection = sim.Injection(4.0 / 3.0 * math.pi / (s.volume_fraction * wc * hc),
                              lambda rng: (np.array([rng.uniform(1, 3), rng.uniform(1, wc - 1),
                                                     rng.uniform(1, hc - 1)]), None), 2.05)

    def count(lo, hi):
        return lambda st_, info: int(np.sum(np.asarray(st_.active) & (np.asarray(st_.position[:, 0]) >= lo)
                                            & (np.asarray(st_.position[:, 0]) < hi)))

    def k_ratio(st_, info):
        return float(permeability(st_.position, st_.active.astype(st_.position.dtype))[0].flow_rate / r0.flow_rate)

    series = sim.SaveSeries({"v_inj": lambda st_, info: info["t"] / length, "n_before": count(-1, lb),
                             "n_throat": count(lb, lb + lt), "n_after": count(lb + lt, length + 1),
                             "n_injected": lambda st_, info: info["n_injected"],
                             "n_left": lambda st_, info: info["n_left"]})
    perm = sim.SaveEvery(10 * block * s.dt, {"v_inj": lambda st_, info: info["t"] / length,
                                             "k_over_k0": k_ratio}, name="permeability")
    sol = sim.simulate(system, st, nbrs, s.injected_volumes * length, events=(injection, sim.Outlet(length - 1, park)),
                       controller=sim.CapController(), save=(series, perm), rng=np.random.default_rng(s.seed),
                       progress=progress)
    rec = sol.series()
    k = np.asarray(sol.saved["permeability"]["k_over_k0"]) if sol.saved["permeability"]["k_over_k0"] else np.ones(1)
    out = ThroatResult(rec)
    out.update({
        "concentration_before_throat": rec["n_before"] / np.maximum(rec["n_injected"], 1),
        "permeability_v_inj": np.asarray(sol.saved["permeability"]["v_inj"]), "permeability_ratio": k,
        "clogged": bool(k[-1] < 0.5), "injection_rate_m_s": s.velocity,
        "attraction_over_drag": ham / (12.0 * h0**2) if s.dlvo else 0.0,
        "final_positions": np.where(np.asarray(sol.state.active)[:, None], np.asarray(sol.state.position) * a, np.nan),
        "stop_reason": {"t_end": "injected_volumes"}.get(sol.stop_reason, sol.stop_reason),
        "rejected_blocks": sol.rejected_blocks, "wall_time_s": sol.wall_time_s, "scene": asdict(s),
    })
    return out


class ThroatResult(sim.SceneResult):
    """Result of :func:`run_throat`; ``plot(path)`` draws the particle counts per region
    and k/k0 against the injected channel volumes."""

    def _plot(self, path, title="pore throat"):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..io import atomic_savefig
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        for k, lab in (("n_before", "before the throat"), ("n_throat", "in the throat"), ("n_after", "after")):
            ax1.plot(self["v_inj"], self[k], label=lab)
        ax1.set_xlabel("injected channel volumes")
        ax1.set_ylabel("particles")
        ax1.legend()
        ax2.plot(self["permeability_v_inj"], self["permeability_ratio"])
        ax2.set_xlabel("injected channel volumes")
        ax2.set_ylabel("k / k0")
        fig.suptitle(title)
        atomic_savefig(fig, path)
        plt.close(fig)
        return path
