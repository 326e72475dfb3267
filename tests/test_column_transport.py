"""eta0 taken from the favourable columns (``data.transport = "favourable-columns"``):
the factor is the measured single-collector efficiency of the favourable column over
the Tufenkji-Elimelech value, computed here independently from the clean-bed filtration
relation of the data README; conditions without a favourable column are refused."""

import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_factor_is_measured_over_correlation():
    from foulingjax.calibrate import columns
    from foulingjax.calibrate.column_fit import favourable_transport_factors
    from foulingjax.calibrate.datasets import load_dataset
    from foulingjax.deposition import tufenkji_elimelech_eta0

    ds = load_dataset(ROOT / "calibration" / "data" / "johnson_columns_li.csv")
    fac = favourable_transport_factors(ds)
    assert set(fac) == {(m, v) for m in ("glass", "quartz") for v in (2.0, 4.0, 8.0)}
    for c in columns.conditions(ds, chemistry="favorable"):
        f = columns.POROSITY[c["medium"]]
        lg = columns.plateau(ds, c["condition_id"])[0]
        # C/C0 = exp(-(3/2)(1 - f) L eta / d_c) with alpha = 1
        eta = -math.log(10.0**lg) * columns.COLLECTOR_DIAMETER / (1.5 * (1 - f) * columns.COLUMN_LENGTH)
        te = float(tufenkji_elimelech_eta0(c["colloid_um"] * 1e-6, columns.COLLECTOR_DIAMETER, f,
                                           f * c["velocity_mday"] / 86400.0, columns.HAMAKER[c["medium"]],
                                           columns.PARTICLE_DENSITY, 998.0, columns.VISCOSITY,
                                           columns.TEMPERATURE)["eta0"])
        np.testing.assert_allclose(fac[(c["medium"], c["velocity_mday"])], eta / te, rtol=1e-10)
    # the correlation is within a factor 2 of these favourable columns (its stated scatter)
    assert all(0.5 < v < 2.0 for v in fac.values())


def test_corrected_eta0_enters_the_observed_alpha(tmp_path):
    from foulingjax.calibrate.column_fit import apply_transport, load_column_problem

    prob = load_column_problem(ROOT / "calibration" / "li_quartz.toml")
    text = (ROOT / "calibration" / "li_quartz.toml").read_text().replace(
        'transport = "favourable-columns"', 'transport = "tufenkji-elimelech"')
    text = text.replace('file = "data/', f'file = "{ROOT}/calibration/data/')
    text = text.replace('zeta_file = "data/', f'zeta_file = "{ROOT}/calibration/data/')
    (tmp_path / "te.toml").write_text(text)
    te = load_column_problem(tmp_path / "te.toml")
    k = prob.transport_factors[("quartz", 4.0)]
    # alpha_obs is proportional to 1 / eta0: log10 alpha shifts by -log10(factor)
    np.testing.assert_allclose(prob.data, te.data - math.log10(k), rtol=0, atol=1e-12)
    np.testing.assert_allclose(prob.sigma, te.sigma, rtol=1e-12)
    with pytest.raises(ValueError, match="no favourable column at quartz 5 m/day"):
        apply_transport(dict(prob.conditions[0], velocity_mday=5.0), prob.transport_factors)
    (tmp_path / "bad.toml").write_text(text.replace('transport = "tufenkji-elimelech"', 'transport = "happel"'))
    with pytest.raises(ValueError, match="data.transport must be one of"):
        load_column_problem(tmp_path / "bad.toml")
