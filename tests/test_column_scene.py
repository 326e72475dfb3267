"""foulingjax run column: favourable limit (no barrier: alpha = 1 and the plateau is the
clean-bed value with the Tufenkji-Elimelech eta0, recomputed here from the formulas of
the data README), roughness raises alpha above the smooth-surface value, input errors."""

import json
import math

import numpy as np
import pytest

from foulingjax.cli import main


def _te_eta0(dp, dc, f, v_pore, A, rho_p, rho_f=998.0, mu=9.8e-4, T=298.2):
    kT = 1.380649e-23 * T
    U = f * v_pore
    ap = dp / 2
    g = (1 - f) ** (1 / 3)
    As = 2 * (1 - g**5) / (2 - 3 * g + 3 * g**5 - 2 * g**6)
    NR, NPe = dp / dc, U * dc / (kT / (6 * math.pi * mu * ap))
    NvdW, NA = A / kT, A / (12 * math.pi * mu * ap**2 * U)
    NG = 2 * ap**2 * (rho_p - rho_f) * 9.80665 / (9 * mu * U)
    return (2.4 * As ** (1 / 3) * NR**-0.081 * NPe**-0.715 * NvdW**0.052
            + 0.55 * As * NR**1.675 * NA**0.125 + 0.22 * NR**-0.24 * NG**1.11 * NvdW**0.053)


def test_favourable_limit_matches_clean_bed_filtration(tmp_path, capsys):
    rc = main(["run", "column", "--ionic-strength", "300", "--zeta-colloid", "-5", "--zeta-collector", "-5",
               "--velocity", "2", "--out", str(tmp_path / "c.h5"), "--plot", "", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    eta0 = _te_eta0(1.1e-6, 5.1e-4, 0.375, 2.0 / 86400, 7.17e-21, 1055.0)
    assert d["eta0"][0] == pytest.approx(eta0, rel=1e-6)
    assert d["alpha"][0] == pytest.approx(1.0, abs=1e-9) and d["barrier_smooth_kT"][0] == 0.0
    assert d["c_c0_plateau"][0] == pytest.approx(math.exp(-1.5 * 0.625 * 0.2 * eta0 / 5.1e-4), rel=1e-6)
    assert (tmp_path / "c.h5").exists()


def test_roughness_raises_alpha_and_errors(tmp_path, capsys):
    rc = main(["run", "column", "--ionic-strength", "50,100", "--zeta-colloid", "-40,-30",
               "--zeta-collector", "-38,-30", "--realizations", "4", "--out", str(tmp_path / "c.h5"),
               "--plot", str(tmp_path / "c.png"), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    a, a_s = np.asarray(d["alpha"]), np.asarray(d["alpha_smooth"])
    assert np.all(a > a_s) and np.all(a <= 1.0)
    assert a[1] > a[0]  # more salt, lower barriers
    assert np.all(np.diff(d["c_c0_plateau"]) < 0)
    assert main(["run", "column", "--ionic-strength", "3"]) == 2
    assert "no measured zeta potentials at [3.0] mM" in capsys.readouterr().err
    assert main(["run", "column", "--porosity", "1.2", "--out", str(tmp_path / "x.h5")]) == 2
    assert "porosity must be in (0, 1)" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_scene_file_and_option_override(tmp_path, capsys):
    (tmp_path / "s.toml").write_text("ionic_strength = [300.0]\nzeta_colloid = [-5.0]\nzeta_collector = [-5.0]\n"
                                     "velocity = 8.0\nporosity = 0.36\n")
    rc = main(["run", "column", "--scene", str(tmp_path / "s.toml"), "--velocity", "2", "--plot", "",
               "--out", str(tmp_path / "c.h5"), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    # the file's porosity, the command line's velocity
    assert d["conditions"]["porosity"] == 0.36 and d["conditions"]["velocity"] == 2.0
    assert d["eta0"][0] == pytest.approx(_te_eta0(1.1e-6, 5.1e-4, 0.36, 2.0 / 86400, 7.17e-21, 1055.0), rel=1e-6)
    (tmp_path / "bad.toml").write_text("colour = 3\n")
    assert main(["run", "column", "--scene", str(tmp_path / "bad.toml")]) == 2
    assert "unknown key(s) colour" in capsys.readouterr().err
