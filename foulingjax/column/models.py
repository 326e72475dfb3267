"""Column models: the conventional kinetic structures (parameters per column) and the
physical model (rates from the pore-scale physics, parameters shared by all columns).

Every model maps (parameters, column conditions) to one or more
:class:`~foulingjax.column.solver.ColumnSystem` with weights; the curves are the weighted
sums of their solutions (the equations are linear in the colloid concentration, so a
population of particle classes is exact as a sum). State 0 is the bulk pore water; the
retention profile counts every other state (all colloids on the grains of a segment are
recovered when it is excised; the physical model counts only its attached state, see
``PHYSICAL_RETAINED``); the effluent is the outflowing flux of all mobile states.

Conventional structures (HYDRUS-1D type; each fitted per column):

- ``one_site``: irreversible first-order attachment k_att (1/PV).
- ``two_site``: two kinetic sites, site 1 reversible (k_1, k_d1), site 2 irreversible (k_2).
- ``straining``: one reversible kinetic site (k_att, k_det) plus depth-dependent
  irreversible straining k_str psi(x), psi = ((d50 + x) / d50)^(-0.432) (Bradford,
  Simunek, Bettahar, van Genuchten & Yates 2003, Environ. Sci. Technol. 37, 2242).
- ``straining_blocking``: the same with Langmuir blocking of the kinetic site (capacity
  s_max, in C0 per pore volume).

Physical model (:func:`physical_systems`; shared parameters, no per-column parameter):
colloids collide with collectors at k_c = (3/2)(1 - f) L eta0 / d_c per pore volume,
eta0 from Tufenkji & Elimelech (2004) times a transport factor per medium (the
favourable columns show quartz sand collecting more than the correlation's spheres). A colliding colloid of
charge class j

- attaches in the primary minimum with the rough-surface energy-balance efficiency
  alpha_p = E_rough[exp(-E_b / kT)] (Henry et al. 2011 asperity model; R_asp, S_cov);
- otherwise is held in the secondary minimum with the Maxwell capture fraction
  alpha_sec(depth) (Shen et al. 2007), entering a surface-associated state that
  translates along the grains at a fraction ``surface_velocity`` of v;
- leaves that state back to the pore water at the Kramers escape rate nu exp(-depth/kT);
- or attaches from it at grain-to-grain contacts: a rate p_contact x surface_velocity x
  L / d_c (one contact per grain diameter travelled, a fraction p_contact of them
  holding the colloid).

Particle-to-particle charge heterogeneity, which persists along the column and makes
profiles hyper-exponential: the colloid zeta potential is log-normal about its measured
value with spread ``zeta_spread`` (Gauss-Hermite classes). Favourable columns (alpha = 1)
constrain the transport factor and the dispersivity.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ..constants import to_kT
from ..deposition import (log_attachment_efficiency_rough, log_secondary_minimum_capture,
                          tufenkji_elimelech_eta0)
from ..interactions.dlvo import DLVOModel, DLVOParams, find_barrier
from ..roughness import Roughness, make_draws
from .curves import COLUMN_LENGTH, zeta_model
from .solver import ColumnSystem

__all__ = ["STRUCTURES", "PHYSICAL_PARAMETERS", "PHYSICAL_RETAINED", "PhysicalNumerics", "structure_systems", "physical_systems", "ColumnConditions",
           "conditions_of", "POROSITY", "HAMAKER"]

POROSITY = {"glass": 0.375, "quartz": 0.36}
HAMAKER = {"glass": 7.17e-21, "quartz": 1.96e-20}
COLLECTOR_DIAMETER = 510e-6
PARTICLE_DENSITY = 1055.0
VISCOSITY = 9.8e-4
TEMPERATURE = 298.2
BRADFORD_BETA = 0.432

# name: (start, lower, upper) in 1/PV (rates) or C0 units (s_max); log-transformed
STRUCTURES = {
    "one_site": {"k_att": (1.0, 1e-4, 50.0)},
    "two_site": {"k_1": (1.0, 1e-4, 50.0), "k_d1": (0.1, 1e-5, 10.0), "k_2": (0.5, 1e-5, 50.0)},
    "straining": {"k_att": (1.0, 1e-4, 50.0), "k_det": (0.05, 1e-5, 10.0), "k_str": (1.0, 1e-5, 200.0)},
    "straining_blocking": {"k_att": (1.0, 1e-4, 50.0), "k_det": (0.05, 1e-5, 10.0), "k_str": (1.0, 1e-5, 200.0),
                           "s_max": (1.0, 1e-4, 1e3)},
}

# the states of the physical model the retention profile counts: the attached colloids
# (state 2). Colloids held in the secondary minimum (state 1) are released when a segment
# is excised and rinsed (the convention of the IHOP records: only attached colloids are
# retained); they appear in the effluent's elution tail instead.
PHYSICAL_RETAINED = (2,)

# shared parameters of the physical model: (start, lower, upper, unit, what)
PHYSICAL_PARAMETERS = {
    "transport_glass": (1.0, 0.3, 3.0, "", "multiplies the Tufenkji-Elimelech eta0 in glass beads"),
    "transport_quartz": (1.0, 0.3, 5.0, "", "multiplies the Tufenkji-Elimelech eta0 in quartz sand (angular grains)"),
    "peclet": (150.0, 30.0, 3000.0, "", "column Peclet number v L / D"),
    "asperity_radius": (30e-9, 5e-9, 300e-9, "m", "asperity radius R_asp"),
    "coverage": (0.02, 1e-4, 0.3, "", "asperity coverage S_cov"),
    "zeta_spread": (0.2, 0.01, 1.0, "", "log-normal spread of the colloid zeta potential"),
    "escape_prefactor": (1e-3, 1e-8, 10.0, "1/s", "Kramers attempt rate nu of escape from the secondary well"),
    "surface_velocity": (0.05, 1e-3, 0.5, "", "velocity of surface-associated colloids over v"),
    "p_contact": (0.01, 1e-6, 1.0, "", "fraction of grain contacts that hold a surface-associated colloid"),
}


class ColumnConditions(dict):
    """Conditions of one column (a dict): medium, colloid_um, velocity_mday, IS_mM,
    favourable, zeta_colloid_mV, zeta_collector_mV, porosity, eta0_te."""


def conditions_of(medium, colloid_um, velocity_mday, IS_mM, favourable=False, zeta_colloid_mV=None,
                  zeta_collector_mV=None):
    """Validated :class:`ColumnConditions`; zetas default to :func:`zeta_model`.

    Raises:
        ValueError: naming the field, its allowed range and the value.
    """
    if medium not in POROSITY:
        raise ValueError(f"medium must be one of {sorted(POROSITY)}, got {medium!r}")
    for name, val, lo, hi in (("colloid_um", colloid_um, 0.01, 20.0), ("velocity_mday", velocity_mday, 0.01, 1000.0),
                              ("IS_mM", IS_mM, 0.01, 1000.0)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and lo <= val <= hi):
            raise ValueError(f"{name} must be in [{lo}, {hi}], got {val!r}")
    zc = zeta_model("colloid", IS_mM) if zeta_colloid_mV is None else float(zeta_colloid_mV)
    zs = zeta_model(medium, IS_mM) if zeta_collector_mV is None else float(zeta_collector_mV)
    for name, val in (("zeta_colloid_mV", zc), ("zeta_collector_mV", zs)):
        if not (math.isfinite(val) and -200.0 <= val <= 200.0):
            raise ValueError(f"{name} must be in [-200, 200] mV, got {val!r}")
    f = POROSITY[medium]
    eta = tufenkji_elimelech_eta0(colloid_um * 1e-6, COLLECTOR_DIAMETER, f, f * velocity_mday / 86400.0,
                                  HAMAKER[medium], PARTICLE_DENSITY, 998.0, VISCOSITY, TEMPERATURE)
    return ColumnConditions(medium=medium, colloid_um=float(colloid_um), velocity_mday=float(velocity_mday),
                            IS_mM=float(IS_mM), favourable=bool(favourable), zeta_colloid_mV=zc,
                            zeta_collector_mV=zs, porosity=f, eta0_te=float(eta["eta0"]))


def collision_rate(c, transport_factor=1.0):
    """k_c = (3/2)(1 - f) L eta0 / d_c in 1/PV (the clean-bed filtration rate at alpha = 1)."""
    return 1.5 * (1.0 - c["porosity"]) * COLUMN_LENGTH * c["eta0_te"] * transport_factor / COLLECTOR_DIAMETER


def bradford_profile(n_cells):
    """psi(x) = ((d50 + x) / d50)^(-beta) at the cell centres (Bradford et al. 2003)."""
    x = (np.arange(n_cells) + 0.5) / n_cells * COLUMN_LENGTH
    return jnp.asarray(((COLLECTOR_DIAMETER + x) / COLLECTOR_DIAMETER) ** (-BRADFORD_BETA))


def structure_systems(name, v, dispersion, n_cells):
    """One :class:`ColumnSystem` of the conventional structure ``name`` with parameter
    values ``v`` (dict, 1/PV); returns ([system], [1.0])."""
    z = jnp.zeros(())
    if name == "one_site":
        rates = jnp.array([[z, z], [v["k_att"], z]])
        return [ColumnSystem(jnp.array([1.0, 0.0]), dispersion, rates, None)], [1.0]
    if name == "two_site":
        rates = jnp.array([[z, v["k_d1"], z], [v["k_1"], z, z], [v["k_2"], z, z]])
        return [ColumnSystem(jnp.array([1.0, 0.0, 0.0]), dispersion, rates, None)], [1.0]
    if name in ("straining", "straining_blocking"):
        psi = bradford_profile(n_cells)
        base = jnp.array([[z, v["k_det"], z], [v["k_att"], z, z], [z, z, z]])
        strain = jnp.zeros((3, 3)).at[2, 0].set(1.0)
        rates = base[None] + v["k_str"] * psi[:, None, None] * strain[None]
        cap = None if name == "straining" else jnp.stack([jnp.inf, v["s_max"], jnp.inf])
        return [ColumnSystem(jnp.array([1.0, 0.0, 0.0]), dispersion, rates, cap)], [1.0]
    raise ValueError(f"structure must be one of {sorted(STRUCTURES)}, got {name!r}")


class PhysicalNumerics:
    """Static numerics of the physical model: Gauss-Hermite classes, Monte Carlo draws of
    the asperity positions (common random numbers, fixed seed), barrier scan points."""

    def __init__(self, n_classes=5, realizations=4, n_window=8, points=160, seed=0, k_max=48):
        self.nodes, w = np.polynomial.hermite_e.hermegauss(n_classes)
        self.weights = w / w.sum()
        self.realizations, self.n_window, self.points = realizations, n_window, points
        self.draws = make_draws(jax.random.PRNGKey(seed), (k_max + 1, realizations, k_max))
        self.model = DLVOModel(vdw="gregory", edl="hhf")


def class_rates(v, c, numerics: PhysicalNumerics):
    """Per-class ln alpha_p (natural log), ln alpha_sec and the secondary-well depth (kT)
    for an unfavourable column ``c``; arrays of shape (n_classes,)."""
    zc = 1e-3 * c["zeta_colloid_mV"] * jnp.exp(v["zeta_spread"] * jnp.asarray(numerics.nodes))
    rough = Roughness(v["asperity_radius"], v["coverage"])

    def one(zp):
        p = DLVOParams(radius=0.5e-6 * c["colloid_um"], hamaker=HAMAKER[c["medium"]], zeta_particle=zp,
                       zeta_surface=1e-3 * c["zeta_collector_mV"], ionic_strength=c["IS_mM"],
                       temperature=TEMPERATURE)
        la = log_attachment_efficiency_rough(p, rough, numerics.model, numerics.draws, numerics.n_window,
                                             numerics.points)
        depth = -to_kT(find_barrier(p, numerics.model).secondary_min, TEMPERATURE)
        return la, log_secondary_minimum_capture(depth), depth

    return jax.vmap(one)(zc)


def physical_systems(v, c, n_cells, numerics: PhysicalNumerics):
    """The physical model's systems (one per charge class) and weights for column
    conditions ``c`` at shared parameter values ``v`` (module docstring)."""
    disp = 1.0 / v["peclet"]
    kc = collision_rate(c, v["transport_" + c["medium"]])
    vel = jnp.stack([jnp.ones(()), v["surface_velocity"], jnp.zeros(())])
    if c["favourable"]:
        z = jnp.zeros(())
        rates = jnp.stack([jnp.stack([z, z, z]), jnp.stack([z, z, z]), jnp.stack([kc, z, z])])
        return [ColumnSystem(vel, disp, rates, None)], [1.0]
    la, lsec, depth = class_rates(v, c, numerics)
    t_pv = COLUMN_LENGTH / (c["velocity_mday"] / 86400.0)   # seconds per pore volume
    k_a = kc * jnp.exp(la)
    k_w = kc * (1.0 - jnp.exp(la)) * jnp.exp(lsec)
    k_r = v["escape_prefactor"] * t_pv * jnp.exp(-jnp.maximum(depth, 0.0))
    k_wa = v["p_contact"] * v["surface_velocity"] * COLUMN_LENGTH / COLLECTOR_DIAMETER
    systems = []
    for j in range(len(numerics.weights)):
        z = jnp.zeros(())
        rates = jnp.stack([jnp.stack([z, k_r[j], z]), jnp.stack([k_w[j], z, z]),
                           jnp.stack([k_a[j], k_wa, z])])
        systems.append(ColumnSystem(vel, disp, rates, None))
    return systems, list(numerics.weights)
