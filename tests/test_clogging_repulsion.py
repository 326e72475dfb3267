"""Seed 001 sec. 3.2 and 4.4 on a small run of the pore scene at phi_0 = 10 %: strong
repulsion (60 F_h) suppresses capture (the adhesive checks are in test_pore_clogging.py);
the step controller keeps a repulsive run force-resolved.
Not asserted, because the model does not give it (closing note of issue 5, the scene's
module docstring): a delayed *first* capture under repulsion, and denser deposits at
30 F_h -- those appeared only in runs whose steps were limited by the displacement cap
(dt = 0.01: 80-122 attached by V_inj = 2 over three seeds; 16 at the force-resolved
dt = 0.0025)."""

import jax
import numpy as np
import pytest

from foulingjax.scenes.pore_clogging import CapController, PoreScene, run_pore_clogging


@pytest.fixture(autouse=True)
def _f32():
    jax.config.update("jax_enable_x64", False)
    yield
    jax.config.update("jax_enable_x64", True)


def _at(res, v):
    return int(res["n_attached"][np.searchsorted(res["v_inj"], v)])


def test_strong_repulsion_suppresses_capture_and_the_inlet_holds_the_suspension(capsys):
    # (a buffer of 400 slots: ~245 injected by V_inj = 2, the slots of those that left reused).
    # A fixed dt = 0.01 (--fixed-dt), for speed: at 60 F_h it is step-limited (asserted
    # below; 36 attached by V_inj = 2 at dt = 0.01 and 0.005 alike), and the force-resolved
    # run (adaptive step, down to dt/16) captures even fewer, 10 by V_inj = 2 (the slow
    # test below, and calibration/pore_repulsion.py --f 60 --v-inj-max 2): the
    # suppression asserted here holds in both
    res = run_pore_clogging(PoreScene(volume_fraction=0.1, f_pp=60.0, f_pw=60.0, v_inj_max=2.0, snapshots=0,
                                      n_max=400, adaptive_dt=False))
    # the particle-tight inlet keeps a repulsive suspension in: before anything can
    # reach the outlet (V_inj = 0.3: t = 6 a/U, the outlet 40 a away) every injected
    # particle is still in the domain (without it -- --no-inlet-barrier -- the
    # repulsion pushed fresh particles back out upstream)
    early = res["v_inj"] <= 0.3
    assert res["n_injected"][early][-1] > 30
    np.testing.assert_array_equal(res["n_in_domain"][early], res["n_injected"][early])
    # seed 001 sec 3.2 / 4.4: at 60 F_h the flow can hardly push particles over the
    # barriers. Of the ~245 particles injected by V_inj = 2 fewer than a quarter are
    # captured (an adhesive 10 % suspension captures ~105 by then, and ~70 of the ~60
    # injected over V_inj 1.5-2: it also sweeps up the backlog), and capture has
    # stalled: less than a tenth of what is injected over V_inj 1.5-2 is captured
    assert res["n_attached"][-1] < 0.25 * res["n_injected"][-1]
    injected_late = res["n_injected"][-1] - res["n_injected"][np.searchsorted(res["v_inj"], 1.5)]
    assert injected_late > 50
    assert res["n_attached"][-1] - _at(res, 1.5) < 0.1 * injected_late
    # the suspension's pair forces at 60 F_h reach several U: many steps hit the
    # displacement cap, and the command says so (stderr), naming --dt
    assert 0.01 < res["capped_fraction"] <= 1.0
    from foulingjax.cli import _warn_capped

    _warn_capped(res)
    assert "--dt" in capsys.readouterr().err


def test_step_controller_keeps_a_repulsive_run_force_resolved_and_keeps_time():
    # 30 F_h, phi_0 = 10 %, up to V_inj = 0.25 (32 injected). With a fixed dt = 0.01,
    # 45 % of the free particle-steps of this run hit the 0.05 a cap
    # (the suspension's own repulsion drives it at ~10 U); the controller halves the step
    # until the cap no longer binds
    s = PoreScene(f_pp=30.0, f_pw=30.0, v_inj_max=0.25, n_max=80, snapshots=0)
    res = run_pore_clogging(s)
    assert res["capped_fraction"] < s.cap_tolerance
    assert res["rejected_blocks"] > 0 and res["dt_min"] <= s.dt / 4
    # time is the sum of the steps actually taken: V_inj advances by block x dt_i / L
    # for each accepted block, and injection keeps to t_injec through the step changes
    v, dt = res["v_inj"], res["dt"]
    np.testing.assert_allclose(np.diff(v), s.coupling_interval * dt[1:] * s.velocity / s.pore_start, rtol=1e-9)
    assert len(np.unique(dt)) >= 2
    t = v * s.pore_start / s.velocity
    np.testing.assert_allclose(res["n_injected"], t / res["t_injec"], atol=1.5)


def test_cap_controller_rule():
    c = CapController(tolerance=0.01, calm=3, max_halvings=2)
    assert c.judge(10, 1000) == (True, 1.0)          # 1 %: at the tolerance, accepted
    assert c.judge(11, 1000) == (False, 0.5)         # above it: rerun at half the step
    assert c.judge(11, 1000) == (False, 0.25)
    assert c.judge(500, 1000) == (True, 0.25)        # the smallest step: accepted, capped
    assert [c.judge(0, 1000) for _ in range(3)] == [(True, 0.25), (True, 0.25), (True, 0.5)]
    assert c.judge(1, 1000) == (True, 0.5)           # a capped step restarts the calm count
    assert [c.judge(0, 1000) for _ in range(6)][-1] == (True, 1.0)
    assert [c.judge(0, 1000) for _ in range(6)][-1] == (True, 1.0)  # never above dt
    assert c.rejected == 2


@pytest.mark.slow
def test_strong_repulsion_suppresses_capture_force_resolved():
    # the force-resolved version of the first test (adaptive step; ~3 min): at 60 F_h the
    # step settles at dt/16, and capture stalls from V_inj ~ 0.5 (6 / 8 / 9 attached by
    # V_inj = 0.5 / 1 / 1.5 of ~185 injected; most of the suspension is pushed through
    # the pore and out)
    s = PoreScene(volume_fraction=0.1, f_pp=60.0, f_pw=60.0, v_inj_max=1.5, snapshots=0, n_max=300)
    res = run_pore_clogging(s)
    assert res["capped_fraction"] < s.cap_tolerance and res["dt_min"] <= s.dt / 8
    assert res["n_attached"][-1] < 0.1 * res["n_injected"][-1]
    injected_late = res["n_injected"][-1] - res["n_injected"][np.searchsorted(res["v_inj"], 1.0)]
    assert injected_late > 40
    assert res["n_attached"][-1] - _at(res, 1.0) < 0.1 * injected_late
