import numpy as np
import pytest

from sb3_skilltree.common.bootstrap import (
    bootstrap_ci,
    check_bootstrap,
    percentile_interval,
    ratio_of_sums_ci,
    resample_means,
    stratified_resamples,
)


def test_bootstrap_ci_brackets_the_mean():
    values = np.random.default_rng(0).normal(3.0, 1.0, size=200)
    low, high = bootstrap_ci(values)
    assert low < values.mean() < high and high - low < 0.5
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)
    assert bootstrap_ci(values, seed=4) == bootstrap_ci(values, seed=4)  # seeded
    with pytest.raises(ValueError, match="at least one"):
        bootstrap_ci([])


def test_bootstrap_ci_matches_a_direct_resampling():
    values = np.random.default_rng(1).normal(size=7)
    draws = np.random.default_rng(3).integers(0, 7, size=(500, 7))
    alpha = (1.0 - 0.9) / 2
    expected = np.quantile(values[draws].mean(axis=1), [alpha, 1.0 - alpha])
    assert bootstrap_ci(values, confidence=0.9, resamples=500, seed=3) == tuple(expected)


def test_resample_means_and_stratified_resamples_draw_from_the_given_generator():
    values = np.array([1.0, 2.0, 4.0])
    draws = np.random.default_rng(0).integers(0, 3, size=(10, 3))
    assert np.array_equal(resample_means(values, 10, np.random.default_rng(0)), values[draws].mean(axis=1))
    scores = np.array([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0]])
    resampled = stratified_resamples(scores, 20, np.random.default_rng(1))
    assert resampled.shape == (20, 3, 2)
    assert set(resampled[:, :, 0].ravel()) <= {0.0, 1.0, 2.0} and set(resampled[:, :, 1].ravel()) <= {10.0, 11.0, 12.0}


def test_percentile_interval():
    statistics = np.arange(101.0)
    assert percentile_interval(statistics, 0.9) == pytest.approx((5.0, 95.0))
    assert percentile_interval(np.array([1.0, np.inf, np.inf]), 0.5, method="inverted_cdf") == (1.0, np.inf)


@pytest.mark.parametrize(
    "confidence, resamples, error, match",
    [
        (1.0, 10, ValueError, r"confidence must be in \(0.0, 1.0\)"),
        (0.0, 10, ValueError, "confidence"),
        ("0.9", 10, TypeError, "confidence must be a number"),
        (0.9, 0, ValueError, "resamples must be an integer >= 1, got 0"),
        (0.9, 10.0, TypeError, "resamples must be an integer"),
    ],
)
def test_bad_bootstrap_arguments(confidence, resamples, error, match):
    with pytest.raises(error, match=match):
        check_bootstrap(confidence, resamples)
    with pytest.raises(error, match=match):
        bootstrap_ci([1.0, 2.0], confidence=confidence, resamples=resamples)


def test_ratio_of_sums_ci_resamples_pairs():
    cleared, met = [2, 0, 1, 2, 2, 1], [2, 2, 2, 2, 2, 2]
    low, high = ratio_of_sums_ci(cleared, met, resamples=500)
    assert low < 8 / 12 < high and 0 <= low and high <= 1
    rng = np.random.default_rng(0)  # the same draws, done by hand
    index = rng.integers(0, 6, size=(500, 6))
    direct = np.array(cleared)[index].sum(axis=1) / np.array(met)[index].sum(axis=1)
    assert (low, high) == pytest.approx(tuple(np.quantile(direct, [0.025, 0.975])))
    # a resample of only zero-denominator pairs has no ratio: it is left out, not a NaN interval
    low, high = ratio_of_sums_ci([0, 1], [0, 1], resamples=200)
    assert np.isfinite(low) and np.isfinite(high)
    with pytest.raises(ValueError, match="sum to more than 0"):
        ratio_of_sums_ci([0, 0], [0, 0])
    with pytest.raises(ValueError, match="one length"):
        ratio_of_sums_ci([0, 1], [1])
    with pytest.raises(ValueError, match="finite numerators and denominators"):
        ratio_of_sums_ci([np.nan, 1], [1, 1])
    with pytest.raises(ValueError, match="none of the 1 resamples"):
        ratio_of_sums_ci([0, 1], [0, 1], resamples=1, seed=11)
