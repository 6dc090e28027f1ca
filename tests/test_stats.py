"""Tests for olive_bench.harness.stats."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from olive_bench.harness import stats

CI_KEYS = {"point", "low", "high", "method", "level", "reps", "seed"}


def _random_scores(runs: int, tasks: int, seed: int = 1) -> np.ndarray:
    """Normal scores (mean 1, sd 0.5) shaped (runs, tasks)."""
    return np.random.default_rng(seed).normal(1.0, 0.5, size=(runs, tasks))


# --- IQM and aggregates ----------------------------------------------------------------------------
def test_iqm_of_one_to_eight() -> None:
    # Trim 2 of 8 values at each end -> mean(3, 4, 5, 6) = 4.5.
    scores = np.arange(1.0, 9.0).reshape(4, 2)
    assert stats.iqm(scores) == pytest.approx(4.5)


def test_iqm_trims_outliers() -> None:
    scores = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]).reshape(4, 2)
    assert stats.iqm(scores) == pytest.approx(4.5)
    assert stats.aggregate(scores, "mean") == pytest.approx(16.0)


def test_iqm_equals_mean_for_constant_data() -> None:
    scores = np.full((5, 3), 0.37)
    assert stats.iqm(scores) == pytest.approx(np.mean(scores))


def test_aggregate_median_is_median_of_task_means() -> None:
    # Task means 1, 2, 10 -> median 2 (the pooled median would be 2.5).
    scores = np.array([[0.0, 1.0, 10.0], [2.0, 3.0, 10.0]])
    assert stats.aggregate(scores, "median") == pytest.approx(2.0)
    assert stats.aggregate(scores, "mean") == pytest.approx(13.0 / 3.0)
    assert stats.aggregate(scores, "iqm") == pytest.approx(stats.iqm(scores))


def test_aggregate_unknown_metric_lists_valid_names() -> None:
    with pytest.raises(ValueError, match=r"unknown metric 'max'; expected one of: iqm, median, mean"):
        stats.aggregate(np.ones((2, 2)), "max")


# --- Stratified bootstrap --------------------------------------------------------------------------
def test_bootstrap_ci_contains_point_and_has_all_keys() -> None:
    scores = _random_scores(10, 4)
    ci = stats.stratified_bootstrap_ci(scores, "iqm", reps=500, seed=3)
    assert set(ci) == CI_KEYS
    assert ci["point"] == pytest.approx(stats.iqm(scores))
    assert ci["low"] <= ci["point"] <= ci["high"]
    assert ci["low"] < ci["high"]
    assert ci["method"] == "stratified_bootstrap_percentile"
    assert (ci["level"], ci["reps"], ci["seed"]) == (0.95, 500, 3)


@pytest.mark.parametrize("metric", stats.METRICS)
def test_bootstrap_ci_is_deterministic_for_fixed_seed(metric: str) -> None:
    scores = _random_scores(8, 3)
    first = stats.stratified_bootstrap_ci(scores, metric, reps=300, seed=11)
    second = stats.stratified_bootstrap_ci(scores, metric, reps=300, seed=11)
    other = stats.stratified_bootstrap_ci(scores, metric, reps=300, seed=12)
    assert first == second
    assert (first["low"], first["high"]) != (other["low"], other["high"])


def test_bootstrap_ci_narrows_with_more_runs() -> None:
    few = stats.stratified_bootstrap_ci(_random_scores(5, 4), reps=1000)
    many = stats.stratified_bootstrap_ci(_random_scores(100, 4), reps=1000)
    assert many["high"] - many["low"] < 0.5 * (few["high"] - few["low"])


def test_bootstrap_ci_resamples_within_tasks() -> None:
    # Each task is constant across runs: a stratified resample can only reproduce the data, so the
    # interval collapses onto the point. Pooling runs across tasks would give a wide interval.
    scores = np.tile(np.array([0.0, 10.0, 20.0]), (6, 1))
    for metric in stats.METRICS:
        ci = stats.stratified_bootstrap_ci(scores, metric, reps=200)
        assert ci["low"] == pytest.approx(ci["point"]) and ci["high"] == pytest.approx(ci["point"])


def test_bootstrap_ci_width_matches_standard_error_of_the_mean() -> None:
    # One task, 400 runs, sd 1: a 95 % interval for the mean is about 2 * 1.96 / sqrt(400) = 0.196 wide.
    scores = np.random.default_rng(5).normal(0.0, 1.0, size=(400, 1))
    sd = np.std(scores)
    ci = stats.stratified_bootstrap_ci(scores, "mean", reps=4000, level=0.95)
    assert ci["high"] - ci["low"] == pytest.approx(2 * 1.96 * sd / np.sqrt(400), rel=0.1)
    narrow = stats.stratified_bootstrap_ci(scores, "mean", reps=4000, level=0.5)
    assert narrow["high"] - narrow["low"] == pytest.approx(2 * 0.6745 * sd / np.sqrt(400), rel=0.1)


def test_bootstrap_ci_rejects_one_run() -> None:
    with pytest.raises(ValueError, match=r"at least 2 runs \(rows\); got shape \(1, 3\)"):
        stats.stratified_bootstrap_ci(np.ones((1, 3)))


def test_bootstrap_ci_rejects_non_2d() -> None:
    with pytest.raises(ValueError, match=r"2-D array shaped \(runs, tasks\); got shape \(4,\)"):
        stats.stratified_bootstrap_ci(np.ones(4))


def test_bootstrap_ci_rejects_bad_level_and_metric() -> None:
    with pytest.raises(ValueError, match=r"level must be a number in \(0, 1\); got 95"):
        stats.stratified_bootstrap_ci(np.ones((3, 2)), level=95)
    with pytest.raises(ValueError, match=r"unknown metric 'IQM'"):
        stats.stratified_bootstrap_ci(np.ones((3, 2)), metric="IQM")


# --- Probability of improvement --------------------------------------------------------------------
def test_probability_of_improvement_dominating() -> None:
    y = _random_scores(6, 3)
    x = y.max() + 1.0 + _random_scores(4, 3, seed=2) ** 2
    assert stats.probability_of_improvement(x, y) == 1.0
    assert stats.probability_of_improvement(y, x) == 0.0


def test_probability_of_improvement_identical_samples() -> None:
    x = _random_scores(5, 3)
    assert stats.probability_of_improvement(x, x.copy()) == pytest.approx(0.5)


def test_probability_of_improvement_hand_computed_with_ties() -> None:
    # Task 0: x = [2, 3, 4], y = [3, 1] -> pairs 0, 1, .5, 1, 1, 1 -> 4.5 / 6 = 0.75.
    # Task 1: x = [0, 0, 5], y = [0, 1] -> pairs .5, 0, .5, 0, 1, 1 -> 3 / 6 = 0.5.
    x = np.array([[2.0, 0.0], [3.0, 0.0], [4.0, 5.0]])
    y = np.array([[3.0, 0.0], [1.0, 1.0]])
    assert stats.probability_of_improvement(x, y) == pytest.approx(0.625)
    assert stats.probability_of_improvement(y, x) == pytest.approx(0.375)


def test_probability_of_improvement_matches_mann_whitney_u() -> None:
    rng = np.random.default_rng(9)
    x = rng.integers(0, 5, size=(7, 3)).astype(float)  # many ties
    y = rng.integers(0, 5, size=(4, 3)).astype(float)
    expected = np.mean([mannwhitneyu(x[:, m], y[:, m]).statistic / (7 * 4) for m in range(3)])
    assert stats.probability_of_improvement(x, y) == pytest.approx(expected)


def test_probability_of_improvement_rejects_task_mismatch() -> None:
    with pytest.raises(ValueError, match=r"same number of tasks.*\(3, 2\).*\(3, 4\)"):
        stats.probability_of_improvement(np.ones((3, 2)), np.ones((3, 4)))


def test_probability_of_improvement_ci() -> None:
    x = _random_scores(8, 3, seed=4) + 0.3
    y = _random_scores(6, 3, seed=5)
    ci = stats.probability_of_improvement_ci(x, y, reps=500, seed=2)
    assert set(ci) == CI_KEYS
    assert ci["point"] == pytest.approx(stats.probability_of_improvement(x, y))
    assert 0.0 <= ci["low"] <= ci["point"] <= ci["high"] <= 1.0
    assert ci["low"] < ci["high"]
    assert ci == stats.probability_of_improvement_ci(x, y, reps=500, seed=2)
    dominated = stats.probability_of_improvement_ci(x + 100.0, y, reps=100)
    assert dominated["low"] == dominated["point"] == dominated["high"] == 1.0


def test_probability_of_improvement_ci_rejects_one_run() -> None:
    with pytest.raises(ValueError, match=r"y needs at least 2 runs \(rows\); got shape \(1, 3\)"):
        stats.probability_of_improvement_ci(np.ones((4, 3)), np.ones((1, 3)))


# --- Performance profiles --------------------------------------------------------------------------
def test_performance_profile_known_fractions() -> None:
    scores = np.array([[0.1, 0.5], [0.9, 0.3]])
    taus = np.array([0.0, 0.3, 0.5, 1.0])
    # Strictly greater: all 4, {0.5, 0.9}, {0.9}, none.
    np.testing.assert_allclose(stats.performance_profile(scores, taus), [1.0, 0.5, 0.25, 0.0])


def test_performance_profile_is_non_increasing() -> None:
    taus = np.linspace(-1.0, 3.0, 41)
    profile = stats.performance_profile(_random_scores(20, 5), taus)
    assert profile.shape == (41,)
    assert np.all(np.diff(profile) <= 0.0)
    assert profile[0] == 1.0 and profile[-1] == 0.0


def test_performance_profile_ci() -> None:
    scores = _random_scores(10, 3)
    taus = np.linspace(0.0, 2.0, 9)
    point, low, high = stats.performance_profile_ci(scores, taus, reps=500, seed=1)
    assert point.shape == low.shape == high.shape == (9,)
    np.testing.assert_allclose(point, stats.performance_profile(scores, taus))
    assert np.all(low <= point) and np.all(point <= high)
    assert np.any(low < high)
    again = stats.performance_profile_ci(scores, taus, reps=500, seed=1)
    for first, second in zip((point, low, high), again, strict=True):
        np.testing.assert_array_equal(first, second)


def test_performance_profile_rejects_bad_taus() -> None:
    with pytest.raises(ValueError, match=r"taus must be a non-empty 1-D array.*got shape \(2, 2\)"):
        stats.performance_profile(np.ones((2, 2)), np.zeros((2, 2)))


# --- Cross-check against rliable (installed by the test extra) ---------------------------------
def test_matches_rliable_if_available() -> None:
    rliable_metrics = pytest.importorskip("rliable.metrics")
    x = _random_scores(9, 4, seed=21)
    y = _random_scores(7, 4, seed=22)
    assert stats.iqm(x) == pytest.approx(rliable_metrics.aggregate_iqm(x))
    assert stats.aggregate(x, "median") == pytest.approx(rliable_metrics.aggregate_median(x))
    assert stats.probability_of_improvement(x, y) == pytest.approx(
        rliable_metrics.probability_of_improvement(x, y)
    )
