"""The one bootstrap of the package: resampling with replacement and percentile intervals.

:func:`bootstrap_ci` is the plain percentile bootstrap of a mean (the evaluation tables); the experiment
aggregates (:mod:`sb3_skilltree.experiments.aggregate`) build their stratified and ratio intervals from the same
pieces: :func:`resample_means`, :func:`stratified_resamples` and :func:`percentile_interval`. Every function
draws from a ``numpy.random.Generator`` passed in, so the same seed gives the same interval.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from sb3_skilltree.common.checks import check_int, check_number

#: The ``np.quantile`` methods the intervals use.
QuantileMethod = Literal["linear", "inverted_cdf"]


def check_bootstrap(confidence: Any, resamples: Any) -> None:
    """Check a bootstrap's coverage and number of resamples.

    :param confidence: coverage, in (0, 1)
    :param resamples: number of resamples, an integer >= 1
    :raises TypeError: not a number / not an integer
    :raises ValueError: out of range
    """
    check_number("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    check_int("resamples", resamples, 1)


def resample_means(values: np.ndarray, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """Means of ``resamples`` resamples of ``values`` drawn with replacement.

    :param values: 1-D samples
    :param resamples: number of resamples
    :param rng: source of the draws (one ``(resamples, len(values))`` index matrix is drawn from it)
    :return: shape ``(resamples,)``
    """
    return values[rng.integers(0, values.size, size=(resamples, values.size))].mean(axis=1)


def stratified_resamples(scores: np.ndarray, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """Resamples of a ``(runs, tasks)`` array drawn with replacement separately within each task (column).

    :param scores: shape ``(runs, tasks)``
    :param resamples: number of resamples
    :param rng: source of the draws (one ``(resamples, runs, tasks)`` index array is drawn from it)
    :return: shape ``(resamples, runs, tasks)``: every resample keeps ``runs`` scores of every task
    """
    runs, tasks = scores.shape
    rows = rng.integers(0, runs, size=(resamples, runs, tasks))
    columns = np.broadcast_to(np.arange(tasks), (runs, tasks))
    return scores[rows, columns]


def percentile_interval(statistics: np.ndarray, confidence: float, method: QuantileMethod = "linear") -> tuple[float, float]:
    """The central ``confidence`` interval of resampled statistics (the percentile bootstrap interval).

    :param statistics: one statistic per resample
    :param confidence: coverage in (0, 1)
    :param method: ``np.quantile``'s method (``"inverted_cdf"`` keeps infinite statistics infinite, not NaN)
    :return: ``(low, high)``
    """
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(statistics, [alpha, 1.0 - alpha], method=method)
    return float(low), float(high)


def bootstrap_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean.

    :param values: the samples
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (same seed, same interval)
    :return: ``(low, high)``
    :raises ValueError: no values, or ``confidence``/``resamples`` out of range
    """
    data = np.asarray(values, dtype=np.float64)
    if data.size == 0:
        raise ValueError("bootstrap_ci needs at least one value")
    check_bootstrap(confidence, resamples)
    return percentile_interval(resample_means(data, resamples, np.random.default_rng(seed)), confidence)


def ratio_of_sums_ci(
    numerators: Sequence[float] | np.ndarray,
    denominators: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``sum(numerators) / sum(denominators)``, resampling the pairs.

    A resample whose denominators sum to 0 has no ratio and is left out (each of its pairs has a 0 denominator).

    :param numerators: one per sample (boxes cleared per episode, say)
    :param denominators: the matching ones (boxes met per episode), >= 0, summing to more than 0
    :param confidence: coverage in (0, 1)
    :param resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (same seed, same interval)
    :return: ``(low, high)``
    :raises ValueError: different lengths, negative denominators or ones that sum to 0, bad ``confidence``/``resamples``
    """
    n, d = np.asarray(numerators, dtype=np.float64), np.asarray(denominators, dtype=np.float64)
    if n.shape != d.shape or n.ndim != 1:
        raise ValueError(f"ratio_of_sums_ci needs two 1-D sequences of one length, got shapes {n.shape} and {d.shape}")
    if not (np.all(np.isfinite(n)) and np.all(np.isfinite(d))):
        raise ValueError("ratio_of_sums_ci needs finite numerators and denominators (got NaN or infinity)")
    if np.any(d < 0) or not d.sum() > 0:
        raise ValueError("ratio_of_sums_ci needs denominators >= 0 that sum to more than 0")
    check_bootstrap(confidence, resamples)
    index = np.random.default_rng(seed).integers(0, n.size, size=(resamples, n.size))
    totals = d[index].sum(axis=1)
    ratios = n[index].sum(axis=1)[totals > 0] / totals[totals > 0]
    if ratios.size == 0:
        raise ValueError(f"ratio_of_sums_ci: none of the {resamples} resamples has a denominator above 0; use more resamples")
    return percentile_interval(ratios, confidence)
