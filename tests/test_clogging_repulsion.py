"""Seed 001 sec. 3.2 and 4.2 on small runs of the pore scene at phi_0 = 10 %: strong
repulsion (60 F_h) suppresses capture, and a grown deposit under repulsion (30 F_h) is
denser (higher coordination) than the dendritic adhesive one. What the model does not
reproduce (repulsion does not delay the *first* capture here) is in the closing note of
issue 5 and in the scene's module docstring."""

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


def test_strong_repulsion_suppresses_capture_and_repulsive_deposits_are_denser():
    base = dict(volume_fraction=0.1, snapshots=0)
    adh = run_pore_clogging(PoreScene(v_inj_max=3.0, **base))
    rep = run_pore_clogging(PoreScene(f_pp=30.0, f_pw=30.0, v_inj_max=3.0, **base))
    strong = run_pore_clogging(PoreScene(f_pp=60.0, f_pw=60.0, v_inj_max=2.0, **base))
    # particles are conserved and capture starts when they reach the pore (adhesive):
    # injection follows t_injec = (4/3 pi a^3) / (phi_0 S U) (seed 001); nothing can be
    # captured before the first particles travel the L = 20.16 a from the inlet
    i = np.searchsorted(adh["v_inj"], 1.2)
    assert adh["n_injected"][i] == pytest.approx(adh["v_inj"][i] * 20.16 / adh["t_injec"], abs=3)
    assert adh["v_inj_first_capture"] > 0.6
    assert np.all(np.diff(adh["n_attached"]) >= 0)  # irreversible adhesion
    assert np.all(adh["k_over_k0"] <= 1.0 + 1e-6)
    # the particle-tight inlet keeps a repulsive suspension in: before anything can
    # reach the outlet (V_inj = 0.3: t = 6 a/U, the outlet 40 a away) every injected
    # particle is still in the domain (without it -- --no-inlet-barrier -- the
    # repulsion pushed fresh particles back out upstream)
    early = rep["v_inj"] <= 0.3
    assert rep["n_injected"][early][-1] > 30
    np.testing.assert_array_equal(rep["n_in_domain"][early], rep["n_injected"][early])
    # seed 001 sec 3.2 / 4.4: at 60 F_h the flow can hardly push particles over the
    # barriers: capture stalls while the adhesive deposit keeps growing
    assert strong["n_attached"][-1] < 0.5 * _at(adh, 2.0)
    assert strong["n_attached"][-1] - _at(strong, 1.5) < 0.1 * (_at(adh, 2.0) - _at(adh, 1.5))
    # both deposits are of comparable size at V_inj = 3 (a few hundred particles)...
    na, nr = adh["n_attached"][-1], rep["n_attached"][-1]
    assert 150 < nr and 150 < na
    # ...the adhesive one dendritic (coordination mostly 1-2), the repulsive one denser
    # (seed 001 sec 4.2: compact, 3 and more within the core)
    ca, cr = adh["coordination_numbers"], rep["coordination_numbers"]
    assert np.argmax(adh["coordination_histogram"]) in (1, 2) and ca.mean() < 2.2
    assert cr.mean() > ca.mean() + 0.2
    assert np.mean(cr >= 3) > np.mean(ca >= 3) + 0.05
    # the snapshot of the deposit at 100 attached particles (seed 001 figs 9-10) is
    # recorded with its coordination numbers
    for res in (adh, rep):
        h = np.asarray(res["coordination_histogram_at_n"])
        assert h.sum() >= 100 and res["v_inj_at_n"] < 3.0
        assert res["mean_coordination_at_n"] == pytest.approx(float((np.arange(7) * h).sum() / h.sum()))
