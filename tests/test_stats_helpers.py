"""The statistical assertions of tests/_stats.py on synthetic data with a known truth: they
fail a correct claim as often as they say, and pass a wrong one as rarely as they say.

Draws of n independent N(0, 1) samples give estimates with honest error bars
(mean, std / sqrt(n), n_eff = n). The rates are counted over many draws from a fixed numpy
seed, so these tests are deterministic; the bound on each count is 4 binomial standard
deviations of the rate claimed (a fresh seed would exceed it with probability ~6e-5).
"""
import math

import numpy as np
import pytest

from lmpgran.stats import Estimate

from _stats import (ALPHA, assert_all_equivalent, assert_consistent, assert_equivalent, consistent,
                    consistent_arrays, difference, equivalent, equivalent_arrays, false_alarm_rate,
                    required_error)

DRAWS = 40_000


def draws(n, mean=0.0, seed=12):
    """Means, error bars and n_eff of DRAWS draws of n samples of N(mean, 1)."""
    x = np.random.default_rng(seed).normal(mean, 1.0, (DRAWS, n))
    return x.mean(1), x.std(1, ddof=1) / math.sqrt(n), np.full(DRAWS, float(n))


def within_binomial(count, rate):
    """``count`` of DRAWS is ``rate`` within 4 binomial standard deviations."""
    expected = rate * DRAWS
    return abs(count - expected) <= 4 * math.sqrt(DRAWS * rate * (1 - rate))


@pytest.mark.parametrize("n", [5, 30])
@pytest.mark.parametrize("alpha", [ALPHA, 0.05])
def test_consistent_rejects_a_true_value_at_rate_alpha(n, alpha):
    rejected = int((~consistent_arrays(*draws(n), 0.0, alpha)).sum())
    assert within_binomial(rejected, alpha), (rejected, alpha * DRAWS)


@pytest.mark.parametrize("alpha", [ALPHA, 0.05])
def test_equivalent_passes_a_deviation_of_the_tolerance_at_rate_alpha(alpha):
    # The truth on the edge of the tolerance: TOST claims equivalence in alpha of the draws.
    passed = int(equivalent_arrays(*draws(30, mean=0.5), 0.0, 0.5, alpha).sum())
    assert within_binomial(passed, alpha), (passed, alpha * DRAWS)


def test_equivalent_fails_a_correct_value_at_the_stated_false_alarm_rate():
    # The truth at the expected value, error bars about tolerance / 4: the rate it states.
    n, tolerance = 100, 0.4
    rate = false_alarm_rate(tolerance, 1 / math.sqrt(n), n, 0.05)
    failed = int((~equivalent_arrays(*draws(n), 0.0, tolerance, 0.05)).sum())
    assert 1e-3 < rate < 0.1 and within_binomial(failed, rate), (failed, rate * DRAWS)


def test_required_error_holds_the_false_alarm_rate_at_alpha():
    tolerance, n = 1.0, 200
    error = required_error(tolerance, n)
    assert false_alarm_rate(tolerance, error, n) == pytest.approx(ALPHA, rel=1e-6)
    assert tolerance / 7 < error < tolerance / 6  # about a sixth-and-a-half, below a fifth
    mean, errors, n_eff = draws(n)
    scale = error * math.sqrt(n)  # error bars of about ``error``
    failed = int((~equivalent_arrays(mean * scale, errors * scale, n_eff, 0.0, tolerance)).sum())
    assert within_binomial(failed, ALPHA), (failed, ALPHA * DRAWS)


def test_a_family_at_alpha_over_m_fails_a_correct_profile_within_alpha():
    # 20 strips, each a correct estimate with error tolerance / 8: the family fails rarely.
    mean, errors, _ = draws(50)
    scale = 0.02 / 8 * math.sqrt(50)
    profiles = [[Estimate(m * scale, e * scale, 1.0, 50.0) for m, e in zip(mean[k:k + 20], errors[k:k + 20])]
                for k in range(0, 20 * 500, 20)]
    failed = 0
    for strips in profiles:
        try:
            assert_all_equivalent(strips, 0.0, 0.02, 0.05)
        except AssertionError:
            failed += 1
    assert failed <= 0.05 * len(profiles)


def test_failure_messages_state_the_claim_the_numbers_and_the_rate():
    wrong = Estimate(1.0, 0.1, 2.0, 25.0)
    with pytest.raises(AssertionError) as err:
        assert_consistent(wrong, 0.0, claim="mu at the seam")
    message = str(err.value)
    assert message.startswith("mu at the seam: 1 ± 0.1 (n_eff 25.0) is not consistent with 0")
    assert "24.0 degrees of freedom" in message and "probability 0.001" in message
    with pytest.raises(AssertionError) as err:
        assert_equivalent(wrong, 0.0, 0.5, claim="tilt rate")
    message = str(err.value)
    assert message.startswith("tilt rate: 1 ± 0.1 (n_eff 25.0); its 99.8% interval")
    assert "not inside 0 ± 0.5" in message and "fails by chance with probability" in message


def test_the_scalar_and_array_forms_agree():
    e = Estimate(0.3, 0.1, 1.0, 12.0)
    assert consistent(e, 0.0) == bool(consistent_arrays(0.3, 0.1, 12.0, 0.0))
    assert equivalent(e, 0.0, 0.8) and not equivalent(e, 0.0, 0.5)


def test_estimates_without_independent_samples_are_refused():
    with pytest.raises(ValueError, match="n_eff >= 2"):
        consistent(Estimate(1.0, 0.1), 1.0)
    with pytest.raises(ValueError, match="finite error"):
        equivalent(Estimate(1.0, 0.0, 1.0, 10.0), 1.0, 0.1)


def test_difference_of_independent_estimates():
    d = difference(Estimate(1.0, 0.3, 1.0, 11.0), Estimate(0.5, 0.4, 1.0, 21.0))
    assert d.mean == 0.5 and d.error == pytest.approx(0.5)
    # Welch-Satterthwaite: (0.09 + 0.16)^2 / (0.09^2 / 10 + 0.16^2 / 20) + 1.
    assert d.n_eff == pytest.approx(0.0625 / (0.00081 + 0.00128) + 1)


def test_inverse_variance_mean_and_its_scatter_scale():
    from lmpgran.stats import inverse_variance_mean

    # Two values 1 and 3 with errors 1: mean 2, error 1/√2, χ²/dof = 2 (each 1σ off).
    found = inverse_variance_mean([1.0, 3.0], [1.0, 1.0])
    assert found.mean == pytest.approx(2.0) and found.error == pytest.approx(2 ** -0.5)
    assert found.reduced_chi2 == pytest.approx(2.0) and found.points == 2
    assert inverse_variance_mean([1.0, 3.0], [1.0, 1.0], scale_by_scatter=True).error == pytest.approx(1.0)
    # Values within their error bars are not deflated; unusable values are left out.
    assert inverse_variance_mean([1.0, 1.1, np.nan], [1.0, 1.0, 1.0], scale_by_scatter=True).error == pytest.approx(2 ** -0.5)
    assert inverse_variance_mean([np.nan], [1.0]).points == 0


def test_fit_chance_and_family_sigmas_against_closed_forms():
    from lmpgran.stats import family_sigmas, fit_chance

    # χ² with 2 dof has the survival function exp(−χ²/2).
    assert fit_chance(3.0, 2) == pytest.approx(np.exp(-3.0))
    # Residuals correlated with g = 2: 4 dof count as 2, χ² halved.
    assert fit_chance(3.0, 4, inefficiency=2.0) == pytest.approx(np.exp(-3.0))
    assert np.isnan(fit_chance(3.0, 0))
    assert family_sigmas(1) == pytest.approx(1.959964, abs=1e-6)
    assert family_sigmas(10) == pytest.approx(2.807034, abs=1e-6)  # two-sided 0.5 % each
