"""Aggregate scores over seeds the way rliable does: interquartile mean and stratified bootstrap intervals.

Agarwal et al. (2021), *Deep Reinforcement Learning at the Edge of the Statistical Precipice*: with a handful of
runs, report the interquartile mean (IQM, the mean of the middle 50 % of all run scores) and a percentile
confidence interval from a *stratified* bootstrap, which resamples runs with replacement separately within each
task so every resample keeps the same number of runs per task. This is a small reimplementation (rliable pulls in
``arch``, ``scipy`` and ``seaborn``); ``tests/test_experiments_aggregate.py`` checks it against direct computations.

Scores are arrays of shape ``(runs, tasks)``; a single task is a plain bootstrap over runs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sb3_skilltree.common.bootstrap import check_bootstrap, percentile_interval, resample_means, stratified_resamples

Statistic = Callable[[np.ndarray], float]


def _as_scores(scores: np.ndarray | list) -> np.ndarray:
    data = np.asarray(scores, dtype=np.float64)
    if data.ndim == 1:
        data = data[:, None]
    if data.ndim != 2 or data.shape[0] == 0 or data.shape[1] == 0:
        raise ValueError(f"scores must have shape (runs, tasks) with at least one of each, got shape {data.shape}")
    if not np.all(np.isfinite(data)):
        raise ValueError("scores contain NaN or infinite values")
    return data


def iqm(scores: np.ndarray | list) -> float:
    """Interquartile mean of all scores: drop the lowest and highest 25 % (``int(0.25 n)`` each), average the rest.

    Same convention as ``scipy.stats.trim_mean(x, 0.25)`` used by rliable, so 3 runs give the plain mean.

    :param scores: run scores, any shape (flattened)
    """
    data = np.sort(_as_scores(scores).ravel())
    cut = int(0.25 * data.size)
    return float(data[cut : data.size - cut].mean())


def mean(scores: np.ndarray | list) -> float:
    """Mean of all scores.

    :param scores: run scores, any shape (flattened)
    """
    return float(_as_scores(scores).mean())


def median(scores: np.ndarray | list) -> float:
    """Median of all scores.

    :param scores: run scores, any shape (flattened)
    """
    return float(np.median(_as_scores(scores)))


def stratified_bootstrap_ci(
    scores: np.ndarray | list,
    statistic: Statistic = iqm,
    confidence: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile confidence interval of ``statistic`` under a bootstrap stratified by task.

    :param scores: shape ``(runs, tasks)`` (or ``(runs,)`` for one task)
    :param statistic: aggregate of a ``(runs, tasks)`` array, e.g. :func:`iqm`
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (same seed, same interval)
    :return: ``(low, high)``
    :raises ValueError: empty or non-finite scores, or ``confidence``/``resamples`` out of range
    """
    data = _as_scores(scores)
    check_bootstrap(confidence, resamples)
    # Each resample draws `runs` rows of every task j from task j's own runs (the stratification).
    resampled = stratified_resamples(data, resamples, np.random.default_rng(seed))
    return percentile_interval(np.array([statistic(sample) for sample in resampled]), confidence)


def aggregate(
    scores: np.ndarray | list, statistic: Statistic = iqm, confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """``(point estimate, ci_low, ci_high)`` of ``statistic`` with a stratified bootstrap interval.

    :param scores: shape ``(runs, tasks)`` (or ``(runs,)``)
    :param statistic: the aggregate, :func:`iqm` by default
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples
    :param seed: seed of the resampling
    """
    low, high = stratified_bootstrap_ci(scores, statistic, confidence, resamples, seed)
    return statistic(_as_scores(scores)), low, high


def ratio_ci(
    numerator: np.ndarray | list,
    denominator: np.ndarray | list,
    confidence: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Ratio of two groups' mean scores, ``(point, ci_low, ci_high)``, bootstrapping the runs of each group separately.

    For "A clears k times what B clears": both groups' runs are resampled independently (they share no seed
    pairing), and the interval is the percentile interval of the resampled ratios. A resample whose denominator
    mean is 0 gives ``inf`` (so is the point estimate when B's mean is 0); scores must be >= 0.

    :param numerator: run scores of group A, shape ``(runs,)``
    :param denominator: run scores of group B, shape ``(runs,)``
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (same seed, same interval)
    """
    a, b = (_as_scores(x)[:, 0] for x in (numerator, denominator))
    if np.any(a < 0) or np.any(b < 0):
        raise ValueError("ratio_ci needs non-negative scores (a ratio of means of mixed-sign scores is meaningless)")
    check_bootstrap(confidence, resamples)
    rng = np.random.default_rng(seed)
    means_a = resample_means(a, resamples, rng)  # group A's draws first, then group B's, from one stream
    means_b = resample_means(b, resamples, rng)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(means_b > 0, means_a / np.where(means_b > 0, means_b, 1.0), np.inf)
        point = float(a.mean() / b.mean()) if b.mean() > 0 else float("inf")
    # 'inverted_cdf' picks actual resampled ratios, so infinite ones give an infinite bound instead of NaN
    low, high = percentile_interval(ratios, confidence, method="inverted_cdf")
    return point, low, high
