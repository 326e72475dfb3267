"""Column models and curve fits: gradients against central differences, analytic limits,
recovery of known parameters, the prediction path and bad input."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.column.analytic import van_genuchten_alves_steady
from foulingjax.column.curves import ColumnCurves, SEGMENT_MIDS_M, load_curves, peaked, zeta_model
from foulingjax.column.fit import Bounded, CurveObjective, fit_structure, predict_curves
from foulingjax.column.models import (PHYSICAL_PARAMETERS, PhysicalNumerics, collision_rate, conditions_of,
                                      physical_systems)
from foulingjax.column.solver import make_grid, solve_split

jax.config.update("jax_enable_x64", True)

SMALL = dict(n_classes=3, realizations=2, points=80, k_max=40)


def _two_columns():
    cols = {c.column_id: c for c in load_curves()}
    return [cols["glass-R"], cols["quartz-E"]]   # one unfavourable, one favourable


def test_data_file_holds_the_li_columns():
    cols = load_curves()
    assert len(cols) == 18
    assert sum(c.favourable for c in cols) == 6
    # the peaked profiles of the IHOP records: quartz S, V, Y, AB, AE, AH
    assert sorted(c.column_id for c in cols if peaked(c.rp_log10)) == sorted(
        ["quartz-S", "quartz-V", "quartz-Y", "quartz-AB", "quartz-AE", "quartz-AH"])


def test_zeta_model_passes_through_the_measured_values():
    # colloid -64 / -50 / -40 mV at 6 / 20 / 50 mM: a line in log10 IS within 1.5 mV
    for is_mm, z in ((6.0, -64.0), (20.0, -50.0), (50.0, -40.0)):
        assert abs(zeta_model("colloid", is_mm) - z) < 1.5
    # two quartz points: exact
    assert abs(zeta_model("quartz", 6.0) + 83.0) < 1e-9 and abs(zeta_model("quartz", 20.0) + 69.0) < 1e-9
    # more negative at lower ionic strength
    assert zeta_model("quartz", 1.0) < zeta_model("quartz", 6.0)


def test_favourable_plateau_is_clean_bed_filtration():
    # alpha = 1: the physical model is first-order loss at k_c, whose steady effluent is the
    # van Genuchten-Alves steady state at the outlet (within the finite-column O(d) term)
    c = conditions_of("glass", 0.98, 4.0, 10.0, favourable=True)
    v = {k: jnp.asarray(x[0]) for k, x in PHYSICAL_PARAMETERS.items()}
    systems, w = physical_systems(v, c, 100, PhysicalNumerics(**SMALL))
    sol = solve_split(systems[0], make_grid(100, 3.0, 4.0))
    kc = collision_rate(c, 1.0)
    plateau = float(sol.effluent[int(2.5 * 100)])
    ref = van_genuchten_alves_steady(1.0, 1 / 150.0, kc)
    assert abs(plateau / ref - 1) < 0.05
    # and exp(-k_c) (no dispersion; dispersion raises it by ~k_c^2 d = 17 % here) within
    # 25 %: a factor-2 error in eta0 or L changes the plateau by a factor exp(k_c) ~ 160
    assert abs(plateau / math.exp(-kc) - 1) < 0.25


def test_physical_observable_gradient_matches_central_differences():
    obj = CurveObjective(_two_columns(), n_cells=20)
    num = PhysicalNumerics(**SMALL)
    tr = Bounded(PHYSICAL_PARAMETERS)
    z0 = tr.to_z({k: x[0] for k, x in PHYSICAL_PARAMETERS.items()})

    def loss(z):
        return jnp.sum(obj.residuals_physical(tr.from_z(z), num) ** 2)

    f = jax.jit(loss)
    g = np.asarray(jax.jit(jax.grad(loss))(z0))
    h = 1e-5
    fd = np.array([(f(z0.at[i].add(h)) - f(z0.at[i].add(-h))) / (2 * h) for i in range(len(z0))])
    # common random numbers: the estimator is smooth, the agreement is that of the
    # difference formula (h^2), not of a Monte Carlo error
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))
    assert np.all(np.abs(g) > 0)


def test_physical_model_is_finite_at_the_edges_of_its_ranges():
    obj = CurveObjective(_two_columns(), n_cells=20)
    num = PhysicalNumerics(**SMALL)
    for edge in (1, 2):
        v = {k: jnp.asarray(x[edge]) for k, x in PHYSICAL_PARAMETERS.items()}
        r = obj.residuals_physical(v, num)
        assert np.all(np.isfinite(np.asarray(r)))


def _synthetic_column(obj_grid_cells=60, k_att=1.3):
    c = load_curves()[5]  # glass-R: its pore volumes and conditions
    from foulingjax.column.fit import _curve_arrays, model_curves
    from foulingjax.column.models import structure_systems

    arr = _curve_arrays([c])
    systems, w = structure_systems("one_site", {"k_att": jnp.asarray(k_att)}, 1 / 150.0, obj_grid_cells)
    b, r = model_curves(systems, w, make_grid(obj_grid_cells, 3.0, 10.0), arr["pv"][0], arr["log10_scale"][0])
    return ColumnCurves(c.column_id, c.medium, c.colloid_um, c.velocity_mday, c.IS_mM, c.chemistry, c.condition_id,
                        c.c0_per_ml, c.btec_pv, np.asarray(b), np.zeros_like(c.btec_censored), c.rp_depth_m,
                        np.asarray(r))


def test_structure_fit_recovers_a_known_rate():
    col = _synthetic_column()
    obj = CurveObjective([col], n_cells=60)
    vals, chi2 = fit_structure(obj, "one_site", 0)
    assert abs(vals["k_att"] / 1.3 - 1) < 1e-3
    assert chi2 < 1e-6


def test_prediction_needs_only_conditions_and_c0():
    v = {k: x[0] for k, x in PHYSICAL_PARAMETERS.items()}
    rows = [{"medium": "quartz", "colloid_um": 1.1, "velocity_mday": 4.0, "IS_mM": 6.0, "C0_per_mL": 3.3e6},
            {"medium": "glass", "colloid_um": 2.0, "velocity_mday": 8.0, "IS_mM": 20.0, "C0_per_mL": 3e6,
             "injection_pv": 2.0}]
    recs = predict_curves(v, rows, n_cells=20, numerics=PhysicalNumerics(**SMALL))
    assert [r["medium"] for r in recs] == ["quartz", "glass"]
    for r, row in zip(recs, rows):
        pv = np.array(r["btec"]["pore_volumes"])
        assert pv[0] == 0.0 and pv[-1] == 10.0
        np.testing.assert_allclose(r["rp"]["depth_m"], SEGMENT_MIDS_M)
        # mass balance: the retained colloids are at most the injected ones
        from foulingjax.column.curves import COLUMN_AREA, COLUMN_LENGTH
        f = 0.36 if row["medium"] == "quartz" else 0.375
        injected = row["C0_per_mL"] * 1e6 * f * COLUMN_AREA * COLUMN_LENGTH * row.get("injection_pv", 3.0)
        assert np.sum(10.0 ** np.array(r["rp"]["log10_retained_per_segment"])) <= injected * (1 + 1e-9)
        json.dumps(r)


@pytest.mark.parametrize("args, match", [
    (("sand", 1.1, 4.0, 6.0), "medium"),
    (("glass", -1.0, 4.0, 6.0), "colloid_um"),
    (("glass", 1.1, float("nan"), 6.0), "velocity_mday"),
    (("glass", 1.1, 4.0, 0.0), "IS_mM"),
])
def test_bad_conditions_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        conditions_of(*args)


def test_bad_c0_is_refused():
    v = {k: x[0] for k, x in PHYSICAL_PARAMETERS.items()}
    with pytest.raises(ValueError, match="C0_per_mL"):
        predict_curves(v, [{"medium": "glass", "colloid_um": 1.1, "velocity_mday": 4.0, "IS_mM": 6.0,
                            "C0_per_mL": -3.0}], n_cells=20, numerics=PhysicalNumerics(**SMALL))
