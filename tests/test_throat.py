"""The pore-throat scene of Amir Hosseini & Tahmasebi (2023), composed on the
simulation layer: geometry and rates from the paper, particle bookkeeping, the
command line."""

import json
import math

import numpy as np
import pytest

from foulingjax.cli import main
from foulingjax.errors import StabilityError
from foulingjax.scenes.throat import INJECTION_RATES, ThroatScene, run_throat


def test_case_rates_are_the_papers_table_5():
    assert len(INJECTION_RATES) == 10
    assert ThroatScene(case=1).velocity == pytest.approx(0.12e-6)
    assert ThroatScene(case=6).velocity == pytest.approx(0.42e-6)
    assert ThroatScene(case=10).velocity == pytest.approx(1.2e-6)
    # neighbouring cases 1-9 differ by 0.06 um/s
    np.testing.assert_allclose(np.diff(INJECTION_RATES[:9]), 0.06, atol=1e-12)


def test_too_stiff_an_attraction_is_refused_with_the_limit():
    with pytest.raises(StabilityError, match="min_separation.*smallest stable value"):
        ThroatScene(case=1, min_separation=1e-8).validate()
    ThroatScene(case=1, dlvo=False, min_separation=1e-8).validate()  # no attraction: no limit


def test_short_run_conserves_particles_and_injects_at_the_inlet_fraction():
    s = ThroatScene(case=10, injected_volumes=0.4, volume_fraction=0.02, dlvo=False)
    r = run_throat(s)
    n_in = r["n_before"] + r["n_throat"] + r["n_after"]
    np.testing.assert_array_equal(r["n_injected"], n_in + r["n_left"])
    # injected = flux x time x volume fraction / particle volume, in particle radii:
    # V_inj L W H phi / (4/3 pi), with L the shortened channel length
    a = 0.5 * s.particle_diameter
    L = (300 + 150 + 200) * s.length_factor * 1e-6 / a
    W, H = 100e-6 / a, 40e-6 / a
    expected = r["v_inj"][-1] * L * W * H * s.volume_fraction / (4.0 / 3.0 * math.pi)
    assert abs(r["n_injected"][-1] - expected) <= 1.5
    # nothing has reached the throat's far end within 0.4 channel volumes of plug flow
    # (the throat starts at 300 / 650 of the length)
    assert r["n_left"][-1] == 0
    assert 0.0 < r["permeability_ratio"][-1] <= 1.0 + 1e-6


def test_command_line_json_keys(tmp_path, capsys):
    out = tmp_path / "t.h5"
    rc = main(["run", "throat", "--case", "10", "--no-dlvo", "--injected-volumes", "0.05", "--json",
               "--out", str(out), "--plot", ""])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert isinstance(d["clogged"], bool)
    assert len(d["concentration_before_throat"]) == len(d["v_inj"]) > 0
    assert d["permeability_ratio"] and d["injection_rate_m_s"] == pytest.approx(1.2e-6)
    assert out.exists()
