from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import foulingjax as fj
from foulingjax import deposition as dep
from foulingjax import roughness as ro
from foulingjax.calibrate import columns, load_dataset

DATA = Path(__file__).resolve().parents[1] / "calibration" / "data"


def test_flux_weighted_maxwell_exceedance_is_boltzmann():
    # independent check: sample the wall-normal velocity of particles crossing a plane
    # (flux-weighted Maxwellian = Rayleigh in v), count those with m v^2/2 > E_b
    rng = np.random.default_rng(0)
    v = rng.rayleigh(scale=1.0, size=2_000_000)  # units of sqrt(kT/m)
    ke = 0.5 * v**2
    for eb in (0.5, 2.0, 5.0):
        frac = np.mean(ke > eb)
        np.testing.assert_allclose(frac, dep.attachment_probability(eb), rtol=4 * np.sqrt(1 / (2e6 * frac)))
    # and the plain (not flux-weighted) Maxwellian gives erfc(sqrt(E_b))
    u = np.abs(rng.standard_normal(2_000_000))
    np.testing.assert_allclose(np.mean(0.5 * u**2 > 2.0), dep.attachment_probability(2.0, "maxwell"), rtol=1e-2)


def test_tufenkji_elimelech_against_favourable_columns():
    # the data header: the correlation with alpha = 1 is within ~0.6-1.8 of the
    # favourable Li et al. columns. Plateaus extracted here from the breakthrough curves.
    ds = load_dataset(DATA / "johnson_columns_li.csv")
    ratios = []
    for c in columns.conditions(ds, chemistry="favorable"):
        lg, se, n = columns.plateau(ds, c["condition_id"])
        f = columns.POROSITY[c["medium"]]
        eta_obs = float(dep.alpha_from_c_c0(10**lg, 1.0, f, columns.COLUMN_LENGTH, columns.COLLECTOR_DIAMETER))
        eta0 = dep.tufenkji_elimelech_eta0(c["colloid_um"] * 1e-6, columns.COLLECTOR_DIAMETER, f,
                                           f * c["velocity_mday"] / 86400, columns.HAMAKER[c["medium"]],
                                           columns.PARTICLE_DENSITY, 998.0, columns.VISCOSITY,
                                           columns.TEMPERATURE)["eta0"]
        ratios.append(eta_obs / float(eta0))
    assert len(ratios) == 6
    assert 0.6 <= min(ratios) and max(ratios) <= 1.85
    # diffusion dominates for a 1 um colloid at these velocities; eta0 falls with velocity
    e2 = dep.tufenkji_elimelech_eta0(1e-6, 5.1e-4, 0.375, 0.375 * 2 / 86400, 7e-21, 1055.0)
    e8 = dep.tufenkji_elimelech_eta0(1e-6, 5.1e-4, 0.375, 0.375 * 8 / 86400, 7e-21, 1055.0)
    assert e8["eta0"] < e2["eta0"] and e2["eta_D"] > e2["eta_I"]


def test_column_relation_round_trip():
    c = dep.column_c_c0(0.01, 0.02, 0.375, 0.2, 5.1e-4)
    np.testing.assert_allclose(dep.alpha_from_c_c0(c, 0.02, 0.375, 0.2, 5.1e-4), 0.01, rtol=1e-12)


def _p(I=20.0):
    return fj.DLVOParams(radius=0.55e-6, hamaker=7.17e-21, zeta_particle=-0.050, zeta_surface=-0.051,
                         ionic_strength=I)


def test_rough_alpha_limits_and_roughness_effect():
    p = _p()
    smooth = float(dep.attachment_efficiency_smooth(p))
    assert smooth < 1e-30  # smooth DLVO: essentially no attachment at 20 mM
    d = ro.make_draws(jax.random.PRNGKey(0), (30, 8, 29))
    # S_cov -> 0 recovers the smooth value where it is not negligibly small (a weak
    # barrier: at 20 mM even 1e-9 coverage of asperities dominates exp(-E_b))
    pw = p._replace(zeta_particle=-0.0125, zeta_surface=-0.0125)
    sw = float(dep.attachment_efficiency_smooth(pw))
    assert 1e-4 < sw < 0.5
    a0, mass0 = dep.attachment_efficiency_rough(pw, fj.Roughness(20e-9, 1e-9), fj.DLVOModel(), d, 6)
    np.testing.assert_allclose(a0, sw, rtol=1e-2)  # 200-point scan: barrier within ~0.005 kT
    d = ro.make_draws(jax.random.PRNGKey(0), (41, 8, 40))
    a, mass = dep.attachment_efficiency_rough(p, fj.Roughness(20e-9, 0.05), fj.DLVOModel(), d, 34)
    assert float(mass) > 1 - 1e-4
    assert float(a) > 1e6 * smooth  # roughness produces attachment where smooth DLVO gives none


def test_rough_alpha_gradients_and_window_continuity():
    p = jax.tree_util.tree_map(float, _p())
    d = ro.make_draws(jax.random.PRNGKey(1), (40, 4, 39))
    model = fj.DLVOModel()
    f = jax.jit(lambda r, q: jnp.log(dep.attachment_efficiency_rough(q, r, model, d, 24)[0]))
    rough = fj.Roughness(20e-9, 0.04)
    gr, gp = jax.grad(f, argnums=(0, 1))(rough, p)
    for name in ("asperity_radius", "coverage"):
        v = getattr(rough, name)
        h = 1e-5 * v
        fd = (f(rough._replace(**{name: v + h}), p) - f(rough._replace(**{name: v - h}), p)) / (2 * h)
        np.testing.assert_allclose(getattr(gr, name), fd, rtol=3e-2, err_msg=name)
    h = 1e-5 * p.ionic_strength
    fd = (f(rough, p._replace(ionic_strength=p.ionic_strength + h))
          - f(rough, p._replace(ionic_strength=p.ionic_strength - h))) / (2 * h)
    np.testing.assert_allclose(gp.ionic_strength, fd, rtol=3e-2)
    # the count window moves with lambda in integer steps: no visible jump in alpha
    lam = float(ro.mean_asperity_count(p, rough))
    shift = np.floor(lam - 11.5) + 1 + 11.5  # lambda at which k_lo steps up
    s_at = 0.04 * shift / lam
    lo = f(rough._replace(coverage=s_at * (1 - 1e-9)), p)
    hi = f(rough._replace(coverage=s_at * (1 + 1e-9)), p)
    np.testing.assert_allclose(lo, hi, atol=1e-5)


@pytest.mark.parametrize("criterion", ["boltzmann", "maxwell"])
def test_zero_one_event_agrees_with_expected_probability(criterion):
    """the 0/1 energy-balance event of plain simulation and the
    differentiable expected probability agree in expectation, for fixed barriers and over
    rough-surface realisations (each particle meets its own realisation)."""
    n = 400_000
    for b in (0.0, 0.5, 2.0, 5.0):
        ev = dep.attachment_event(jax.random.PRNGKey(1), jnp.full(n, b), criterion)
        pr = float(dep.attachment_probability(b, criterion))
        sd = np.sqrt(pr * (1 - pr) / n) + 1e-12
        assert abs(float(jnp.mean(ev)) - pr) < 4 * sd
    # rough surface: barriers of Monte Carlo realisations, weak enough to attach
    p = _p()._replace(zeta_particle=-0.0125, zeta_surface=-0.0125)
    bar, _ = ro.sample_barriers(jax.random.PRNGKey(2), p, fj.Roughness(20e-9, 0.05), fj.DLVOModel(), 2000)
    from foulingjax.constants import BOLTZMANN

    bkT = bar / (BOLTZMANN * p.temperature)
    reps = 200
    ev = dep.attachment_event(jax.random.PRNGKey(3), jnp.broadcast_to(bkT, (reps, bkT.shape[0])), criterion)
    expected = float(jnp.mean(dep.attachment_probability(bkT, criterion)))
    pr_i = dep.attachment_probability(bkT, criterion)
    sd = float(jnp.sqrt(jnp.sum(pr_i * (1 - pr_i)))) / (bkT.shape[0] * np.sqrt(reps))
    assert 0.001 < expected < 0.999
    assert abs(float(jnp.mean(ev)) - expected) < 4 * sd + 1e-12
