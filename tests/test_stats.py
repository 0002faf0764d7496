"""lmpgran.stats: correlated-error estimates against series with a known variance of the mean."""
import math
import warnings

import numpy as np
import pytest
from pymbar import timeseries
from scipy.signal import lfilter

from lmpgran.stats import (Estimate, FewSamplesWarning, detect_transient, estimate,
                           ratio_estimate, statistical_inefficiency, weighted_mean)


def _ar1(phi: float, length: int, count: int, rng) -> np.ndarray:
    """``count`` stationary AR(1) series x_t = phi x_{t-1} + e_t with unit marginal variance."""
    noise = rng.standard_normal((count, length)) * math.sqrt(1 - phi**2)
    start = rng.standard_normal(count)
    x, _ = lfilter([1.0], [1.0, -phi], noise, axis=1, zi=(phi * start)[:, None])
    return x


def _exact_error_of_mean(phi: float, n: int) -> float:
    """Standard error of the mean of n samples of unit-variance AR(1), exactly."""
    if phi == 0:
        return 1 / math.sqrt(n)
    s = (1 + phi) / (1 - phi) - 2 * phi * (1 - phi**n) / (n * (1 - phi) ** 2)
    return math.sqrt(s / n)


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9, 0.98])
def test_intervals_cover_at_their_nominal_rate(phi):
    rng = np.random.default_rng(int(phi * 1000) + 7)
    g_true = (1 + phi) / (1 - phi)
    length = int(200 * g_true)          # about 200 independent samples per series
    series = _ar1(phi, length, 1000, rng)
    estimates = [estimate(s, warn=False) for s in series]
    z = np.array([e.mean / e.error for e in estimates])
    inside68 = np.mean(np.abs(z) <= 1.0)
    inside95 = np.mean(np.abs(z) <= 1.96)
    assert 0.64 <= inside68 <= 0.72, inside68
    assert inside95 >= 0.92, inside95
    # The mean reported error matches the exact standard error of the mean within 5 %, except
    # for white noise: pymbar sums C(t) up to its first negative value, so for phi = 0 it adds
    # only positive noise terms and errs on the safe side (measured: +6.6 %).
    ratio = np.mean([e.error for e in estimates]) / _exact_error_of_mean(phi, length)
    if phi == 0:
        assert 1.0 <= ratio <= 1.10, ratio
    else:
        assert ratio == pytest.approx(1.0, abs=0.05)
    assert np.median([e.inefficiency for e in estimates]) == pytest.approx(g_true, rel=0.1)


def test_inefficiency_is_pymbar_s():
    x = _ar1(0.8, 5000, 1, np.random.default_rng(1))[0]
    assert statistical_inefficiency(x) == pytest.approx(timeseries.statistical_inefficiency(x))
    e = estimate(x)
    assert e.n_eff == pytest.approx(len(x) / e.inefficiency)


def test_few_independent_samples_warn():
    x = _ar1(0.95, 200, 1, np.random.default_rng(2))[0]   # g about 39: n_eff about 5
    with pytest.warns(FewSamplesWarning, match="independent samples"):
        estimate(x, name="mu")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate(np.random.default_rng(3).standard_normal(500))


def test_transient_is_found_where_the_drift_ends():
    rng = np.random.default_rng(4)
    strain = np.linspace(0, 10, 2000)
    series = 0.3 + 0.5 * np.exp(-strain / 0.2) + 0.01 * _ar1(0.5, 2000, 1, rng)[0]
    found = detect_transient(series, strain)
    assert 0.5 < found.at < 3.0           # 0.5 e^(-t/0.2) falls below the noise near t = 1.5
    assert found.start == np.searchsorted(strain, found.at)


def test_transient_search_stops_at_half_the_series():
    # Correlated first 700 samples, white last 300: the most independent samples start at 700,
    # where pymbar's unrestricted search goes; lmpgran searches the first half only.
    rng = np.random.default_rng(6)
    series = np.concatenate([_ar1(0.95, 700, 1, rng)[0], rng.standard_normal(300)])
    assert timeseries.detect_equilibration(series)[0] >= 650
    found = detect_transient(series)
    assert found.start < 500
    assert found.n_eff == pytest.approx((1000 - found.start) / statistical_inefficiency(series[found.start:]))


def test_json_shape_round_trips_and_weighted_mean():
    e = Estimate(0.3, 0.01, 2.5, 40.0)
    assert Estimate.from_dict(e.to_dict()) == e
    assert Estimate.from_dict({"mean": 1.0, "error": 0.1}).n_eff != Estimate.from_dict({"mean": 1.0, "error": 0.1}).n_eff  # nan
    combined = weighted_mean([Estimate(1.0, 0.1, 1, 10), Estimate(2.0, 0.1, 1, 10)])
    assert combined.mean == pytest.approx(1.5)
    assert combined.error == pytest.approx(0.1 / math.sqrt(2))
    assert combined.n_eff == 20


def test_ratio_estimate_is_the_pooled_mean_with_the_linearised_error():
    rng = np.random.default_rng(4)
    a = rng.normal(3.0, 1.0, 500)
    # With a constant denominator the ratio is a plain mean: the same estimate exactly.
    plain, ratio = estimate(a), ratio_estimate(2 * a, np.full(500, 2.0))
    assert ratio.mean == pytest.approx(plain.mean) and ratio.error == pytest.approx(plain.error)
    # Per-frame counts that vary: the pooled mean is sum/sum, and its error is the spread of
    # many such ratios (independent frames), to first order.
    ratios, errors = [], []
    for _ in range(400):
        counts = rng.integers(5, 15, 200).astype(float)
        sums = counts * 2.0 + rng.normal(0, 1, 200) * np.sqrt(counts)
        r = ratio_estimate(sums, counts, warn=False)
        ratios.append(r.mean)
        errors.append(r.error)
    assert np.mean(ratios) == pytest.approx(2.0, abs=0.005)
    assert np.std(ratios) == pytest.approx(np.mean(errors), rel=0.1)


def test_mean_length_estimate_matches_mean_length():
    from lmpgran.analysis.clusters import mean_length, mean_length_estimate

    rng = np.random.default_rng(5)
    frames = [rng.uniform(1, 6, rng.integers(3, 9)) for _ in range(50)]
    for per in ("cluster", "grain"):
        ell = mean_length_estimate(frames, per=per)
        assert ell.mean == pytest.approx(mean_length(frames, per=per))
        assert 0 < ell.error < ell.mean and ell.n_eff > 1
