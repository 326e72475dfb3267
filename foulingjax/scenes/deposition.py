"""Parallel-plate flow chamber deposition scene (``foulingjax run deposition``): the
deposition rate normalised by the perfect-sink rate vs ionic strength, smooth and rough.

Model level: transport by the perfect-sink Leveque (Smoluchowski-Levich) flux to the
lower plate at distance x from the inlet in the linear shear near the wall,
j0 = D c0 / (Gamma(4/3) (9 D x / G)^{1/3}) = 0.538 D c0 (G / (D x))^{1/3},
G = 3 V / b the wall shear rate of a slit of half-depth b and mean velocity V; attachment
by the energy balance of Henry's perspective (alpha = E_rough[exp(-E_b/kT)]), so that the flux is
j = alpha j0, the normalised deposition rate j / j0 = alpha and the Sherwood number
Sh = j a / (D c0). This holds where attachment, not transport, limits deposition (alpha
small); the flux-limited regime alpha -> 1 needs the Brownian-dynamics reference
(foulingjax.transport.brownian). Hydrodynamic retardation near the wall and gravity
are not in j0.

Built-in default: 0.8 um polystyrene onto PMMA (the Henry's perspective validation case, Sjollema
& Busscher 1990), ionic strength 1-100 mM; rough surface: asperities of 5-50 nm
covering 8 % (Henry's perspective), taken as log-normal radii with median sqrt(5 x 50) = 15.8 nm
and sigma = ln(10)/4, so that 95 % lie in 5-50 nm. The zeta potentials (PS -40 mV,
PMMA -20 mV, constant) and the Hamaker constant (1e-20 J) are illustrative values, not
measurements: the paper does not state them; give the measured ones as options. Wall
shear rate 15 1/s (the chamber of Meinders & Busscher 1995, in
calibration/data/abstract_quoted_values.csv), x = 3 cm.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..constants import BOLTZMANN, ROOM_TEMPERATURE
from ..declare import param, validate
from ..interactions.dlvo import EDL_LAWS, VDW_LAWS, DLVOModel, DLVOParams
from ..simulation import SceneResult
from .column import attachment_curve, energy_balance_warnings

__all__ = ["DepositionScene", "DepositionResult", "run_deposition", "leveque_flux"]


def leveque_flux(diffusivity, c0, shear_rate, x):
    """Perfect-sink flux (1/(m^2 s) for c0 in 1/m^3) to a wall in linear shear, Leveque:
    j0 = D c0 / (Gamma(4/3) (9 D x / G)^{1/3})."""
    return diffusivity * c0 / (math.gamma(4.0 / 3.0) * (9.0 * diffusivity * x / shear_rate) ** (1.0 / 3.0))


@dataclass(frozen=True)
class DepositionScene:
    """Conditions of the parallel-plate flow chamber scene (defaults: module docstring).

    Attributes:
        particle_diameter: particle diameter, m.
        ionic_strength: ionic strengths of the runs, mM (= mol/m^3).
        zeta_particle: particle zeta potential, mV.
        zeta_surface: collector-plate zeta potential, mV.
        hamaker: Hamaker constant particle-water-plate, J.
        shear_rate: wall shear rate G, 1/s.
        distance: distance x from the chamber inlet, m.
        concentration: particle number concentration c0, 1/m^3.
        temperature: temperature, K.
        viscosity: dynamic viscosity, Pa s.
        asperity_radius: median asperity radius, m (None: smooth only).
        radius_spread: sigma of ln r of the log-normal asperity radii, in [0, 2).
        coverage: asperity coverage S_cov in [0, 1) (None together with ``asperity_radius``).
        vdw: van der Waals law (:data:`foulingjax.interactions.dlvo.VDW_LAWS`).
        edl: double-layer law (:data:`foulingjax.interactions.dlvo.EDL_LAWS`).
        realizations: surface draws per asperity count.
        n_window: number of asperity counts marginalised.
        points: separations per barrier scan.
        seed: PRNG seed of the surface draws.
    """

    particle_diameter: float = param(0.8e-6, unit="m", range="(0, 1e-3]", help="particle diameter")
    ionic_strength: tuple = param((1.0, 3.0, 10.0, 30.0, 100.0), unit="mM", range="(0, 1000]",
                                  help="ionic strength")
    zeta_particle: float = param(-40.0, unit="mV", range="[-300, 300]", help="particle zeta (illustrative)")
    zeta_surface: float = param(-20.0, unit="mV", range="[-300, 300]", help="surface zeta (illustrative)")
    hamaker: float = param(1e-20, unit="J", range="(0, 1e-18]", help="Hamaker constant (illustrative)")
    shear_rate: float = param(15.0, unit="1/s", range="(0, 1e6]", help="wall shear rate")
    distance: float = param(0.03, unit="m", range="(0, 10]", help="distance from the chamber inlet")
    concentration: float = param(1e14, unit="1/m^3", range="(0, 1e25]", help="particle number concentration")
    temperature: float = param(ROOM_TEMPERATURE, unit="K", range="(0, 1000]", help="temperature")
    viscosity: float = param(8.9e-4, unit="Pa s", range="(0, 10]", help="viscosity")
    asperity_radius: float | None = param(15.8e-9, unit="m", range="(0, 1e-5]",
                                          help="median asperity radius (None or --smooth: smooth)")
    radius_spread: float = param(math.log(10.0) / 4.0, range="[0, 2)", help="sigma of ln asperity radius")
    coverage: float | None = param(0.08, range="[0, 1)", help="asperity coverage, fraction")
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
            ValueError: on a non-positive or non-finite dimensional input, an ionic
                strength outside (0, 1000] mM, a zeta potential outside [-300, 300] mV, an
                asperity radius without a coverage (or the reverse), a non-positive
                asperity radius or a coverage outside [0, 1), a radius spread outside
                [0, 2) or an unknown vdW/EDL law.
        """
        validate(self)
        if (self.asperity_radius is None) != (self.coverage is None):
            raise ValueError("asperity_radius and coverage go together")
        return self


def run_deposition(scene: DepositionScene, progress=None):
    """Normalised deposition rate j / j0 = alpha per ionic strength, smooth and rough.

    The perfect-sink flux j0 is :func:`leveque_flux` with the Stokes-Einstein
    diffusivity D = k_B T / (6 pi mu a); alpha comes from
    :func:`foulingjax.scenes.column.attachment_curve` (module docstring).

    Args:
        scene: the conditions (validated first).
        progress: optional callback progress(done, total), called after each ionic strength.

    Returns:
        :class:`DepositionResult`: lists over the ionic strengths
        (``normalized_deposition_rate`` and its ``_smooth`` twin, fluxes in 1/(m^2 s),
        Sherwood numbers, smooth barriers in kT) plus the scalars
        ``perfect_sink_flux_per_m2_s``, ``perfect_sink_sherwood``, ``diffusivity_m2_s``
        (m^2/s), the ``conditions`` of the scene and ``warnings`` (the energy balance
        used below 2 kT).

    Raises:
        ValueError: if the scene does not validate.
    """
    scene.validate()
    model = DLVOModel(vdw=scene.vdw, edl=scene.edl)
    a = 0.5 * scene.particle_diameter
    D = BOLTZMANN * scene.temperature / (6.0 * math.pi * scene.viscosity * a)
    j0 = leveque_flux(D, scene.concentration, scene.shear_rate, scene.distance)
    params = [DLVOParams(radius=a, hamaker=scene.hamaker, zeta_particle=1e-3 * scene.zeta_particle,
                         zeta_surface=1e-3 * scene.zeta_surface, ionic_strength=float(i),
                         temperature=scene.temperature) for i in scene.ionic_strength]
    att = attachment_curve(params, model, scene.asperity_radius, scene.coverage, scene.realizations,
                           scene.n_window, scene.points, scene.seed, progress, scene.radius_spread)
    alpha, alpha_s = att["alpha"], att["alpha_smooth"]
    return DepositionResult({"ionic_strength_mM": [float(i) for i in scene.ionic_strength],
            "normalized_deposition_rate": alpha, "normalized_deposition_rate_smooth": alpha_s,
            "flux_per_m2_s": [x * j0 for x in alpha], "flux_smooth_per_m2_s": [x * j0 for x in alpha_s],
            "perfect_sink_flux_per_m2_s": j0, "sherwood": [x * j0 * a / (D * scene.concentration) for x in alpha],
            "perfect_sink_sherwood": j0 * a / (D * scene.concentration),
            "barrier_smooth_kT": att["barrier_smooth_kT"], "diffusivity_m2_s": D,
            "conditions": dataclasses.asdict(scene),
            "warnings": energy_balance_warnings([float(i) for i in scene.ionic_strength],
                                                att["barrier_smooth_kT"])})


class DepositionResult(SceneResult):
    """Result of :func:`run_deposition` (a dict; see there for the keys), with the
    command line's record, text report and figure (HDF5 as every
    :class:`~foulingjax.simulation.SceneResult`: None in ``conditions`` as an HDF5 null attribute)."""

    def contract(self, result_file=None, plot=None):
        """The JSON record of ``foulingjax run deposition --json``."""
        return dict(self) | {"result_file": result_file, "plot": plot or None}

    def summary(self, result_file=None, plot=None):
        """The text report of the command line, as a list of lines."""
        c = self["conditions"]
        lines = [f"deposition (parallel plate): d = {c['particle_diameter']:.3g} m, G = {c['shear_rate']} 1/s, "
                 f"x = {c['distance']} m; perfect-sink flux j0 = {self['perfect_sink_flux_per_m2_s']:.3g} /m^2/s, "
                 f"Sh0 = {self['perfect_sink_sherwood']:.3g}",
                 f"  {'IS (mM)':>8s} {'j/j0 rough':>11s} {'j/j0 smooth':>12s} {'barrier kT':>11s}"]
        for i in range(len(self["ionic_strength_mM"])):
            lines.append(f"  {self['ionic_strength_mM'][i]:8.3g} {self['normalized_deposition_rate'][i]:11.4g} "
                         f"{self['normalized_deposition_rate_smooth'][i]:12.4g} {self['barrier_smooth_kT'][i]:11.4g}")
        if result_file:
            lines.append(f"  wrote {result_file}" + (f" and {plot}" if plot else "")
                         + (f" ({self['wall_time_s']:.1f} s)" if "wall_time_s" in self else ""))
        return lines

    def _plot(self, path):
        """j / j0 against ionic strength, rough and smooth (log-log)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        from ..io import atomic_savefig
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.loglog(self["ionic_strength_mM"], np.maximum(self["normalized_deposition_rate"], 1e-300), "o-",
                  label="rough surface")
        ax.loglog(self["ionic_strength_mM"], np.maximum(self["normalized_deposition_rate_smooth"], 1e-300), "s--",
                  label="smooth surface")
        ax.set_ylim(max(1e-12, min(self["normalized_deposition_rate"]) / 10), 2)
        ax.set_xlabel("ionic strength (mM)")
        ax.set_ylabel("normalised deposition rate j / j0")
        ax.legend()
        fig.tight_layout()
        atomic_savefig(fig, path)
        plt.close(fig)
