"""Agbangla et al. (2014) sec. 3.2 and 4.4 on the pore scene at phi_0 = 10 %: strong repulsion (60 F_h)
stalls capture (the slow test, to V_inj = 1.5; the adhesive checks are in
test_pore_clogging.py); the step controller keeps a repulsive run force-resolved and
the inlet holds the suspension (the default run, to V_inj = 0.4).
Not asserted, because the model does not give it (the scene's
module docstring): a delayed *first* capture under repulsion, and denser deposits at
30 F_h -- those appeared only in runs whose steps were limited by the displacement cap
(dt = 0.01: 80-122 attached by V_inj = 2 over three seeds; 16 at the force-resolved
dt = 0.0025)."""

import jax
import numpy as np
import pytest

from foulingjax.scenes.pore_clogging import PoreScene, run_pore_clogging


@pytest.fixture(autouse=True)
def _f32():
    jax.config.update("jax_enable_x64", False)
    yield
    jax.config.update("jax_enable_x64", True)


def _at(res, v):
    return int(res["n_attached"][np.searchsorted(res["v_inj"], v)])


def test_strong_repulsion_is_force_resolved_and_the_inlet_holds_the_suspension():
    # 60 F_h to V_inj = 0.4 (~50 injected; 70 slots): the small sibling of the slow
    # test below, which runs to V_inj = 1.5 and checks that capture stalls and the
    # suspension is pushed out through the pore. The adaptive step goes to dt/8 by 0.4
    # (dt/16 later on) and keeps the run force-resolved
    s = PoreScene(volume_fraction=0.1, f_pp=60.0, f_pw=60.0, v_inj_max=0.4, snapshots=0, n_max=70)
    res = run_pore_clogging(s)
    assert res["capped_fraction"] < s.cap_tolerance and res["dt_min"] <= s.dt / 8
    v = res["v_inj"]
    # the particle-tight inlet keeps a repulsive suspension in: until the front can
    # reach the outlet (V_inj = 0.2: t = 4 a/U, the outlet 40 a away, the front driven
    # at ~7 U by the suspension's own repulsion) every injected particle is in the
    # domain (without it -- --no-inlet-barrier -- the repulsion pushes fresh particles
    # back out upstream)
    early = v <= 0.2
    assert res["n_injected"][early][-1] > 20
    np.testing.assert_array_equal(res["n_in_domain"][early], res["n_injected"][early])
    # the step controller: time is the sum of the steps actually taken (V_inj advances
    # by block x dt_i / L for each accepted block) and injection keeps to t_injec
    # through the step changes
    dt = res["dt"]
    assert res["rejected_blocks"] > 0 and len(np.unique(dt)) >= 3
    np.testing.assert_allclose(np.diff(v), s.coupling_interval * dt[1:] * s.velocity / s.pore_start, rtol=1e-9)
    np.testing.assert_allclose(res["n_injected"], v * s.pore_start / s.velocity / res["t_injec"], atol=1.5)
    assert "warning" not in _warning(res)


def test_a_fixed_step_is_step_limited_under_repulsion_and_the_command_says_so():
    # 30 F_h, phi_0 = 10 %, with the step fixed at dt = 0.01 (--fixed-dt): the
    # suspension's own repulsion drives it at ~10 U, beyond the 0.05 a cap per step (to
    # V_inj = 0.25, 45 % of the free particle-steps are capped; the adaptive step brings
    # that below 1e-5), and the command warns (stderr), naming --dt and --fixed-dt
    fixed = run_pore_clogging(PoreScene(f_pp=30.0, f_pw=30.0, v_inj_max=0.1, n_max=40, snapshots=0,
                                        adaptive_dt=False))
    assert fixed["capped_fraction"] > 0.05 and fixed["rejected_blocks"] == 0
    assert np.all(fixed["dt"] == 0.01)
    assert "--dt" in _warning(fixed) and "--fixed-dt" in _warning(fixed)


def _warning(res):
    from foulingjax.simulation import DepositResult

    return "\n".join(DepositResult(res).warnings())


def test_the_command_notes_a_k_over_k0_above_one():
    from foulingjax.simulation import DepositResult

    def note(k):
        return "\n".join(DepositResult({"k_over_k0": np.asarray(k)}).warnings())

    # a deposit only lowers the conductance; a held repulsive suspension can raise it
    assert note([1.0, 0.9, 0.5]) == "" and note([1.0, 1.005]) == ""
    assert "1.08 > 1" in note([1.0, 1.08, 1.02]) and "inlet" in note([1.0, 1.08])


@pytest.mark.slow
def test_strong_repulsion_suppresses_capture_force_resolved():
    # the long version of the first test (adaptive step; ~3 min): at 60 F_h the step
    # settles at dt/16, and capture stalls from V_inj ~ 0.5 (6 / 8 / 9 attached by
    # V_inj = 0.5 / 1 / 1.5 of ~185 injected; most of the suspension is pushed through
    # the pore and out)
    s = PoreScene(volume_fraction=0.1, f_pp=60.0, f_pw=60.0, v_inj_max=1.5, snapshots=0, n_max=300)
    res = run_pore_clogging(s)
    assert res["capped_fraction"] < s.cap_tolerance and res["dt_min"] <= s.dt / 8
    # Agbangla et al. (2014) sec 3.2 / 4.4: at 60 F_h the flow can hardly push particles over the
    # barriers: fewer than a tenth of the injected particles are captured (an adhesive
    # 10 % suspension captures ~105 of the ~245 injected by V_inj = 2), capture has
    # stalled after the first contacts, and the suspension is pushed through the pore
    # and out instead
    assert res["n_attached"][-1] < 0.1 * res["n_injected"][-1]
    assert res["n_injected"][-1] - res["n_in_domain"][-1] > 0.3 * res["n_injected"][-1]
    injected_late = res["n_injected"][-1] - res["n_injected"][np.searchsorted(res["v_inj"], 1.0)]
    assert injected_late > 40
    assert res["n_attached"][-1] - _at(res, 1.0) < 0.1 * injected_late
