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
- ``dual_porosity``: mobile and immobile pore water (van Genuchten & Wierenga 1976, as
  in HYDRUS-1D's dual-porosity option), with first-order mass transfer between them,
  reversible attachment in the mobile water (k_att, k_det) and irreversible attachment
  in the immobile water (k_im). State 0 is the mobile water; omega is the transfer rate
  out of it and omega beta / (1 - beta) the rate back, beta = theta_m / theta, so that
  at equilibrium the immobile water holds (1 - beta) / beta as many colloids as the
  mobile water, in proportion to its volume. Simplification: the mobile water moves at
  the mean pore velocity, not v / beta; the earlier arrival this would give shifts only
  the breakthrough front, which is not scored (PV < 1.2).

Physical model (:func:`physical_systems`; shared parameters, no per-column parameter):
four states in series, after the near-surface / grain-contact picture of the Johnson
group's IHOP model (bulk, near-surface, crawl, attached), with every rate taken from the
pore-scale physics instead of fitted per column. Colloids collide with collectors at
k_c = (3/2)(1 - f) L eta0 / d_c per pore volume, eta0 from Tufenkji & Elimelech (2004)
times a transport factor per medium (the favourable columns show quartz sand collecting
more than the correlation's spheres). For a colloid of charge class j:

- a collision from the bulk attaches in the primary minimum with the rough-surface
  energy-balance efficiency alpha_p = E_rough[exp(-E_b / kT)] (Henry et al. 2011
  asperity model; R_asp, S_cov);
- otherwise the colloid is held in the secondary minimum with the Maxwell capture
  fraction alpha_sec(depth) (Shen et al. 2007) and enters the **near-surface** state:
  it stays in the slow fluid next to the grains and is carried with the pore water from
  grain to grain (velocity v, no dispersion of its own);
- from the near-surface state it escapes back to the bulk at the Kramers rate
  nu exp(-depth/kT) (the shipped fit of the Li columns holds nu off, at 1e-8 /s: those
  curves do not require the release); at each further grain (rate k_c) it attaches with probability
  alpha_m = alpha_p + (1 - alpha_p) p_contact h(depth), in the primary minimum or held
  at a grain-to-grain contact; or, with probability ``p_crawl``, it is caught in the
  slow flow at the grain surface and enters the **crawl** state;
- a contact holds a colloid whose secondary well is deeper than the energy the flow
  imparts to it there, ``contact_threshold`` E_c (kT), spread by thermal fluctuations
  over about 1 kT: h(depth) = 1 / (1 + exp(E_c - depth/kT)). Deep wells (high ionic
  strength) hold it at once; shallow ones let it pass many grains first;
- crawling colloids translate along the grains at a fraction ``surface_velocity`` of v,
  meet contacts at the same rate per distance (so at v_s k_c alpha_m per pore volume)
  and leave the well back to the near-surface state at the Kramers rate. This slow
  state feeds the extended elution tails.

The interior peak of a retention profile follows: at the inlet no colloid is near the
surface yet, so deposition there is the first-collision k_c alpha_p alone; downstream the
near-surface population builds up over about one collision length L / k_c and deposits
at k_c alpha_m. Where alpha_m (1 - alpha_p) exceeds alpha_p (shallow barriers absent,
low ionic strength) the profile rises from the inlet to a maximum a few collision
lengths in; where alpha_p dominates it falls monotonically.

Particle-to-particle heterogeneity, which persists along the column and makes
profiles hyper-exponential, in two parts:

- charge: the colloid zeta potential is log-normal about its measured value with spread
  ``zeta_spread`` (Gauss-Hermite classes);
- a fast fraction ``fast_fraction`` of the colloids attaches at every collision, as on a
  favourable surface (the dual deposition mode of Tufenkji & Elimelech 2004, Langmuir 20,
  10818: a sub-population whose interaction with the grains has no barrier). It deposits
  within a few collision lengths of the inlet, which is what makes the unfavourable glass
  profiles fall steeply there while the effluent plateau stays near C0; the charge
  classes alone cannot (a log-normal zeta spread of 1 leaves its lowest class a barrier).

Favourable columns (alpha = 1) constrain the transport factor and the dispersivity.

Optional terms (``OPTIONAL_PARAMETERS``), absent from the shipped model and read only
where ``v`` holds them; each was fitted to the Li columns as an extension of the shipped
fit (``calibration/li_columns_terms.py --extend``), with the result on the validation page:

- ``contact_width``: the width w (kT) of the holding step, h = 1 / (1 + exp((E_c -
  depth) / w)); absent, w = 1 kT (thermal fluctuations);
- ``same_grain``: the fraction of secondary-well captures held at a contact of the
  capturing grain itself (q p_contact h(depth) of them attach at once, the rest enter
  the near-surface state); absent, 0: every captured colloid first leaves its grain;
- ``fast_zeta_ratio``: the fast fraction as a low-charge population, zeta = ratio x the
  measured value, passing through the same rough-surface attachment and secondary-well
  states as the charge classes; absent, the fast fraction meets no barrier at all.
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
from ..roughness import Roughness, make_draws, mean_asperity_count
from .curves import (COLLECTOR_DIAMETER, COLUMN_LENGTH, HAMAKER, PARTICLE_DENSITY, POROSITY, TEMPERATURE,  # noqa: F401
                     VISCOSITY, zeta_model)
from .solver import ColumnSystem

__all__ = ["STRUCTURES", "PHYSICAL_PARAMETERS", "OPTIONAL_PARAMETERS", "PHYSICAL_RETAINED", "PHYSICAL_STATES", "PhysicalNumerics", "structure_systems", "physical_systems", "physical_systems_batch", "class_rates_many", "ColumnConditions",
           "conditions_of", "POROSITY", "HAMAKER"]

BRADFORD_BETA = 0.432

# name: (start, lower, upper) in 1/PV (rates) or C0 units (s_max); log-transformed
STRUCTURES = {
    "one_site": {"k_att": (1.0, 1e-4, 50.0)},
    "two_site": {"k_1": (1.0, 1e-4, 50.0), "k_d1": (0.1, 1e-5, 10.0), "k_2": (0.5, 1e-5, 50.0)},
    "straining": {"k_att": (1.0, 1e-4, 50.0), "k_det": (0.05, 1e-5, 10.0), "k_str": (1.0, 1e-5, 200.0)},
    "straining_blocking": {"k_att": (1.0, 1e-4, 50.0), "k_det": (0.05, 1e-5, 10.0), "k_str": (1.0, 1e-5, 200.0),
                           "s_max": (1.0, 1e-4, 1e3)},
    "dual_porosity": {"omega": (0.5, 1e-4, 50.0), "beta": (0.8, 0.05, 0.995), "k_att": (1.0, 1e-4, 50.0),
                      "k_det": (0.05, 1e-5, 10.0), "k_im": (0.5, 1e-5, 50.0)},
}

# the states of the physical model: bulk, near-surface, crawl, attached
PHYSICAL_STATES = ("bulk", "near_surface", "crawl", "attached")
# the states the retention profile counts: the attached colloids (state 3). Colloids
# held in the secondary minimum (states 1, 2) are released when a segment is excised and
# rinsed (the convention of the IHOP records: only attached colloids are retained); they
# appear in the effluent's elution tail instead.
PHYSICAL_RETAINED = (3,)

# shared parameters of the physical model: (start, lower, upper, unit, what). The starts
# are near the joint optimum of the Li columns (calibration/li_columns_btec_rp.py), so
# that a fit from the defaults does not begin in a distant basin; surface_velocity,
# p_contact and escape_prefactor are held at 0.05, 1 and 1e-8 /s (off) in the shipped fit
# (see the configuration).
PHYSICAL_PARAMETERS = {
    "transport_glass": (0.744, 0.3, 3.0, "", "multiplies the Tufenkji-Elimelech eta0 in glass beads"),
    "transport_quartz": (1.67, 0.3, 5.0, "", "multiplies the Tufenkji-Elimelech eta0 in quartz sand (angular grains)"),
    "peclet": (39.8, 30.0, 3000.0, "", "column Peclet number v L / D"),
    "asperity_radius": (16.3e-9, 5e-9, 300e-9, "m", "asperity radius R_asp"),
    "coverage": (0.022, 1e-4, 0.3, "", "asperity coverage S_cov"),
    "zeta_spread": (0.95, 0.01, 1.0, "", "log-normal spread of the colloid zeta potential"),
    "escape_prefactor": (4.1e-5, 1e-8, 10.0, "1/s", "Kramers attempt rate nu of escape from the secondary well"),
    "surface_velocity": (0.05, 1e-3, 0.5, "", "velocity of crawling (grain-surface) colloids over v"),
    "p_contact": (1.0, 1e-6, 1.0, "", "fraction of grain passages of a near-surface colloid that end at a contact able to hold it"),
    "contact_threshold": (2.92, 0.01, 20.0, "kT", "secondary-well depth above which a grain contact holds the colloid"),
    "p_crawl": (0.0067, 1e-6, 0.5, "", "fraction of grain passages of a near-surface colloid that end in the crawl state"),
    "fast_fraction": (0.055, 1e-6, 0.3, "", "fraction of the colloids that attach at every collision (no barrier)"),
}


#: Terms outside the shipped model (module docstring), same layout as ``PHYSICAL_PARAMETERS``;
#: the start values are those of the extension fits.
OPTIONAL_PARAMETERS = {
    "contact_width": (1.0, 0.05, 20.0, "kT", "width of the holding step h(depth) (absent: 1 kT)"),
    "same_grain": (0.01, 1e-6, 1.0, "", "fraction of secondary-well captures held at a contact of the capturing grain"),
    "fast_zeta_ratio": (0.1, 1e-3, 1.0, "", "zeta potential of the fast fraction over the measured one"),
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
    if name == "dual_porosity":
        # states: mobile water, immobile water, attached from mobile, attached in immobile
        back = v["omega"] * v["beta"] / (1.0 - v["beta"])
        rates = jnp.array([[z, back, v["k_det"], z], [v["omega"], z, z, z], [v["k_att"], z, z, z],
                           [z, v["k_im"], z, z]])
        return [ColumnSystem(jnp.array([1.0, 0.0, 0.0, 0.0]), dispersion, rates, None)], [1.0]
    raise ValueError(f"structure must be one of {sorted(STRUCTURES)}, got {name!r}")


class PhysicalNumerics:
    """Static numerics of the physical model: Gauss-Hermite classes, Monte Carlo draws of
    the asperity positions (common random numbers, fixed seed), barrier scan points.

    Args:
        n_classes: Gauss-Hermite classes of the colloid zeta potential (log-normal).
        realizations: surface realisations (the same for every asperity count).
        n_window: consecutive asperity counts marginalised, a window that moves with
            the Poisson mean (the mean counts of the Li columns are about 3-50).
        points: separations of the barrier scan.
        seed: seed of the draws (the same random numbers for every evaluation).
        k_max: the largest count the draws hold; mean counts above ``k_max - (n_window
            - 1)/2`` (the ``capacity``) give NaN attachment (see :func:`class_rates`).
        taper: counts over which the window's edges are weighted down to 0, so that
            the objective is continuous where the window moves (see
            :func:`foulingjax.deposition.log_attachment_efficiency_rough`; 0: a hard
            window, whose jumps stall Levenberg-Marquardt in ripples of about one chi2).
    """

    def __init__(self, n_classes=5, realizations=4, n_window=16, points=80, seed=0, k_max=128, taper=3.0):
        self.nodes, w = np.polynomial.hermite_e.hermegauss(n_classes)
        self.weights = w / w.sum()
        self.realizations, self.n_window, self.points = realizations, n_window, points
        self.taper = float(taper)
        self.k_max = int(k_max)
        #: the largest mean count the draws represent: the window's centre at the last
        #: counts they hold
        self.capacity = k_max - 0.5 * (n_window - 1)
        # nested draws: every count uses the same asperity slots, so count k + 1 is count
        # k plus one asperity; the per-count estimates are then correlated and the
        # expectation varies smoothly with the Poisson mean (independent draws per count
        # give it ripples of about one chi2 in the column fits)
        base = make_draws(jax.random.PRNGKey(seed), (realizations, k_max))
        self.draws = type(base)(*(jnp.broadcast_to(x[None], (k_max + 1,) + x.shape) for x in base))
        self.model = DLVOModel(vdw="gregory", edl="hhf")


def _dlvo_params(c, zeta_colloid):
    # c: a column's conditions, or the arrays of several (_condition_arrays, with hamaker)
    hamaker = c["hamaker"] if "hamaker" in c else HAMAKER[c["medium"]]
    return DLVOParams(radius=0.5e-6 * c["colloid_um"], hamaker=hamaker, zeta_particle=zeta_colloid,
                      zeta_surface=1e-3 * c["zeta_collector_mV"], ionic_strength=c["IS_mM"], temperature=TEMPERATURE)


def _condition_arrays(conditions):
    """The fields of several columns that the attachment step reads, as arrays (one
    entry per column), so that the columns batch into one vmapped computation."""
    return {"colloid_um": jnp.asarray([c["colloid_um"] for c in conditions], float),
            "hamaker": jnp.asarray([HAMAKER[c["medium"]] for c in conditions], float),
            "zeta_colloid_mV": jnp.asarray([c["zeta_colloid_mV"] for c in conditions], float),
            "zeta_collector_mV": jnp.asarray([c["zeta_collector_mV"] for c in conditions], float),
            "IS_mM": jnp.asarray([c["IS_mM"] for c in conditions], float)}


def mean_count(v, c):
    """The Poisson mean asperity count lambda under a colloid of column ``c`` at the
    roughness of ``v`` (the same for every charge class)."""
    return mean_asperity_count(_dlvo_params(c, 1e-3 * c["zeta_colloid_mV"]),
                               Roughness(v["asperity_radius"], v["coverage"]))


def class_rates(v, c, numerics: PhysicalNumerics):
    """Per-class ln alpha_p (natural log), ln alpha_sec and the secondary-well depth (kT)
    for an unfavourable column ``c``; arrays of shape (n_classes,). ln alpha_p is NaN
    where the mean asperity count exceeds ``numerics.capacity`` (the draws hold too few
    asperities for that surface: a fit's step there is rejected, and a fit or a
    prediction that starts there stops with an error naming the limit). One column of
    :func:`class_rates_many`."""
    la, lsec, depth = class_rates_many(v, [c], numerics)
    return la[0], lsec[0], depth[0]


def class_rates_many(v, conditions, numerics: PhysicalNumerics):
    """:func:`class_rates` of several unfavourable columns in one vmapped computation:
    one copy of the barrier and attachment graph for any number of columns, which is
    what a fit over many columns compiles.

    Args:
        v: shared parameter values by name (``PHYSICAL_PARAMETERS``; may be traced).
        conditions: the columns' :class:`ColumnConditions`.
        numerics: the model's :class:`PhysicalNumerics`.

    Returns:
        (ln alpha_p, ln alpha_sec, depth in kT), each of shape (n_columns, n_classes),
        or (n_columns, n_classes + 1) where ``v`` holds ``fast_zeta_ratio`` (the fast
        fraction's class last).
    """
    if not conditions:
        e = jnp.zeros((0, len(numerics.weights)))
        return e, e, e
    arr = _condition_arrays(conditions)
    rough = Roughness(v["asperity_radius"], v["coverage"])
    nodes = jnp.asarray(numerics.nodes)

    def column(a):
        ok = mean_count(v, a) <= numerics.capacity

        def one(zp):
            p = _dlvo_params(a, zp)
            la = log_attachment_efficiency_rough(p, rough, numerics.model, numerics.draws, numerics.n_window,
                                                 numerics.points, normalised=True, taper=numerics.taper)
            depth = -to_kT(find_barrier(p, numerics.model).secondary_min, TEMPERATURE)
            return jnp.where(ok, la, jnp.nan), log_secondary_minimum_capture(depth), depth

        zetas = 1e-3 * a["zeta_colloid_mV"] * jnp.exp(v["zeta_spread"] * nodes)
        if "fast_zeta_ratio" in v:   # the fast fraction as a low-charge population
            zetas = jnp.concatenate([zetas, (1e-3 * a["zeta_colloid_mV"] * v["fast_zeta_ratio"])[None]])
        return jax.vmap(one)(zetas)

    return jax.vmap(column)(arr)


def check_capacity(v, conditions, numerics: PhysicalNumerics):
    """Raise a ValueError, naming the roughness and the limit, when the mean asperity
    count of an unfavourable column at ``v`` exceeds the draws' capacity (host-side, before
    a fit or a prediction starts)."""
    for c in conditions:
        if c["favourable"]:
            continue
        lam = float(mean_count({k: float(v[k]) for k in ("asperity_radius", "coverage")}, c))
        if not lam <= numerics.capacity:
            raise ValueError(
                f"asperity_radius = {float(v['asperity_radius']):.3g} m and coverage = {float(v['coverage']):.3g} give "
                f"{lam:.0f} asperities on average under a colloid ({c['medium']}, {c['IS_mM']:g} mM); the column "
                f"model's draws hold at most {numerics.capacity:.0f} (k_max = {numerics.k_max}): use a larger "
                "radius, a smaller coverage or a larger k_max")


def physical_systems_batch(v, conditions, numerics: PhysicalNumerics):
    """The physical model's systems of several columns, stacked along a leading axis for
    one vmapped solve (module docstring): one system per charge class and one for the fast
    fraction for an unfavourable column, one for a favourable column (direct attachment at
    every collision). States:
    ``PHYSICAL_STATES``; every system has the same four, so that all batch together.

    Args:
        v: shared parameter values by name (``PHYSICAL_PARAMETERS``; may be traced).
        conditions: the columns' :class:`ColumnConditions`.
        numerics: the model's :class:`PhysicalNumerics`.

    Returns:
        (systems, weights): a :class:`ColumnSystem` whose fields have a leading axis of
        n_systems (rates in 1/PV; an unfavourable column has its charge classes and then
        its fast fraction), and an array (n_columns, n_systems) of the population weights
        that make each column's curves from the systems' (its rows sum to 1; traced in
        ``fast_fraction``, which is 0 where ``v`` does not hold it, as in results written
        before the term existed).
    """
    n_cls = len(numerics.weights)
    unf = [i for i, c in enumerate(conditions) if not c["favourable"]]
    fav = [i for i, c in enumerate(conditions) if c["favourable"]]

    def kc_of(idx):   # k_c in 1/PV: collision_rate times the medium's transport factor
        base = jnp.asarray([collision_rate(conditions[i]) for i in idx], float)
        factor = jnp.stack([jnp.asarray(v["transport_" + conditions[i]["medium"]], float) for i in idx])
        return base * factor

    def direct(kc):   # systems that attach at every collision (favourable; the fast fraction)
        return jnp.zeros(kc.shape + (4, 4), kc.dtype).at[..., 3, 0].set(kc)

    blocks = []
    f_fast = jnp.asarray(v.get("fast_fraction", 0.0), float)
    n_unf_sys = n_cls + 1                     # the charge classes and the fast fraction
    if unf:
        la, lsec, depth = class_rates_many(v, [conditions[i] for i in unf], numerics)
        kc = kc_of(unf)[:, None]
        t_pv = jnp.asarray([COLUMN_LENGTH / (conditions[i]["velocity_mday"] / 86400.0) for i in unf],
                           float)[:, None]                          # seconds per pore volume
        a_p = jnp.exp(la)
        hold = jax.nn.sigmoid((depth - v["contact_threshold"]) / jnp.asarray(v.get("contact_width", 1.0), float))
        a_m = a_p + (1.0 - a_p) * v["p_contact"] * hold
        # a colloid captured in the secondary well of a grain is held at a contact of
        # that same grain with probability same_grain p_contact h(depth), before it
        # leaves the grain (0 where v does not hold it: the colloid first leaves)
        q = jnp.asarray(v.get("same_grain", 0.0), float) * v["p_contact"] * hold
        a_sec = jnp.exp(lsec)
        k_a = kc * (a_p + (1.0 - a_p) * a_sec * q)                   # bulk -> attached
        k_w = kc * (1.0 - a_p) * a_sec * (1.0 - q)                   # bulk -> near-surface
        k_r = v["escape_prefactor"] * t_pv * jnp.exp(-jnp.maximum(depth, 0.0))   # well -> out
        r = jnp.zeros(la.shape + (4, 4), la.dtype)
        r = r.at[..., 3, 0].set(k_a).at[..., 1, 0].set(k_w).at[..., 0, 1].set(k_r)
        r = r.at[..., 3, 1].set(kc * a_m).at[..., 2, 1].set(jnp.broadcast_to(kc * v["p_crawl"], la.shape))
        r = r.at[..., 1, 2].set(k_r).at[..., 3, 2].set(v["surface_velocity"] * kc * a_m)
        if "fast_zeta_ratio" in v:
            # the fast fraction is the last class: colloids of zeta ratio x the measured
            blocks.append(r.reshape((-1, 4, 4)))
        else:
            # the fast fraction attaches at every collision, as on a favourable surface
            blocks.append(jnp.concatenate([r, direct(kc)], axis=1).reshape((-1, 4, 4)))
    if fav:
        blocks.append(direct(kc_of(fav)))
    rates = jnp.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    n_sys = rates.shape[0]
    w_cls, w_fast, w_fav = (np.zeros((len(conditions), n_sys)) for _ in range(3))
    for k, i in enumerate(unf):
        w_cls[i, k * n_unf_sys:k * n_unf_sys + n_cls] = numerics.weights
        w_fast[i, k * n_unf_sys + n_cls] = 1.0
    for k, i in enumerate(fav):
        w_fav[i, len(unf) * n_unf_sys + k] = 1.0
    weights = w_fav + (1.0 - f_fast) * w_cls + f_fast * w_fast
    one, z = jnp.ones(()), jnp.zeros(())
    vel = jnp.broadcast_to(jnp.stack([one, one, jnp.asarray(v["surface_velocity"], float), z]), (n_sys, 4))
    disp = jnp.broadcast_to(1.0 / jnp.asarray(v["peclet"], float), (n_sys,))
    return ColumnSystem(vel, disp, rates, None), weights


def physical_systems(v, c, n_cells, numerics: PhysicalNumerics):
    """The physical model's systems (one per charge class and one for the fast fraction;
    one for a favourable column) and weights for column conditions ``c`` at shared parameter values ``v``: one
    column of :func:`physical_systems_batch`, as a list of :class:`ColumnSystem`."""
    batch, weights = physical_systems_batch(v, [c], numerics)
    systems = [ColumnSystem(batch.velocity[j], batch.dispersion[j], batch.rates[j], None)
               for j in range(batch.rates.shape[0])]
    return systems, list(weights[0])
