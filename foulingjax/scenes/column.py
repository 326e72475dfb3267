"""Packed-bed column scene (``foulingjax run column``): single-collector efficiency,
attachment efficiency and breakthrough plateau per ionic strength.

Model level (the least the observable needs): transport by the Tufenkji-Elimelech
correlation for eta_0 (favourable, no fitted parameter; a trajectory model in the Happel
cell is not needed for a clean-bed plateau), attachment by the energy balance on a rough
collector (Henry's perspective: alpha = E_rough[exp(-E_b/kT)], exact count marginalisation), the
plateau by clean-bed filtration C/C0 = exp(-(3/2)(1 - f) L alpha eta_0 / d_c).

Built-in default: 1.1 um carboxylate latex (1055 kg/m^3) in 510 um glass beads, porosity
0.375, column 0.20 m, pore velocity 4 m/day, 6/20/50 mM, T = 298.2 K, viscosity
9.8e-4 Pa s, A = 7.17e-21 J (the Li columns' conditions, calibration/data README), zeta
potentials measured by Johnson et al. (2018, Table SI-1) at those ionic strengths
(latex -64/-50/-40 mV, glass -70/-51/-38 mV; the file
calibration/data/johnson2018_zeta_potentials.csv carries their provenance), roughness
R_asp = 30 nm at S_cov = 3 % (the start point of calibration/li_glass.toml).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax

from ..constants import to_kT
from ..checks import check_output
from ..deposition import column_c_c0, log_attachment_efficiency_rough, tufenkji_elimelech_eta0
from ..declare import param, validate
from ..simulation import SceneResult
from ..interactions.dlvo import EDL_LAWS, VDW_LAWS, DLVOModel, DLVOParams, find_barrier
from ..roughness import Roughness, make_draws, mean_asperity_count, poisson_cap

__all__ = ["ColumnScene", "run_column", "attachment_curve", "MEASURED_ZETAS_GLASS"]

# Johnson et al. 2018, Table SI-1 (via calibration/data/johnson2018_zeta_potentials.csv)
MEASURED_ZETAS_GLASS = {6.0: (-64.0, -70.0), 20.0: (-50.0, -51.0), 50.0: (-40.0, -38.0)}


@dataclass(frozen=True)
class ColumnScene:
    """Conditions of the packed-bed column scene (defaults: the Li et al. (2004)
    glass-bead columns, module docstring).

    Attributes:
        colloid_diameter: colloid diameter d_p, m.
        collector_diameter: collector (glass bead) diameter d_c, m.
        porosity: bed porosity f, in (0, 1).
        velocity: pore (interstitial) velocity, m/day.
        ionic_strength: ionic strengths of the runs, mM (= mol/m^3).
        zeta_colloid: colloid zeta potentials, mV, one value or one per ionic strength
            (None: the measured table :data:`MEASURED_ZETAS_GLASS`).
        zeta_collector: collector zeta potentials, mV, as ``zeta_colloid``.
        hamaker: Hamaker constant colloid-water-collector, J.
        length: column length L, m.
        particle_density: colloid density, kg/m^3.
        fluid_density: water density, kg/m^3.
        viscosity: dynamic viscosity, Pa s.
        temperature: temperature, K.
        asperity_radius: asperity radius of the rough collector, m (None: smooth only).
        coverage: asperity coverage S_cov in [0, 1) (None together with ``asperity_radius``).
        vdw: van der Waals law (:data:`foulingjax.interactions.dlvo.VDW_LAWS`).
        edl: double-layer law (:data:`foulingjax.interactions.dlvo.EDL_LAWS`).
        realizations: surface draws per asperity count.
        n_window: number of asperity counts marginalised.
        points: separations per barrier scan.
        seed: PRNG seed of the surface draws.
    """

    colloid_diameter: float = param(1.1e-6, unit="m", range="(0, 1e-3]", help="colloid diameter")
    collector_diameter: float = param(5.1e-4, unit="m", range="(0, 0.1]", help="collector diameter")
    porosity: float = param(0.375, range="(0, 1)", help="bed porosity")
    velocity: float = param(4.0, unit="m/day", range="(0, 1e4]", help="pore velocity")
    ionic_strength: tuple = param((6.0, 20.0, 50.0), unit="mM", range="(0, 1000]", help="ionic strength")
    zeta_colloid: tuple | None = param(None, unit="mV", range="[-300, 300]",
                                       help="colloid zeta, one or one per ionic strength; None: the measured table")
    zeta_collector: tuple | None = param(None, unit="mV", range="[-300, 300]",
                                         help="collector zeta, one or one per ionic strength")
    hamaker: float = param(7.17e-21, unit="J", range="(0, 1e-18]", help="Hamaker constant")
    length: float = param(0.20, unit="m", range="(0, 100]", help="column length")
    particle_density: float = param(1055.0, unit="kg/m^3", range="(0, 1e5]", help="colloid density")
    fluid_density: float = param(998.0, unit="kg/m^3", range="(0, 1e5]", help="water density")
    viscosity: float = param(9.8e-4, unit="Pa s", range="(0, 10]", help="water viscosity")
    temperature: float = param(298.2, unit="K", range="(0, 1000]", help="temperature")
    asperity_radius: float | None = param(30e-9, unit="m", range="(0, 1e-5]",
                                          help="collector asperity radius (None or --smooth: smooth)")
    coverage: float | None = param(0.03, range="[0, 1)", help="asperity coverage, fraction")
    vdw: str = param("gregory", choices=VDW_LAWS, help="van der Waals law")
    edl: str = param("hhf", choices=EDL_LAWS, help="double-layer law")
    realizations: int = param(8, range="[1, 100000]", static=True, help="surface draws per asperity count")
    n_window: int = param(80, range="[1, 10000]", static=True, cli=False, help="asperity counts marginalised")
    points: int = param(160, range="[10, 100000]", static=True, cli=False, help="separations per barrier scan")
    seed: int = param(0, range="[0, 4294967295]", static=True, help="random seed of the surface draws")

    def validate(self):
        """Check the conditions before any computation.

        Returns:
            The scene itself, unchanged.

        Raises:
            ValueError: on a non-positive or non-finite dimensional input, a porosity
                outside (0, 1), an ionic strength outside (0, 1000] mM, zeta potentials of
                the wrong count or outside [-300, 300] mV, an ionic strength without
                measured zeta potentials when these are not given, an asperity radius
                without a coverage (or the reverse), a coverage outside [0, 1) or an
                unknown vdW/EDL law.
        """
        validate(self)
        for n in ("zeta_colloid", "zeta_collector"):
            z = getattr(self, n)
            if z is not None and len(z) not in (1, len(self.ionic_strength)):
                raise ValueError(f"{n} must have one value or one per ionic strength "
                                 f"({len(self.ionic_strength)}); got {len(z)}")
        if (self.zeta_colloid is None or self.zeta_collector is None):
            missing = [i for i in self.ionic_strength if i not in MEASURED_ZETAS_GLASS]
            if missing:
                raise ValueError(f"no measured zeta potentials at {missing} mM (the table has "
                                 f"{sorted(MEASURED_ZETAS_GLASS)} mM for latex on glass); give "
                                 "--zeta-colloid and --zeta-collector")
        if (self.asperity_radius is None) != (self.coverage is None):
            raise ValueError("asperity_radius and coverage go together")
        return self

    def zetas(self):
        """Zeta potentials per ionic strength: the given values (one shared value or one
        per ionic strength), else the measured table :data:`MEASURED_ZETAS_GLASS`.

        Returns:
            A list of (zeta_colloid, zeta_collector) pairs in mV, one per ionic strength.
        """
        out = []
        for k, i in enumerate(self.ionic_strength):
            zc = (self.zeta_colloid[k if len(self.zeta_colloid) > 1 else 0] if self.zeta_colloid
                  else MEASURED_ZETAS_GLASS[i][0])
            zs = (self.zeta_collector[k if len(self.zeta_collector) > 1 else 0] if self.zeta_collector
                  else MEASURED_ZETAS_GLASS[i][1])
            out.append((float(zc), float(zs)))
        return out


def attachment_curve(params, model, asperity_radius, coverage, realizations=8, n_window=80,
                     points=160, seed=0, progress=None, radius_spread=0.0):
    """alpha on a rough surface (exact count marginalisation, log-sum-exp so it never
    underflows to a NaN gradient), alpha = exp(-E_b/kT) on the smooth surface and the
    smooth barrier, for a list of DLVOParams (one shared set of draws: common random
    numbers along the curve). ``asperity_radius=None``: smooth only."""
    out = {"alpha": [], "alpha_smooth": [], "barrier_smooth_kT": []}
    rough = None
    if asperity_radius is not None:
        rough = Roughness(asperity_radius, coverage, radius_spread)
        lam = max(float(mean_asperity_count(p, rough)) for p in params)
        K = max(poisson_cap(lam, 1e-7), n_window)
        draws = make_draws(jax.random.PRNGKey(seed), (K + 1, realizations, max(K, 1)))
        lalpha = jax.jit(lambda p: log_attachment_efficiency_rough(p, rough, model, draws, n_window, points))
    for k, p in enumerate(params):
        eb = float(to_kT(find_barrier(p, model).barrier, p.temperature))
        out["barrier_smooth_kT"].append(eb)
        out["alpha_smooth"].append(math.exp(-eb))
        out["alpha"].append(math.exp(float(lalpha(p))) if rough is not None else math.exp(-eb))
        for key in ("alpha", "alpha_smooth"):
            check_output(f"attachment efficiency {key} at {float(p.ionic_strength):g} mM", out[key][-1], "[0, 1]")
        if progress:
            progress(k + 1, len(params))
    return out


def run_column(scene: ColumnScene, progress=None):
    """Per ionic strength: eta0 (and its D/I/G parts), alpha on the smooth and the rough
    collector, the smooth barrier, and the plateau C/C0 (rough).

    Returns:
        :class:`ColumnResult` (lists per ionic strength: ``ionic_strength_mM``, ``eta0``,
        ``alpha``, ``alpha_smooth``, ``c_c0_plateau``, ``c_c0_plateau_smooth``,
        ``barrier_smooth_kT``, ``zeta_colloid_mV``, ``zeta_collector_mV``; ``eta_D``,
        ``eta_I``, ``eta_G``; ``conditions``).
    """
    scene.validate()
    model = DLVOModel(vdw=scene.vdw, edl=scene.edl)
    U = scene.porosity * scene.velocity / 86400.0
    eta = tufenkji_elimelech_eta0(scene.colloid_diameter, scene.collector_diameter, scene.porosity, U,
                                  scene.hamaker, scene.particle_density, scene.fluid_density,
                                  scene.viscosity, scene.temperature)
    eta0 = float(eta["eta0"])
    check_output("eta0", eta0, "[0, 1]", hint="the Tufenkji-Elimelech correlation, a regression, gives an "
                 f"efficiency above 1 at velocity = {scene.velocity:g} m/day: outside the range it was fitted on; "
                 "use a faster flow")
    params = [DLVOParams(radius=0.5 * scene.colloid_diameter, hamaker=scene.hamaker,
                         zeta_particle=1e-3 * zc, zeta_surface=1e-3 * zs, ionic_strength=float(i),
                         temperature=scene.temperature)
              for i, (zc, zs) in zip(scene.ionic_strength, scene.zetas())]
    rows = {"ionic_strength_mM": [], "eta0": [], "alpha": [], "alpha_smooth": [],
            "c_c0_plateau": [], "c_c0_plateau_smooth": [], "barrier_smooth_kT": [],
            "zeta_colloid_mV": [], "zeta_collector_mV": []}
    att = attachment_curve(params, model, scene.asperity_radius, scene.coverage, scene.realizations,
                           scene.n_window, scene.points, scene.seed, progress)
    for k, (p, (zc, zs)) in enumerate(zip(params, scene.zetas())):
        a, a_s, eb = att["alpha"][k], att["alpha_smooth"][k], att["barrier_smooth_kT"][k]
        rows["ionic_strength_mM"].append(float(p.ionic_strength))
        rows["eta0"].append(eta0)
        rows["alpha"].append(a)
        rows["alpha_smooth"].append(a_s)
        rows["barrier_smooth_kT"].append(eb)
        rows["c_c0_plateau"].append(float(column_c_c0(a, eta0, scene.porosity, scene.length,
                                                      scene.collector_diameter)))
        rows["c_c0_plateau_smooth"].append(float(column_c_c0(a_s, eta0, scene.porosity, scene.length,
                                                             scene.collector_diameter)))
        for key in ("c_c0_plateau", "c_c0_plateau_smooth"):
            check_output(f"{key} at {float(p.ionic_strength):g} mM", rows[key][-1], "[0, 1]")
        rows["zeta_colloid_mV"].append(zc)
        rows["zeta_collector_mV"].append(zs)
    rows["eta_D"], rows["eta_I"], rows["eta_G"] = (float(eta["eta_D"]), float(eta["eta_I"]),
                                                   float(eta["eta_G"]))
    rows["conditions"] = dataclasses.asdict(scene)
    rows["warnings"] = energy_balance_warnings(rows["ionic_strength_mM"], rows["barrier_smooth_kT"])
    return ColumnResult(rows)


#: Below this smooth-surface barrier (kT) the energy-balance criterion is outside the
#: barrier-limited regime it describes, and the result carries a warning.
ENERGY_BALANCE_MIN_KT = 2.0


def energy_balance_warnings(ionic_strength_mM, barrier_kT):
    """Warnings for the conditions where the energy-balance criterion alpha = exp(-E_b/kT)
    is used with a barrier between 0 and :data:`ENERGY_BALANCE_MIN_KT`: there attachment
    is nearly transport-limited and the criterion's barrier dependence (checked against
    Brownian dynamics for 4-10 kT on the validation page) does not hold.

    Returns:
        A list of one-line messages (empty when every barrier is 0 or at least 2 kT).
    """
    return [f"at {i:g} mM the smooth-surface barrier is {b:.2g} kT, below {ENERGY_BALANCE_MIN_KT:g} kT: the "
            "energy-balance criterion exp(-E_b/kT) is used outside the barrier-limited regime it describes"
            for i, b in zip(ionic_strength_mM, barrier_kT) if 0.0 < b < ENERGY_BALANCE_MIN_KT]


class ColumnResult(SceneResult):
    """Result of :func:`run_column` (a dict; see there for the keys), with ``curves``
    added where breakthrough curves and retention profiles were predicted."""

    KEYS = ("ionic_strength_mM", "eta0", "alpha", "c_c0_plateau", "alpha_smooth", "c_c0_plateau_smooth",
            "barrier_smooth_kT", "zeta_colloid_mV", "zeta_collector_mV", "eta_D", "eta_I", "eta_G", "conditions",
            "wall_time_s", "warnings")

    def contract(self, result_file=None, plot=None):
        """The JSON record of ``foulingjax run column --json``."""
        return ({k: self[k] for k in self.KEYS} | {"result_file": result_file, "plot": plot or None}
                | ({"curves": self["curves"]} if "curves" in self else {}))

    def h5_tree(self):
        """The HDF5 tree (None in the conditions as an HDF5 null attribute)."""
        return {**{k: v for k, v in self.items() if k != "conditions"}, "conditions": dict(self["conditions"])}

    def summary(self, result_file=None, plot=None):
        """The text report of the command line, as a list of lines."""
        c = self["conditions"]
        lines = [f"column: d_p = {c['colloid_diameter']:.3g} m, d_c = {c['collector_diameter']:.3g} m, "
                 f"porosity {c['porosity']}, v = {c['velocity']} m/day, L = {c['length']} m; eta0 = "
                 f"{self['eta0'][0]:.4g} (D {self['eta_D']:.3g}, I {self['eta_I']:.3g}, G {self['eta_G']:.3g})",
                 f"  {'IS (mM)':>8s} {'alpha':>11s} {'alpha smooth':>13s} {'barrier kT':>11s} {'C/C0':>9s}"]
        for i in range(len(self["alpha"])):
            lines.append(f"  {self['ionic_strength_mM'][i]:8.3g} {self['alpha'][i]:11.4g} "
                         f"{self['alpha_smooth'][i]:13.4g} {self['barrier_smooth_kT'][i]:11.4g} "
                         f"{self['c_c0_plateau'][i]:9.4g}")
        if result_file:
            lines.append(f"  wrote {result_file}" + (f" and {plot}" if plot else "")
                         + f" ({self['wall_time_s']:.1f} s)")
        return lines

    def _plot(self, path):
        """alpha against ionic strength (rough and smooth); with ``curves`` also
        PATH_curves.png (BTEC and RP per ionic strength)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        from ..io import atomic_savefig
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.semilogy(self["ionic_strength_mM"], self["alpha"], "o-", label="rough collector")
        ax.semilogy(self["ionic_strength_mM"], np.maximum(self["alpha_smooth"], 1e-300), "s--",
                    label="smooth collector")
        ax.set_xlabel("ionic strength (mM)")
        ax.set_ylabel("attachment efficiency alpha")
        ax.legend()
        fig.tight_layout()
        atomic_savefig(fig, path)
        plt.close(fig)
        if "curves" in self:
            fig, (b1, b2) = plt.subplots(1, 2, figsize=(9, 3.6))
            for rec in self["curves"]:
                lg = [np.nan if x is None else x for x in rec["btec"]["log10_c_c0"]]
                b1.plot(rec["btec"]["pore_volumes"], lg, label=f"{rec['IS_mM']:g} mM")
                b2.plot(np.array(rec["rp"]["depth_m"]) * 100, rec["rp"]["log10_retained_per_segment"], "o-")
            b1.set_ylim(-6, 0.2)
            b1.set_xlabel("pore volumes")
            b1.set_ylabel("log10 C/C0")
            b1.legend(fontsize=8)
            b2.set_xlabel("depth (cm)")
            b2.set_ylabel("log10 retained per 2-cm segment")
            fig.tight_layout()
            atomic_savefig(fig, str(path).rsplit(".", 1)[0] + "_curves.png")
            plt.close(fig)
        return path
