"""Every host-side loop is bounded: inputs that used to hang (an asperity count of 3e8
per realisation, a NaN coverage) now stop at once with an error naming the limit."""

import math
import time

import jax
import pytest

import foulingjax as fj
from foulingjax.cli import main
from foulingjax.roughness import MAX_MEAN_COUNT, count_window, poisson_cap


@pytest.mark.parametrize("lam", [math.nan, math.inf, -1.0, 3e8])
def test_poisson_quantiles_refuse_impossible_means_at_once(lam):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="asperit"):
        poisson_cap(lam)
    with pytest.raises(ValueError, match="asperit"):
        count_window(lam, lam)
    assert time.perf_counter() - t0 < 1.0


def test_poisson_quantiles_above_the_summation_range_are_closed_form():
    # P(N > K) < tol at the cap and the window holds all but tol of the mass, on both
    # sides of the switch from summation to the closed form (independent check: the
    # normal approximation, K ~ lam + z sqrt(lam) with z = 6.1 for 1e-9)
    from scipy.stats import poisson
    for lam in (9.0e3, 2.0e4, MAX_MEAN_COUNT):
        t0 = time.perf_counter()
        k = poisson_cap(lam, 1e-9)
        lo, hi = count_window(lam, lam, 1e-7)
        assert time.perf_counter() - t0 < 1.0
        assert poisson.sf(k, lam) < 1e-9 and abs(k - (lam + 6.1 * math.sqrt(lam))) < 0.1 * math.sqrt(lam)
        assert poisson.cdf(hi, lam) - (poisson.cdf(lo - 1, lam) if lo else 0.0) > 1 - 1e-7
        assert lo > lam - 6 * math.sqrt(lam)


def test_sample_barriers_with_nan_coverage_raises():
    p = fj.DLVOParams(radius=0.4e-6, hamaker=1e-20, zeta_particle=-0.03, zeta_surface=-0.02, ionic_strength=10.0)
    t0 = time.perf_counter()
    with pytest.raises(ValueError):
        fj.sample_barriers(jax.random.PRNGKey(0), p, fj.Roughness(10e-9, math.nan), fj.DLVOModel(), 4)
    assert time.perf_counter() - t0 < 1.0


def test_dlvo_command_with_nanometre_asperities_at_half_coverage_stops(capsys):
    rc = main(["dlvo", "--asperity-radius", "1e-11", "--coverage", "0.5", "--realizations", "10", "--json"])
    err = capsys.readouterr().err
    assert rc == 2 and "asperities per realisation" in err and "largest supported" in err
