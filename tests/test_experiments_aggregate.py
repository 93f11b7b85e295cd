import numpy as np
import pytest

from sb3_skilltree.experiments.aggregate import aggregate, iqm, mean, median, ratio_ci, stratified_bootstrap_ci


def test_iqm_drops_the_outer_quartiles():
    assert iqm([1, 2, 3, 4, 5, 6, 7, 100]) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([[10.0, 0.0], [1.0, 2.0]]) == pytest.approx(1.5)  # flattened: 0, 1, 2, 10 -> mean of 1, 2
    # Fewer than 4 scores: int(0.25 n) = 0, so the IQM is the mean (scipy.stats.trim_mean's convention).
    assert iqm([1.0, 2.0, 9.0]) == pytest.approx(4.0)


def test_iqm_agrees_with_scipy_trim_mean():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    for n in (4, 5, 7, 10, 33):
        values = rng.normal(size=n)
        assert iqm(values) == pytest.approx(stats.trim_mean(values, 0.25))


def test_mean_and_median():
    assert mean([[1, 2], [3, 6]]) == pytest.approx(3.0)
    assert median([1, 5, 2]) == pytest.approx(2.0)


def test_bootstrap_is_stratified_by_task():
    # Task 0 scores 0 in every run, task 1 scores 100: any resample that keeps each task's run count has mean 50
    # exactly; a bootstrap that mixed tasks would not.
    scores = np.array([[0.0, 100.0]] * 5)
    assert stratified_bootstrap_ci(scores, statistic=mean, resamples=500) == pytest.approx((50.0, 50.0))


def test_bootstrap_matches_a_direct_resampling():
    rng = np.random.default_rng(1)
    scores = rng.normal(size=(6, 3))
    low, high = stratified_bootstrap_ci(scores, statistic=mean, resamples=300, seed=7)
    # The same draws written out: per resample, per task, 6 run indices with replacement.
    draws = np.random.default_rng(7).integers(0, 6, size=(300, 6, 3))
    values = [np.mean([scores[draws[i, :, j], j] for j in range(3)]) for i in range(300)]
    assert (low, high) == pytest.approx(tuple(np.quantile(values, [0.025, 0.975])))


def test_interval_brackets_the_estimate_and_shrinks_with_more_runs():
    rng = np.random.default_rng(2)
    few, many = rng.normal(size=5), rng.normal(size=200)
    point, low, high = aggregate(few)
    assert low <= point <= high
    _, low_many, high_many = aggregate(many)
    assert high_many - low_many < high - low
    assert aggregate(few, seed=3) == aggregate(few, seed=3)  # seeded


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scores": []}, "at least one"),
        ({"scores": [1.0, np.nan]}, "NaN"),
        ({"scores": [1.0, 2.0], "confidence": 1.0}, "confidence"),
        ({"scores": [1.0, 2.0], "resamples": 0}, "resamples"),
        ({"scores": np.zeros((2, 2, 2))}, "shape"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        stratified_bootstrap_ci(**kwargs)


def test_ratio_of_means_matches_a_direct_resampling_of_each_group():
    a, b = np.array([1.5, 1.7, 1.2, 2.0]), np.array([0.3, 0.5, 0.4])
    point, low, high = ratio_ci(a, b, resamples=400, seed=5)
    assert point == pytest.approx(a.mean() / b.mean())
    # The same draws written out: group A's runs first, then group B's, each with replacement from its own runs.
    rng = np.random.default_rng(5)
    draws_a, draws_b = rng.integers(0, 4, size=(400, 4)), rng.integers(0, 3, size=(400, 3))
    ratios = a[draws_a].mean(axis=1) / b[draws_b].mean(axis=1)
    assert (low, high) == pytest.approx(tuple(np.quantile(ratios, [0.025, 0.975], method="inverted_cdf")))
    assert low <= point <= high


def test_ratio_with_zero_denominators_is_infinite_not_nan():
    point, low, high = ratio_ci([1.0, 2.0], [0.0, 0.0])
    assert point == low == high == np.inf
    point, low, high = ratio_ci([1.0, 2.0, 1.5], [0.0, 0.0, 0.3], resamples=500)
    assert point == pytest.approx(15.0) and np.isfinite(low) and high == np.inf  # some resamples draw only zeros
    with pytest.raises(ValueError, match="non-negative"):
        ratio_ci([1.0, -2.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="resamples"):
        ratio_ci([1.0], [1.0], resamples=0)
