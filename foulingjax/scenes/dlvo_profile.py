"""The DLVO profile and barrier of one particle-surface (or particle-particle) pair,
smooth or rough (``foulingjax dlvo``).

Inputs are declared in the field's units (mV, mM; lengths in m), converted to the SI
:class:`~foulingjax.interactions.dlvo.DLVOParams` of the kernels. The rough surface is
the asperity model of Henry's perspective (:mod:`foulingjax.roughness`), sampled by
plain Monte Carlo over surface realisations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import CONTACT_DISTANCE, RETARDATION_WAVELENGTH, ROOM_TEMPERATURE, WATER_PERMITTIVITY
from ..declare import param, validate
from ..interactions.dlvo import EDL_LAWS, VDW_LAWS
from ..simulation import SceneResult

__all__ = ["DLVOProfile", "DLVOProfileResult", "run_dlvo_profile"]

_PLATE_ONLY = ("czarnecki", "gregory-czarnecki", "gregory-1981")


@dataclass(frozen=True)
class DLVOProfile:
    """One DLVO profile: the pair, the medium, the laws, the roughness and the gap grid."""

    geometry: str = param("sphere-plate", choices=("sphere-plate", "sphere-sphere"), help="interaction geometry")
    radius: float = param(0.4e-6, unit="m", range="(0, 1e-2)", help="particle radius")
    radius2: float | None = param(None, unit="m", range="(0, 1e-2)",
                                  help="second sphere radius for sphere-sphere (None: the same as radius)")
    hamaker: float = param(1.0e-20, unit="J", range="(-1e-17, 1e-17)",
                           help="Hamaker constant A132 of the particle-medium-surface system")
    zeta_particle: float = param(-30.0, unit="mV", range="[-300, 300]", help="particle zeta (surface) potential")
    zeta_surface: float = param(-20.0, unit="mV", range="[-300, 300]",
                                help="surface (or second sphere) zeta potential")
    ionic_strength: float = param(10.0, unit="mM", range="(0, 5000]",
                                  help="ionic strength I = (1/2) sum c_i z_i^2 (= mol/m^3)")
    valence: float = param(1.0, range="[1, 4]", help="valence z of the symmetric z:z electrolyte")
    temperature: float = param(ROOM_TEMPERATURE, unit="K", range="(0, 1000]", help="temperature")
    permittivity: float = param(WATER_PERMITTIVITY, range="[1, 200]", help="relative permittivity of the medium")
    retardation_wavelength: float = param(RETARDATION_WAVELENGTH, unit="m", range="(0, 1e-3]",
                                          help="retardation wavelength lambda of the vdW law")
    vdw: str = param("gregory", choices=VDW_LAWS,
                     help="van der Waals law (gregory: the form of Henry's perspective; gregory-1981: textbook)")
    edl: str = param("hhf", choices=EDL_LAWS, help="double-layer law")
    born: bool = param(False, help="add Born repulsion (sigma = 0.5 nm)")
    asperity_radius: float | None = param(None, unit="m", range="(0, 1e-3)",
                                          help="median asperity radius R_asp (rough surface, with coverage)")
    asperity_radius_spread: float = param(0.0, range="[0, 2]", help="log-normal sigma of ln R_asp (0: one size)")
    coverage: float | None = param(None, range="[0, 1)", help="surface coverage S_cov, fraction")
    realizations: int = param(2000, range="[1, 10000000]", help="number of surface realisations")
    seed: int = param(0, range="[0, 4294967295]", help="random seed of the surface realisations")
    h_min: float = param(CONTACT_DISTANCE, unit="m", range="(0, 1e-3)",
                         help="smallest gap of the log-spaced profile (default: the contact distance z0)")
    h_max: float = param(100e-9, unit="m", range="(0, 1e-2)", help="largest gap")
    points: int = param(200, range="[10, 100000]", help="number of gaps")

    def validate(self):
        """Check every field and the combinations; returns self.

        Raises:
            ValueError: a field out of range, ``h_max`` not above ``h_min``, roughness
                without both ``asperity_radius`` and ``coverage``, a sphere-plate law
                or roughness with ``geometry="sphere-sphere"``, or a rough surface whose
                mean asperity count per realisation exceeds
                :data:`foulingjax.roughness.MAX_MEAN_COUNT`.
        """
        validate(self)
        if not self.h_max > self.h_min:
            raise ValueError(f"h_max must be above h_min = {self.h_min:g} m; got {self.h_max!r}")
        if (self.asperity_radius is None) != (self.coverage is None):
            raise ValueError("asperity_radius and coverage must be given together; got "
                             f"asperity_radius {self.asperity_radius}, coverage {self.coverage}")
        if self.geometry == "sphere-sphere" and self.vdw in _PLATE_ONLY:
            raise ValueError(f"vdw must be hamaker or gregory for geometry sphere-sphere "
                             f"({self.vdw} is a sphere-plate law); got {self.vdw}")
        if self.geometry == "sphere-sphere" and self.asperity_radius is not None:
            raise ValueError("asperity_radius (roughness) needs geometry sphere-plate; got sphere-sphere")
        if self.asperity_radius is not None:
            from ..roughness import MAX_MEAN_COUNT, Roughness, mean_asperity_count
            lam = float(mean_asperity_count(self.params(), Roughness(self.asperity_radius, self.coverage,
                                                                      self.asperity_radius_spread)))
            if not lam <= MAX_MEAN_COUNT:
                raise ValueError(f"asperity_radius {self.asperity_radius:g} m and coverage {self.coverage:g} give "
                                 f"{lam:.3g} asperities per realisation on average; the largest supported is "
                                 f"{MAX_MEAN_COUNT:.0e} (a larger radius or a smaller coverage)")
        return self

    def params(self):
        """The SI :class:`~foulingjax.interactions.dlvo.DLVOParams` (potentials in V,
        ionic strength in mol/m^3)."""
        from ..interactions.dlvo import DLVOParams
        return DLVOParams(radius=self.radius, hamaker=self.hamaker, zeta_particle=self.zeta_particle * 1e-3,
                          zeta_surface=self.zeta_surface * 1e-3, ionic_strength=self.ionic_strength,
                          valence=self.valence, temperature=self.temperature, permittivity=self.permittivity,
                          retardation_wavelength=self.retardation_wavelength,
                          radius2=self.radius2 if self.geometry == "sphere-sphere" else None)

    def model(self):
        """The :class:`~foulingjax.interactions.dlvo.DLVOModel` of the chosen laws."""
        from ..interactions.dlvo import DLVOModel
        return DLVOModel(geometry=self.geometry, vdw=self.vdw, edl=self.edl, born=self.born)


def run_dlvo_profile(s: DLVOProfile):
    """The profile, barrier and secondary minimum, and over rough-surface realisations
    the barrier distribution.

    Args:
        s: the :class:`DLVOProfile` (validated here).

    Returns:
        :class:`DLVOProfileResult` with ``h_m``, ``energy_kT`` (``vdw``, ``edl``,
        ``total`` and ``born``), ``barrier_kT``, ``barrier_h_m``, ``secondary_min_kT``,
        ``debye_length_m``, the flags, and with roughness ``roughness``,
        ``barrier_stats`` and ``barrier_histogram``; ``references`` cites the laws.
    """
    import jax
    import jax.numpy as jnp

    from ..citations import citation
    from ..interactions.dlvo import dlvo_components, find_barrier
    from ..roughness import Roughness, barrier_statistics, mean_asperity_count, sample_barriers

    s.validate()
    params = jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype=float), s.params())
    model = s.model()
    kT = float(params.kT)
    h = jnp.geomspace(s.h_min, s.h_max, s.points)
    comp = jax.jit(dlvo_components, static_argnums=2)(h, params, model)
    bar = jax.jit(find_barrier, static_argnums=1)(params, model)
    out = DLVOProfileResult({
        "geometry": s.geometry, "vdw": s.vdw, "edl": s.edl, "born": s.born,
        "parameters": {"radius_m": s.radius, "radius2_m": s.radius2, "hamaker_J": s.hamaker,
                       "zeta_particle_mV": s.zeta_particle, "zeta_surface_mV": s.zeta_surface,
                       "ionic_strength_mM": s.ionic_strength, "valence": s.valence,
                       "temperature_K": s.temperature, "permittivity": s.permittivity,
                       "retardation_wavelength_m": s.retardation_wavelength},
        "h_m": np.asarray(h).tolist(),
        "energy_kT": {k: (np.asarray(v) / kT).tolist() for k, v in comp.items()},
        "debye_length_m": float(params.debye_length),
        "kT_J": kT,
        "barrier_kT": float(bar.barrier) / kT,
        "barrier_h_m": float(bar.barrier_h),
        "has_barrier": bool(bar.has_barrier),
        "barrier_at_contact": bool(bar.barrier_at_contact),
        "secondary_min_kT": float(bar.secondary_min) / kT,
        "secondary_min_h_m": float(bar.secondary_min_h),
        "has_secondary_min": bool(bar.has_secondary_min),
        "energy_at_contact_kT": float(bar.energy_at_contact) / kT,
    })
    if s.asperity_radius is not None:
        rough = Roughness(s.asperity_radius, s.coverage, s.asperity_radius_spread)
        lam = float(mean_asperity_count(params, rough))
        b, counts = sample_barriers(jax.random.PRNGKey(s.seed), params, rough, model, s.realizations)
        samples = np.asarray(b) / kT
        out["roughness"] = {"asperity_radius_m": s.asperity_radius, "coverage": s.coverage,
                            "asperity_radius_spread": s.asperity_radius_spread,
                            "realizations": s.realizations, "seed": s.seed,
                            "mean_asperity_count": lam,
                            "mean_sampled_count": float(np.mean(np.asarray(counts)))}
        out["barrier_stats"] = {k: float(v) for k, v in barrier_statistics(samples).items()}
        hist, edges = np.histogram(samples, bins=40)
        out["barrier_histogram"] = {"counts": hist.tolist(), "edges_kT": edges.tolist()}
        out.samples_kT = samples
    out["references"] = citation(model, rough=s.asperity_radius is not None)
    return out


class DLVOProfileResult(SceneResult):
    """Result of :func:`run_dlvo_profile` (a dict; see there for the keys);
    ``summary()`` is the text report, ``plot(path)`` draws the profile and, for a rough
    surface, the barrier distribution."""

    samples_kT = None

    def summary(self):
        """The text report of the command line, as a list of lines."""
        o = self
        p = o["parameters"]
        lines = [f"DLVO {o['geometry']}  vdW={o['vdw']}  EDL={o['edl']}{'  +Born' if o['born'] else ''}",
                 f"  radius {p['radius_m']:.3g} m, A = {p['hamaker_J']:.3g} J, zeta {p['zeta_particle_mV']:g} / "
                 f"{p['zeta_surface_mV']:g} mV, I = {p['ionic_strength_mM']:g} mM, z = {p['valence']:g}, "
                 f"T = {p['temperature_K']:g} K",
                 f"  Debye length        {o['debye_length_m'] * 1e9:.4g} nm"]
        if o["has_barrier"]:
            where = " (at contact)" if o["barrier_at_contact"] else ""
            lines.append(f"  energy barrier      {o['barrier_kT']:.4g} kT at h = {o['barrier_h_m'] * 1e9:.4g} nm{where}")
        else:
            lines.append("  energy barrier      none (attractive down to contact)")
        if o["has_secondary_min"]:
            lines.append(f"  secondary minimum   {o['secondary_min_kT']:.4g} kT at h = "
                         f"{o['secondary_min_h_m'] * 1e9:.4g} nm")
        else:
            lines.append("  secondary minimum   none")
        lines.append(f"  energy at contact   {o['energy_at_contact_kT']:.4g} kT (z0 = 0.165 nm)")
        if "barrier_stats" in o:
            s, r = o["barrier_stats"], o["roughness"]
            lines.append(f"  rough surface: R_asp = {r['asperity_radius_m']:.3g} m, S_cov = {r['coverage']:g}, "
                         f"{r['realizations']} realisations, mean asperity count {r['mean_asperity_count']:.4g}")
            lines.append(f"  barrier over realisations: mean {s['mean_kT']:.4g} kT, std {s['std_kT']:.4g}, "
                         f"min {s['min_kT']:.4g}, q05 {s['q05_kT']:.4g}, median {s['q50_kT']:.4g}, "
                         f"q95 {s['q95_kT']:.4g}, max {s['max_kT']:.4g}")
        if "plot" in o:
            lines.append(f"  plot written to {o['plot']}")
        lines.append("  references:")
        lines += [f"    - {r}" for r in o["references"]]
        return lines

    def _plot(self, path):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..io import atomic_savefig
        o, samples = self, self.samples_kT
        ncol = 2 if samples is not None else 1
        fig, axes = plt.subplots(1, ncol, figsize=(6.0 * ncol, 4.2), squeeze=False)
        ax = axes[0, 0]
        h = np.asarray(o["h_m"]) * 1e9
        for k, style in (("vdw", "--"), ("edl", ":"), ("total", "-")):
            ax.plot(h, o["energy_kT"][k], style, label=k)
        if o["born"]:
            ax.plot(h, o["energy_kT"]["born"], "-.", label="born")
        lim = max(5.0, 1.3 * max(o["barrier_kT"], 0.0), 3.0 * abs(o["secondary_min_kT"]))
        ax.set_ylim(-lim, lim)
        ax.set_xscale("log")
        ax.axhline(0.0, color="0.6", lw=0.8)
        if o["has_barrier"]:
            ax.plot([o["barrier_h_m"] * 1e9], [o["barrier_kT"]], "o", label=f"barrier {o['barrier_kT']:.3g} kT")
        ax.set_xlabel("gap h (nm)")
        ax.set_ylabel("energy (kT)")
        ax.set_title(f"{o['geometry']}, {o['vdw']} + {o['edl']}, I = {o['parameters']['ionic_strength_mM']:g} mM")
        ax.legend(fontsize=8)
        if samples is not None:
            ax = axes[0, 1]
            ax.hist(samples, bins=40, density=True, color="tab:orange", alpha=0.8)
            ax.axvline(o["barrier_kT"], color="k", ls="--", label="smooth surface")
            ax.set_xlabel("energy barrier (kT)")
            ax.set_ylabel("PDF")
            r = o["roughness"]
            ax.set_title(f"R_asp = {r['asperity_radius_m'] * 1e9:.3g} nm, S_cov = {r['coverage']:g}")
            ax.legend(fontsize=8)
        fig.tight_layout()
        atomic_savefig(fig, path)
        plt.close(fig)
        return path
