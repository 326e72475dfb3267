from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax.calibrate import (DatasetError, Parameter, ParameterSet, fit, gauss_newton, load_dataset,
                                  normalized_sensitivities, profile_likelihood, residuals)

DATA = Path(__file__).resolve().parents[1] / "calibration" / "data"


# ----------------------------------------------------------------------------- data

def test_load_shipped_datasets_with_provenance():
    d = load_dataset(DATA / "reeks_hall_2001_alumina_10um.csv", assumed_sigma=0.007,
                     assumed_note="digitisation spread 0.007 in fraction (file header)")
    assert any("Reeks" in ln for ln in d.provenance)
    assert set(d.columns) >= {"friction_velocity_m_s", "fraction_remaining_after_1s", "digitizer", "sigma"}
    f = d.columns["fraction_remaining_after_1s"]
    assert np.all((f >= 0) & (f <= 1)) and len(d) > 50
    assert set(np.unique(d.columns["digitizer"])) == {"A_bourgin", "B_ytm13"}
    j = load_dataset(DATA / "johnson_columns_li.csv")
    glass = j.select(medium="glass", chemistry="unfavorable", curve="BTEC")
    assert len(glass) > 0 and set(np.unique(glass.columns["IS_mM"])) >= {6.0, 20.0, 50.0}


def test_loader_refuses_bad_files(tmp_path):
    p = tmp_path / "noprov.csv"
    p.write_text("x,y\n1,2\n")
    with pytest.raises(DatasetError, match="provenance"):
        load_dataset(p)
    p = tmp_path / "badrow.csv"
    p.write_text("# SOURCE: a test publication\nx,y\n1,2\n3\n")
    with pytest.raises(DatasetError, match="line 4"):
        load_dataset(p)
    p = tmp_path / "badnum.csv"
    p.write_text("# ORIGINAL PUBLICATION: test\nx,y\n1,2\n3,abc\n")
    with pytest.raises(DatasetError, match="line 4.*'y'"):
        load_dataset(p, numeric=["x", "y"])


# ----------------------------------------------------------------------- parameters

def test_transforms_round_trip_and_respect_bounds():
    ps = [Parameter("r_asp", 20e-9, 1e-9, 1e-6, "log"), Parameter("s_cov", 0.05, transform="logit"),
          Parameter("zeta", -0.03, -0.1, 0.0, "bounded"), Parameter("A", 1e-20, transform="log")]
    for p in ps:
        np.testing.assert_allclose(p.from_z(p.to_z(jnp.asarray(p.value))), p.value, rtol=1e-12)
        for z in (-50.0, 50.0):
            v = float(p.from_z(jnp.asarray(z)))
            if p.bounded:
                assert p.lower <= v <= p.upper
            else:
                assert v > 0
    with pytest.raises(ValueError, match="strictly inside"):
        Parameter("s", 1.5, transform="logit")
    with pytest.raises(ValueError, match="positive"):
        Parameter("a", -1.0, transform="log")
    # v = z would let the optimiser leave the bounds: refused for a free parameter
    with pytest.raises(ValueError, match="identity"):
        Parameter("b", 0.5, 0.0, 1.0)
    Parameter("b", 0.5, 0.0, 1.0, fixed=True)  # a held value is never moved


def test_designs_cover_the_box():
    pset = ParameterSet([Parameter("a", 1e-8, 1e-9, 1e-6, "log"), Parameter("b", 0.5, 0.0, 1.0, "bounded")])
    pts = pset.design(16, "lhs", seed=1)
    # Latin hypercube: one point per stratum in each dimension (log-uniform for 'log')
    ua = np.sort((np.log10([p["a"] for p in pts]) + 9) / 3)
    ub = np.sort([p["b"] for p in pts])
    for u in (ua, ub):
        np.testing.assert_array_equal(np.floor(u * 16), np.arange(16))
    sob = pset.design(16, "sobol", seed=1)
    assert all(1e-9 < p["a"] < 1e-6 and 0 < p["b"] < 1 for p in sob)


# ------------------------------------------------------------------------ optimise

def _rosen(v):
    return jnp.stack([10 * (v["y"] - v["x"] ** 2), 1 - v["x"]])


@pytest.mark.parametrize("method", ["lbfgs", "lm", "adam"])
def test_optimisers_on_parabola_and_rosenbrock(method):
    ps = ParameterSet([Parameter("x", -1.2), Parameter("y", 1.0)])
    res = fit(lambda v: jnp.stack([v["x"] - 3.0, 2 * (v["y"] + 1.0)]), ps, method=method,
              maxiter=5000, learning_rate=0.05)
    np.testing.assert_allclose([res.values["x"], res.values["y"]], [3.0, -1.0], atol=1e-4)
    assert res.converged
    res = fit(_rosen, ps, method=method, maxiter=20000 if method == "adam" else 500, learning_rate=0.02)
    tol = 2e-2 if method == "adam" else 1e-6
    np.testing.assert_allclose([res.values["x"], res.values["y"]], [1.0, 1.0], atol=tol)
    assert res.n_evaluations >= res.iterations > 0


@pytest.mark.parametrize("method", ["lbfgs", "lm"])
def test_non_convergence_is_reported(method):
    ps = ParameterSet([Parameter("x", -1.2), Parameter("y", 1.0)])
    res = fit(_rosen, ps, method=method, maxiter=3)
    assert not res.converged and "not converged" in res.message


def test_levenberg_marquardt_reaches_the_minpack_optimum():
    # a bounded (log-transformed) exponential fit with a residual that is not zero at the
    # optimum; MINPACK's Levenberg-Marquardt (scipy) on the same residuals in z is the
    # independent reference
    from scipy.optimize import least_squares

    x = jnp.linspace(0.0, 3.0, 30)
    y = 1.7 * jnp.exp(-0.8 * x) + 0.3 + 0.05 * jnp.sin(7 * x)

    def rfn(v):
        return (v["a"] * jnp.exp(-v["b"] * x) + v["c"] - y) / 0.01

    ps = ParameterSet([Parameter("a", 0.5, 0.01, 10.0, "log"), Parameter("b", 3.0, 0.01, 10.0, "log"),
                       Parameter("c", 0.0)])
    lm = fit(rfn, ps, method="lm", maxiter=200, gtol=1e-10)
    lb = fit(rfn, ps, method="lbfgs", maxiter=500, gtol=1e-10)
    ref = least_squares(lambda z: np.asarray(rfn(ps.unpack(jnp.asarray(z)))), np.asarray(ps.z0()),
                        method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    want = ps.unpack(jnp.asarray(ref.x))
    for k in ("a", "b", "c"):
        assert lm.values[k] == pytest.approx(float(want[k]), rel=1e-7, abs=1e-9)
        assert lb.values[k] == pytest.approx(float(want[k]), rel=1e-5, abs=1e-7)
    assert lm.converged and lm.chi2 == pytest.approx(2 * ref.cost, rel=1e-10)


def test_multistart_finds_global_minimum():
    # double well in x: local minimum near x = -1 (chi2 = 0.09), global at x = +1.2 (chi2 = 0)
    def r(v):
        x = v["x"]
        return jnp.stack([(x - 1.2) * (x + 1.0), 0.3 * jax.nn.sigmoid(-10 * x)])

    ps = ParameterSet([Parameter("x", -1.0, -3.0, 3.0, "bounded")])
    single = fit(r, ps, starts=1)
    multi = fit(r, ps, starts=8, design="sobol")
    assert multi.chi2 <= single.chi2 + 1e-12
    assert multi.values["x"] > 0
    assert len(multi.starts) == 8


# --------------------------------------------------------------------- uncertainty

def test_gauss_newton_equals_analytic_linear_regression():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, 30)
    sigma = 0.1 + 0.2 * x
    y = 0.5 + 2.0 * x + sigma * rng.standard_normal(x.size)
    ps = ParameterSet([Parameter("a", 0.0), Parameter("b", 1.0)])
    rfn = lambda v: residuals(v["a"] + v["b"] * x, y, sigma)  # noqa: E731
    res = fit(rfn, ps)
    X = np.stack([np.ones_like(x), x], 1) / sigma[:, None]
    cov = np.linalg.inv(X.T @ X)
    beta = cov @ X.T @ (y / sigma)
    np.testing.assert_allclose([res.values["a"], res.values["b"]], beta, rtol=1e-7)
    u = gauss_newton(rfn, ps, res.z)
    np.testing.assert_allclose(u.cov, cov, rtol=1e-8)
    np.testing.assert_allclose(u.corr[0, 1], cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), rtol=1e-8)


def _decay_residuals(v, data):
    t, y = data
    return (v["amp"] * jnp.exp(-v["rate"] * t) - y) / 0.02


def test_intervals_cover_truth():
    # 2-sigma Gauss-Newton intervals of an exponential-decay fit (log-transformed rate)
    # contain the truth in ~95 % of synthetic data sets (the compiled step is reused)
    rng = np.random.default_rng(3)
    t = jnp.linspace(0, 4, 25)
    hits, n, z2 = 0, 40, []
    ps = ParameterSet([Parameter("amp", 1.0, 0.01, 10.0, "log"), Parameter("rate", 0.8, 0.01, 10.0, "log")])
    for _ in range(n):
        amp, rate = rng.uniform(0.5, 2.0), rng.uniform(0.3, 1.5)
        y = jnp.asarray(amp * np.exp(-rate * np.asarray(t)) + 0.02 * rng.standard_normal(t.size))
        res = fit(_decay_residuals, ps, data=(t, y))
        u = gauss_newton(_decay_residuals, ps, res.z, data=(t, y))
        lo, hi = u.intervals["rate"]
        lo2, hi2 = u.intervals["amp"]
        hits += (lo <= rate <= hi) and (lo2 <= amp <= hi2)
        # the error in units of the interval's sigma (log space, where it is symmetric)
        for name, truth, (a, b) in (("rate", rate, (lo, hi)), ("amp", amp, (lo2, hi2))):
            z2.append(((np.log(res.values[name]) - np.log(truth)) / ((np.log(b) - np.log(a)) / 4.0)) ** 2)
    assert hits >= 0.8 * n
    # bounded from above too: intervals twice too wide would cover ~100 % and pass the
    # count; the mean squared standardised error is 1 for right intervals (its standard
    # error over 80 values is ~0.16), 1/4 or 4 when sigma is off by a factor of 2
    assert 0.5 < np.mean(z2) < 2.0, np.mean(z2)


def test_profile_likelihood_of_quadratic():
    # chi2 = ((a - 1)/0.2)^2 + ((a + b - 3)/0.1)^2: profile in a has curvature 1/0.2^2
    ps = ParameterSet([Parameter("a", 0.0), Parameter("b", 0.0)])
    rfn = lambda v: jnp.stack([(v["a"] - 1.0) / 0.2, (v["a"] + v["b"] - 3.0) / 0.1])  # noqa: E731
    res = fit(rfn, ps)
    grid = np.array([0.6, 0.8, 1.0, 1.2, 1.4])
    g, prof, others = profile_likelihood(rfn, ps, "a", grid, res.z)
    np.testing.assert_allclose(prof, ((grid - 1.0) / 0.2) ** 2, atol=1e-8)
    np.testing.assert_allclose([o["b"] for o in others], 3.0 - grid, atol=1e-6)
    u = gauss_newton(rfn, ps, res.z)
    np.testing.assert_allclose(u.std["a"], 0.2, rtol=1e-8)


def test_priors_enter_chi2():
    ps = ParameterSet([Parameter("a", 0.0, prior=(2.0, 0.5))])
    res = fit(lambda v: jnp.stack([(v["a"] - 0.0) / 0.5]), ps)
    np.testing.assert_allclose(res.values["a"], 1.0, atol=1e-6)  # halfway between data and prior
    np.testing.assert_allclose(gauss_newton(lambda v: jnp.stack([v["a"] / 0.5]), ps, res.z).std["a"],
                               0.5 / np.sqrt(2), rtol=1e-8)


def test_reduced_chi2_counts_data_not_priors_in_the_fit_and_the_covariance_alike():
    # three data points on a and one prior: chi2 / (3 data - 1 free) in both places
    ps = ParameterSet([Parameter("a", 0.0, prior=(2.0, 0.5))])
    rfn = lambda v: jnp.stack([(v["a"] - x) / 0.5 for x in (0.0, 0.4, -0.2)])  # noqa: E731
    res = fit(rfn, ps)
    a = res.values["a"]
    chi2 = sum(((a - x) / 0.5) ** 2 for x in (0.0, 0.4, -0.2)) + ((a - 2.0) / 0.5) ** 2
    np.testing.assert_allclose(res.reduced_chi2, chi2 / 2, rtol=1e-8)
    np.testing.assert_allclose(gauss_newton(rfn, ps, res.z).reduced_chi2, chi2 / 2, rtol=1e-8)


# --------------------------------------------------------------------- sensitivity

def test_normalized_sensitivities_match_finite_differences():
    x = jnp.linspace(0.5, 2.0, 7)

    def model(v):
        return v["A"] * x ** v["n"] * jnp.exp(-v["k"] * x)

    vals = {"A": 2.0, "n": 1.5, "k": 0.7}
    S, mode = normalized_sensitivities(model, vals, ["A", "n", "k"])
    assert mode == "forward"
    np.testing.assert_allclose(S[:, 0], 1.0, rtol=1e-12)          # y proportional to A
    np.testing.assert_allclose(S[:, 1], 1.5 * np.log(x), rtol=1e-10)  # d ln y/d ln n = n ln x
    for j, name in enumerate(["A", "n", "k"]):
        h = 1e-6
        up = dict(vals, **{name: vals[name] * (1 + h)})
        dn = dict(vals, **{name: vals[name] * (1 - h)})
        fd = (np.log(model(up)) - np.log(model(dn))) / (2 * h)
        np.testing.assert_allclose(S[:, j], fd, rtol=1e-6, atol=1e-9)
    S2, mode2 = normalized_sensitivities(model, vals, ["A", "n", "k"], mode="reverse")
    assert mode2 == "reverse"
    np.testing.assert_allclose(S2, S, rtol=1e-12)


@pytest.mark.parametrize("method", ["lbfgs", "lm"])
def test_interrupted_fit_resumes_to_the_same_result(tmp_path, method):
    """A fit stopped after 3 checkpointed iterations and resumed from its HDF5 checkpoint
    ends at the same parameters as an uninterrupted fit (the optax state is restored)."""
    import jax.numpy as jnp
    import pytest

    from foulingjax.calibrate.optimize import Checkpoint, fit
    from foulingjax.calibrate.parameters import Parameter, ParameterSet

    x = jnp.linspace(0.0, 2.0, 12)
    y = 1.7 * jnp.exp(-0.8 * x) + 0.05 * jnp.sin(7 * x)

    def rfn(v):
        return (v["a"] * jnp.exp(-v["b"] * x) - y) / 0.01

    pset = ParameterSet([Parameter("a", 1.0, 0.1, 10.0, "log"), Parameter("b", 2.0, 0.01, 5.0, "log")])
    ref = fit(rfn, pset, maxiter=40, gtol=1e-12, method=method)
    ck = Checkpoint(tmp_path / "ck.h5")
    ck._stop_after = 3
    with pytest.raises(KeyboardInterrupt):
        fit(rfn, pset, maxiter=40, gtol=1e-12, checkpoint=ck, method=method)
    resumed = fit(rfn, pset, maxiter=40, gtol=1e-12, checkpoint=Checkpoint(tmp_path / "ck.h5"), method=method)
    for k in ("a", "b"):
        assert resumed.values[k] == pytest.approx(ref.values[k], rel=1e-12)
    assert resumed.chi2 == pytest.approx(ref.chi2, rel=1e-12)
    # a finished fit is taken from the checkpoint as it is
    again = fit(rfn, pset, maxiter=40, gtol=1e-12, checkpoint=Checkpoint(tmp_path / "ck.h5"), method=method)
    assert again.values == resumed.values


@pytest.mark.parametrize("method", ["lbfgs", "lm"])
def test_parameter_pinned_at_bound_is_reported_converged(method):
    # y = a x with the truth a = 2 outside the bounds (0, 1): the optimum is the bound;
    # the projected gradient (component pushing outward removed) meets the tolerance,
    # the plain gradient (d chi2/dz -> 0 only as z -> inf) would not
    x = jnp.linspace(0.1, 1.0, 10)
    y = 2.0 * x
    ps = ParameterSet([Parameter("a", 0.5, 0.0, 1.0, "bounded"), Parameter("c", 0.3)])
    res = fit(lambda v: jnp.concatenate([(v["a"] * x - y) / 0.1, jnp.atleast_1d(v["c"] - 1.0)]), ps, maxiter=300,
              method=method)
    assert res.converged, res.message
    assert res.at_bounds == ["a (upper)"] and "a (upper)" in res.message
    np.testing.assert_allclose(res.values["a"], 1.0, atol=1e-3)
    np.testing.assert_allclose(res.values["c"], 1.0, atol=1e-6)
    # an interior optimum reports no bound
    res2 = fit(lambda v: jnp.stack([(v["a"] - 0.4) / 0.1, v["c"] - 1.0]), ps, maxiter=300, method=method)
    assert res2.converged and res2.at_bounds == []
    # profile interval of the pinned parameter: one-sided, from chi2(a) = (a - 2)^2 sum x^2 / 0.01
    # up to the bound: a_lo = 2 - sqrt(1 + 0.04 / sum x^2)
    from foulingjax.calibrate import profile_intervals

    rfn = lambda v: jnp.concatenate([(v["a"] * x - y) / 0.1, jnp.atleast_1d(v["c"] - 1.0)])  # noqa: E731
    lo, hi = profile_intervals(rfn, ps, res.z, names=["a"])["a"]
    np.testing.assert_allclose(lo, 2 - np.sqrt(1 + 0.04 / float(jnp.sum(x**2))), rtol=1e-4)
    assert hi > 1.0 - 1e-4


def test_profile_intervals_of_linear_model_and_one_sided_bound():
    from foulingjax.calibrate import profile_intervals

    # chi2 = ((a - 1)/0.2)^2 + ((a + b - 3)/0.1)^2: profile of a is ((a-1)/0.2)^2 -> 1 +- 0.4;
    # profile of b is (b - 2)^2 / (0.2^2 + 0.1^2) -> 2 +- 2 sqrt(0.05)
    ps = ParameterSet([Parameter("a", 0.0), Parameter("b", 0.0)])
    rfn = lambda v: jnp.stack([(v["a"] - 1.0) / 0.2, (v["a"] + v["b"] - 3.0) / 0.1])  # noqa: E731
    res = fit(rfn, ps)
    iv = profile_intervals(rfn, ps, res.z)
    np.testing.assert_allclose(iv["a"], (0.6, 1.4), atol=2e-4)
    np.testing.assert_allclose(iv["b"], (2 - 2 * np.sqrt(0.05), 2 + 2 * np.sqrt(0.05)), atol=2e-4)
    # a bounded parameter the data limit on one side only: y = exp(-k) measured as 0 +- 0.05,
    # k in (0.1, 100): chi2 < 4 for every k > ln(1/0.1) = 2.303, so the upper end is the bound
    ps2 = ParameterSet([Parameter("k", 5.0, 0.1, 100.0, "log")])
    rfn2 = lambda v: jnp.atleast_1d(jnp.exp(-v["k"]) / 0.05)  # noqa: E731
    res2 = fit(rfn2, ps2, maxiter=300)
    lo, hi = profile_intervals(rfn2, ps2, res2.z)["k"]
    np.testing.assert_allclose(lo, np.log(10.0), rtol=1e-3)
    assert hi > 99.9
