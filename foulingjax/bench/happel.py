"""``foulingjax bench happel``: the favourable single-collector efficiency eta_0 of the
Brownian-dynamics Happel-cell simulator (:func:`foulingjax.transport.sink.happel_sink_bd`:
diffusion, interception, sedimentation; no hydrodynamic retardation, no van der Waals)
against the Tufenkji-Elimelech (2004) correlation over particle sizes and pore
velocities, against the Levich-Happel diffusion asymptote, and against the favourable
Li columns (eta from the breakthrough plateau, clean-bed filtration with alpha = 1).

With ``hydrodynamics`` (``--hydrodynamics``) every condition is run a second time with
hydrodynamic retardation and van der Waals attraction (:func:`happel_sink_bd`
``hydrodynamics=True, hamaker=A``): the physics of the correlation's underlying numerical
solution, so that ratio (``ratio_bd_hydro_over_te``) is the like-for-like comparison.
Its far-field step resolves the diffusion layer; each particle's step shrinks to a_p / 4
near the grain (the adaptive step of :func:`happel_sink_bd`).

Conditions are the Li columns' (header of calibration/data/johnson_columns_li.csv): 510 um glass beads, porosity
0.375, latex density 1055 kg/m^3, viscosity 9.8e-4 Pa s, T = 298.2 K, A = 7.17e-21 J for
the correlation's N_vdW. The ratio BD / TE is reported, not forced to 1: the correlation
includes hydrodynamic retardation (which lowers diffusion and interception) and van der
Waals attraction (which raises them), the simulator neither.
"""

from __future__ import annotations

import math
import time

import numpy as np


def run_happel_bench(n=20000, diameters_um=(0.1, 0.3, 1.0, 2.0), velocities_mday=(2.0, 4.0, 8.0), seed=0,
                     layer_step=0.15, window_check=True, hydrodynamics=False, hydro_layer_step=0.05):
    """Run the Happel-cell benchmark (module docstring): Brownian-dynamics eta_0 against the
    Tufenkji & Elimelech (2004) correlation, the Levich-Happel asymptote and the
    favourable Li et al. (2004) columns.

    Args:
        n: particles per Brownian-dynamics run.
        diameters_um: particle diameters, um.
        velocities_mday: pore velocities, m/day.
        seed: PRNG seed.
        layer_step: step length sqrt(2 D dt) as a fraction of the diffusion-layer
            thickness a_c (A_s Pe)^(-1/3).
        window_check: also rerun d = 1 um at 4 m/day with a doubled injection window
            (that condition must be in the grid).
        hydrodynamics: also run every condition with hydrodynamic retardation and van der Waals attraction.
        hydro_layer_step: far-field ``layer_step`` of the hydrodynamic runs.

    Returns:
        A dict with ``rows`` (one per diameter and velocity: BD and correlation
        efficiencies, the Levich-Happel eta_D, their ratio, particles in flight, wall
        time), the min/max ratios, ``window_check``, ``favourable_columns`` (measured
        eta from the breakthrough plateau with alpha = 1 against BD and the correlation)
        and ``wall_time_s``.
    """
    import jax

    from ..calibrate import columns
    from ..calibrate.datasets import load_dataset
    from ..constants import BOLTZMANN
    from ..deposition import happel_parameter, tufenkji_elimelech_eta0
    from ..transport.sink import happel_sink_bd, levich_happel_eta
    from importlib.resources import files

    ac, rho, mu, T = 0.5 * columns.COLLECTOR_DIAMETER, columns.PARTICLE_DENSITY, columns.VISCOSITY, columns.TEMPERATURE

    def bd(d_um, v_mday, por, key, window_scale=1.0, hamaker=None):
        ap = 0.5 * d_um * 1e-6
        U = por * v_mday / 86400.0
        D = BOLTZMANN * T / (6 * math.pi * mu * ap)
        delta = ac * (float(happel_parameter(por)) * U * 2 * ac / D) ** (-1 / 3)
        if hamaker is None:
            return happel_sink_bd(key, n, ap, ac, por, U, temperature=T, viscosity=mu, particle_density=rho,
                                  dt=(layer_step * delta) ** 2 / (2 * D), window_scale=window_scale, chunk=200)
        # retardation + van der Waals: the far-field step resolves the diffusion layer, each
        # particle's step shrinks near the grain to a_p / 4 (adaptive_step)
        dt = (hydro_layer_step * delta) ** 2 / (2 * D)
        return happel_sink_bd(key, n, ap, ac, por, U, temperature=T, viscosity=mu, particle_density=rho,
                              dt=dt, window_scale=window_scale, chunk=200, hydrodynamics=True, hamaker=hamaker)

    rows = []
    key = jax.random.PRNGKey(seed)
    t0 = time.perf_counter()
    for d in diameters_um:
        for v in velocities_mday:
            key, k = jax.random.split(key)
            por = columns.POROSITY["glass"]
            t1 = time.perf_counter()
            r = bd(d, v, por, k)
            te = tufenkji_elimelech_eta0(d * 1e-6, 2 * ac, por, por * v / 86400.0, columns.HAMAKER["glass"], rho,
                                         998.0, mu, T)
            te = {kk: float(x) for kk, x in te.items()}
            rows.append({"diameter_um": d, "velocity_mday": v, "eta0_bd": r.value, "eta0_bd_se": r.value_se,
                         "eta0_te": te["eta0"], "eta_D_te": te["eta_D"], "eta_I_te": te["eta_I"],
                         "eta_G_te": te["eta_G"],
                         "eta_D_levich": levich_happel_eta(0.5 * d * 1e-6, ac, por, por * v / 86400.0, T, mu),
                         "ratio_bd_over_te": r.value / te["eta0"], "in_flight": r.in_flight,
                         "wall_s": time.perf_counter() - t1})
            if hydrodynamics:
                key, k = jax.random.split(key)
                t1 = time.perf_counter()
                rh = bd(d, v, por, k, hamaker=columns.HAMAKER["glass"])
                rows[-1].update({"eta0_bd_hydro": rh.value, "eta0_bd_hydro_se": rh.value_se,
                                 "ratio_bd_hydro_over_te": rh.value / te["eta0"],
                                 "ratio_bd_hydro_over_te_se": rh.value_se / te["eta0"],
                                 "in_flight_hydro": rh.in_flight, "wall_s_hydro": time.perf_counter() - t1})
    out = {"conditions": "510 um glass beads, porosity 0.375, latex 1055 kg/m3, mu 9.8e-4 Pa s, T 298.2 K",
           "particles_per_run": n, "rows": rows}
    ratios = np.asarray([r["ratio_bd_over_te"] for r in rows])
    out["ratio_bd_over_te_min"], out["ratio_bd_over_te_max"] = float(ratios.min()), float(ratios.max())
    if hydrodynamics:
        rh = np.asarray([r["ratio_bd_hydro_over_te"] for r in rows])
        out["ratio_bd_hydro_over_te_min"], out["ratio_bd_hydro_over_te_max"] = float(rh.min()), float(rh.max())
        out["hydrodynamics"] = ("universal hydrodynamic functions f1-f4 (foulingjax.transport.hydro), retarded "
                                "Gregory van der Waals with the glass Hamaker constant, sink at a 1 nm gap")
    if window_check:
        # doubling the injection window must not change eta (particles outside it do not deposit)
        key, k = jax.random.split(key)
        d, v = 1.0, 4.0
        base = next(r for r in rows if r["diameter_um"] == d and r["velocity_mday"] == v)
        r2 = bd(d, v, columns.POROSITY["glass"], k, window_scale=2.0)
        out["window_check"] = {"diameter_um": d, "velocity_mday": v, "eta0_default_window": base["eta0_bd"],
                               "eta0_double_window": r2.value, "se": math.hypot(base["eta0_bd_se"], r2.value_se)}
    # favourable Li columns (0.98 um, 10 mM): measured eta from the plateau with alpha = 1
    ds = load_dataset(files("foulingjax") / "data" / "johnson_columns_li.csv")
    fav = []
    for med in ("glass", "quartz"):
        por = columns.POROSITY[med]
        for c in columns.conditions(ds, medium=med, chemistry="favorable"):
            lg, _, _ = columns.plateau(ds, c["condition_id"])
            eta_meas = -lg * math.log(10) * 2 * ac / (1.5 * (1 - por) * columns.COLUMN_LENGTH)
            key, k = jax.random.split(key)
            r = bd(c["colloid_um"], c["velocity_mday"], por, k)
            te = float(tufenkji_elimelech_eta0(c["colloid_um"] * 1e-6, 2 * ac, por, por * c["velocity_mday"] / 86400.0,
                                               columns.HAMAKER[med], rho, 998.0, mu, T)["eta0"])
            fav.append({"condition_id": c["condition_id"], "medium": med, "diameter_um": c["colloid_um"],
                        "velocity_mday": c["velocity_mday"], "plateau_log10_c_c0": lg, "eta_measured": eta_meas,
                        "eta0_bd": r.value, "eta0_bd_se": r.value_se, "eta0_te": te,
                        "bd_over_measured": r.value / eta_meas, "te_over_measured": te / eta_meas})
            if hydrodynamics:
                key, k = jax.random.split(key)
                rh = bd(c["colloid_um"], c["velocity_mday"], por, k, hamaker=columns.HAMAKER[med])
                fav[-1].update({"eta0_bd_hydro": rh.value, "eta0_bd_hydro_se": rh.value_se,
                                "bd_hydro_over_measured": rh.value / eta_meas})
    out["favourable_columns"] = fav
    out["wall_time_s"] = time.perf_counter() - t0
    return out
