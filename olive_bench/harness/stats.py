"""Aggregate statistics over benchmark runs, in the style of rliable (Agarwal et al. 2021).

Scores are 2-D arrays shaped ``(runs, tasks)``: ``scores[n, m]`` is the score of run (seed) ``n``
on task ``m``. Uncertainty comes from a stratified bootstrap: each replicate resamples runs with
replacement independently within every task (column), so every task keeps its own number of runs.
Intervals are bootstrap percentile intervals. Randomness comes only from
``np.random.default_rng(seed)``, so results are reproducible for a fixed seed.

Metric definitions (matching rliable's ``aggregate_*`` functions):
    * ``"iqm"``: interquartile mean of all ``runs * tasks`` scores pooled,
      ``scipy.stats.trim_mean(scores.ravel(), 0.25)``.
    * ``"median"``: median over tasks of the per-task mean score.
    * ``"mean"``: mean over tasks of the per-task mean score.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import trim_mean

__all__ = [
    "BOOTSTRAP_METHOD",
    "METRICS",
    "aggregate",
    "iqm",
    "performance_profile",
    "performance_profile_ci",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "stratified_bootstrap_ci",
]

IQM_TRIM_FRACTION = 0.25
"""Fraction of the pooled scores cut from each end before averaging for the IQM."""
METRICS = ("iqm", "median", "mean")
"""Valid ``metric`` names for :func:`aggregate` and :func:`stratified_bootstrap_ci`."""
BOOTSTRAP_METHOD = "stratified_bootstrap_percentile"
"""Value of the ``"method"`` key in every interval this module returns."""
MIN_BOOTSTRAP_RUNS = 2
"""Fewest runs per score array a bootstrap accepts (one run cannot be resampled meaningfully)."""
DEFAULT_REPS = 2000
"""Default number of bootstrap replicates."""
DEFAULT_LEVEL = 0.95
"""Default coverage of bootstrap intervals."""
DEFAULT_SEED = 0
"""Default seed of the bootstrap random generator."""
TIE_CREDIT = 0.5
"""Credit a tied pair contributes to the probability of improvement."""
PERCENT = 100.0
BOOTSTRAP_CHUNK_ELEMENTS = 1 << 20
"""Most resampled values held in memory at once while bootstrapping an aggregate metric."""

Interval = dict[str, float | int | str]
"""Return type of the ``*_ci`` functions: point, low, high, method, level, reps, seed."""


# ==================================================================================================
# Validation
# ==================================================================================================
def _as_scores(scores: np.ndarray, name: str = "scores", min_runs: int = 1) -> np.ndarray:
    """Return ``scores`` as a finite float array shaped ``(runs, tasks)``.

    Args:
        scores: Array-like expected to be shaped ``(runs, tasks)``.
        name: Argument name used in error messages.
        min_runs: Smallest acceptable number of runs (rows).

    Returns:
        The scores as float64, shape ``(runs, tasks)``.

    Raises:
        ValueError: If the array is not 2-D, has too few runs, no tasks, or holds NaN/inf.
    """
    arr = np.asarray(scores, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array shaped (runs, tasks); got shape {arr.shape}")
    if arr.shape[0] < min_runs:
        raise ValueError(f"{name} needs at least {min_runs} runs (rows); got shape {arr.shape}")
    if arr.shape[1] < 1:
        raise ValueError(f"{name} needs at least 1 task (column); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got NaN or inf in an array of shape {arr.shape}")
    return arr


def _check_metric(metric: str) -> str:
    """Return ``metric`` if it is one of :data:`METRICS`.

    Args:
        metric: Metric name.

    Returns:
        The same name.

    Raises:
        ValueError: Listing the valid names.
    """
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; expected one of: {', '.join(METRICS)}")
    return metric


def _check_bootstrap_args(reps: int, level: float, seed: int) -> None:
    """Validate the shared bootstrap arguments.

    Args:
        reps: Number of replicates (integer >= 1).
        level: Interval coverage in ``(0, 1)``.
        seed: Generator seed (integer >= 0).

    Raises:
        ValueError: Naming the bad argument and its value.
    """
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 1:
        raise ValueError(f"reps must be an integer >= 1; got {reps!r}")
    if not (isinstance(level, (int, float, np.floating)) and 0.0 < float(level) < 1.0):
        raise ValueError(f"level must be a number in (0, 1); got {level!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0; got {seed!r}")


# ==================================================================================================
# Point estimates
# ==================================================================================================
def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all scores pooled.

    Cuts 25 % of the pooled scores from each end and averages the rest, exactly
    ``scipy.stats.trim_mean(scores.ravel(), 0.25)`` as rliable does.

    Args:
        scores: Scores shaped ``(runs, tasks)`` (any shape is accepted and pooled), non-empty, finite.

    Returns:
        The IQM, in the unit of the scores.

    Raises:
        ValueError: If ``scores`` is empty or holds NaN/inf.
    """
    flat = np.asarray(scores, dtype=float).ravel()
    if flat.size == 0:
        raise ValueError("scores must hold at least one value; got an empty array")
    if not np.all(np.isfinite(flat)):
        raise ValueError("scores must be finite; got NaN or inf")
    return float(trim_mean(flat, IQM_TRIM_FRACTION))


def _iqm_batch(samples: np.ndarray) -> np.ndarray:
    """Pooled IQM of each sample in a batch shaped ``(R, runs, tasks)``; returns ``(R,)``."""
    return np.asarray(trim_mean(samples.reshape(samples.shape[0], -1), IQM_TRIM_FRACTION, axis=1))


def _median_batch(samples: np.ndarray) -> np.ndarray:
    """Median of per-task means of each sample in a batch ``(R, runs, tasks)``; returns ``(R,)``."""
    return np.median(np.mean(samples, axis=1), axis=1)


def _mean_batch(samples: np.ndarray) -> np.ndarray:
    """Mean of per-task means of each sample in a batch ``(R, runs, tasks)``; returns ``(R,)``."""
    return np.mean(np.mean(samples, axis=1), axis=1)


_BATCH_METRICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "iqm": _iqm_batch,
    "median": _median_batch,
    "mean": _mean_batch,
}


def aggregate(scores: np.ndarray, metric: str) -> float:
    """Aggregate performance of one method across runs and tasks.

    Args:
        scores: Scores shaped ``(runs, tasks)``, finite.
        metric: ``"iqm"`` (pooled interquartile mean), ``"median"`` (median of per-task means) or
            ``"mean"`` (mean of per-task means).

    Returns:
        The aggregate score, in the unit of the scores.

    Raises:
        ValueError: If ``metric`` is unknown (listing the valid names) or ``scores`` is not a finite
            2-D array.
    """
    name = _check_metric(metric)
    arr = _as_scores(scores)
    return float(_BATCH_METRICS[name](arr[np.newaxis])[0])


# ==================================================================================================
# Stratified bootstrap
# ==================================================================================================
def _stratified_resamples(scores: np.ndarray, rng: np.random.Generator, count: int) -> np.ndarray:
    """Stratified bootstrap replicates: resample rows with replacement within each column.

    Args:
        scores: Scores shaped ``(runs, tasks)``.
        rng: Random generator (advanced in place).
        count: Number of replicates ``R`` to draw.

    Returns:
        Replicates shaped ``(R, runs, tasks)``; column ``m`` of each only holds values from column
        ``m`` of ``scores``.
    """
    runs, tasks = scores.shape
    rows = rng.integers(0, runs, size=(count, runs, tasks))
    return scores[rows, np.arange(tasks)]


def _stratified_resample(scores: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One stratified bootstrap replicate of ``scores`` shaped ``(runs, tasks)``; same shape out."""
    return _stratified_resamples(scores, rng, 1)[0]


def _chunk_sizes(reps: int, sample_size: int) -> list[int]:
    """Split ``reps`` replicates into batches holding at most :data:`BOOTSTRAP_CHUNK_ELEMENTS` values.

    Args:
        reps: Total number of replicates.
        sample_size: Values per replicate (``runs * tasks``).

    Returns:
        Batch sizes summing to ``reps``.
    """
    per_chunk = max(1, BOOTSTRAP_CHUNK_ELEMENTS // sample_size)
    full, rest = divmod(reps, per_chunk)
    return [per_chunk] * full + ([rest] if rest else [])


def _percentile_bounds(replicates: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Bootstrap percentile interval of replicates along axis 0.

    Args:
        replicates: Replicate statistics shaped ``(reps,)`` or ``(reps, K)``.
        level: Coverage in ``(0, 1)``.

    Returns:
        ``(low, high)``: the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles, each shaped
        ``()`` or ``(K,)``.
    """
    low_q = PERCENT * (1.0 - level) / 2.0
    high_q = PERCENT * (1.0 + level) / 2.0
    low, high = np.percentile(replicates, [low_q, high_q], axis=0)
    return low, high


def _interval(point: float, replicates: np.ndarray, level: float, reps: int, seed: int) -> Interval:
    """Assemble the interval dictionary returned by the ``*_ci`` functions.

    Args:
        point: Point estimate on the original data.
        replicates: Replicate statistics shaped ``(reps,)``.
        level: Coverage in ``(0, 1)``.
        reps: Number of replicates.
        seed: Generator seed.

    Returns:
        ``{"point", "low", "high", "method", "level", "reps", "seed"}``.
    """
    low, high = _percentile_bounds(replicates, level)
    return {
        "point": float(point),
        "low": float(low),
        "high": float(high),
        "method": BOOTSTRAP_METHOD,
        "level": float(level),
        "reps": int(reps),
        "seed": int(seed),
    }


def stratified_bootstrap_ci(
    scores: np.ndarray,
    metric: str = "iqm",
    reps: int = DEFAULT_REPS,
    level: float = DEFAULT_LEVEL,
    seed: int = DEFAULT_SEED,
) -> Interval:
    """Point estimate and stratified-bootstrap percentile interval of an aggregate metric.

    Each of ``reps`` replicates resamples the runs of every task (column) with replacement,
    independently per task, and evaluates ``metric`` on the replicate. The interval is the
    ``(1 - level) / 2`` to ``(1 + level) / 2`` percentile range of the replicate values.

    Args:
        scores: Scores shaped ``(runs, tasks)`` with ``runs >= 2``, finite.
        metric: One of :data:`METRICS`; see :func:`aggregate`.
        reps: Number of bootstrap replicates (>= 1).
        level: Interval coverage in ``(0, 1)``.
        seed: Seed for ``np.random.default_rng`` (>= 0).

    Returns:
        ``{"point": float, "low": float, "high": float,
        "method": "stratified_bootstrap_percentile", "level": float, "reps": int, "seed": int}``.

    Raises:
        ValueError: If ``scores`` is not 2-D or has fewer than 2 runs (stating the shape given), the
            metric is unknown, or a bootstrap argument is out of range.
    """
    name = _check_metric(metric)
    arr = _as_scores(scores, min_runs=MIN_BOOTSTRAP_RUNS)
    _check_bootstrap_args(reps, level, seed)
    statistic = _BATCH_METRICS[name]
    rng = np.random.default_rng(seed)
    replicates = np.concatenate(
        [statistic(_stratified_resamples(arr, rng, count)) for count in _chunk_sizes(reps, arr.size)]
    )
    return _interval(float(statistic(arr[np.newaxis])[0]), replicates, level, reps, seed)


# ==================================================================================================
# Probability of improvement
# ==================================================================================================
def _as_score_pair(x: np.ndarray, y: np.ndarray, min_runs: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate two score arrays over the same tasks.

    Args:
        x: Scores shaped ``(runs_x, tasks)``.
        y: Scores shaped ``(runs_y, tasks)``.
        min_runs: Smallest acceptable number of runs in each.

    Returns:
        Both as float arrays.

    Raises:
        ValueError: If either is invalid or their task counts differ.
    """
    x_arr = _as_scores(x, "x", min_runs)
    y_arr = _as_scores(y, "y", min_runs)
    if x_arr.shape[1] != y_arr.shape[1]:
        raise ValueError(
            "x and y must have the same number of tasks (columns); "
            f"got x shape {x_arr.shape} and y shape {y_arr.shape}"
        )
    return x_arr, y_arr


def _improvement(x: np.ndarray, y: np.ndarray) -> float:
    """Mean over tasks of P(X > Y) + 0.5 P(X = Y), for validated arrays ``(n, tasks)``, ``(m, tasks)``."""
    diff = x[:, np.newaxis, :] - y[np.newaxis, :, :]
    per_task = np.mean(diff > 0.0, axis=(0, 1)) + TIE_CREDIT * np.mean(diff == 0.0, axis=(0, 1))
    return float(np.mean(per_task))


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """Probability that method X scores higher than method Y on a random task, ties counting 1/2.

    For each task ``m`` this is the Mann-Whitney statistic ``U / (n * k)`` over all ``n * k`` pairs
    of runs, ``U = #{x > y} + 0.5 * #{x == y}``; the result is the mean over tasks.

    Args:
        x: Scores of method X shaped ``(runs_x, tasks)``, finite.
        y: Scores of method Y shaped ``(runs_y, tasks)``, finite, same ``tasks``.

    Returns:
        The probability of improvement in ``[0, 1]``; 0.5 means no difference.

    Raises:
        ValueError: If either array is not a finite 2-D array or the task counts differ.
    """
    x_arr, y_arr = _as_score_pair(x, y, min_runs=1)
    return _improvement(x_arr, y_arr)


def probability_of_improvement_ci(
    x: np.ndarray,
    y: np.ndarray,
    reps: int = DEFAULT_REPS,
    level: float = DEFAULT_LEVEL,
    seed: int = DEFAULT_SEED,
) -> Interval:
    """Probability of improvement with a stratified-bootstrap percentile interval.

    Each replicate resamples the runs of ``x`` and of ``y`` with replacement, independently within
    every task, then evaluates :func:`probability_of_improvement`.

    Args:
        x: Scores of method X shaped ``(runs_x, tasks)``, ``runs_x >= 2``.
        y: Scores of method Y shaped ``(runs_y, tasks)``, ``runs_y >= 2``, same ``tasks``.
        reps: Number of bootstrap replicates (>= 1).
        level: Interval coverage in ``(0, 1)``.
        seed: Seed for ``np.random.default_rng`` (>= 0).

    Returns:
        The same dictionary as :func:`stratified_bootstrap_ci`.

    Raises:
        ValueError: If an array is invalid, has fewer than 2 runs, the task counts differ, or a
            bootstrap argument is out of range.
    """
    x_arr, y_arr = _as_score_pair(x, y, min_runs=MIN_BOOTSTRAP_RUNS)
    _check_bootstrap_args(reps, level, seed)
    rng = np.random.default_rng(seed)
    replicates = np.array(
        [
            _improvement(_stratified_resample(x_arr, rng), _stratified_resample(y_arr, rng))
            for _ in range(reps)
        ]
    )
    return _interval(_improvement(x_arr, y_arr), replicates, level, reps, seed)


# ==================================================================================================
# Performance profiles
# ==================================================================================================
def _as_taus(taus: np.ndarray) -> np.ndarray:
    """Return thresholds as a finite 1-D float array shaped ``(K,)``, ``K >= 1``.

    Raises:
        ValueError: If ``taus`` is not a non-empty finite 1-D array.
    """
    arr = np.asarray(taus, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"taus must be a non-empty 1-D array shaped (K,); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("taus must be finite; got NaN or inf")
    return arr


def _profile(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of pooled scores strictly above each threshold; shape ``(K,)``."""
    return np.mean(scores.ravel()[np.newaxis, :] > taus[:, np.newaxis], axis=1)


def performance_profile(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Score distribution: fraction of all (run, task) scores strictly greater than each ``tau``.

    Args:
        scores: Scores shaped ``(runs, tasks)``, finite.
        taus: Thresholds shaped ``(K,)``, in the unit of the scores.

    Returns:
        Fractions in ``[0, 1]``, shape ``(K,)``; non-increasing when ``taus`` is sorted ascending.

    Raises:
        ValueError: If ``scores`` is not a finite 2-D array or ``taus`` not a finite 1-D array.
    """
    return _profile(_as_scores(scores), _as_taus(taus))


def performance_profile_ci(
    scores: np.ndarray,
    taus: np.ndarray,
    reps: int = DEFAULT_REPS,
    level: float = DEFAULT_LEVEL,
    seed: int = DEFAULT_SEED,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Performance profile with pointwise stratified-bootstrap percentile intervals.

    Args:
        scores: Scores shaped ``(runs, tasks)``, ``runs >= 2``, finite.
        taus: Thresholds shaped ``(K,)``.
        reps: Number of bootstrap replicates (>= 1).
        level: Interval coverage in ``(0, 1)``, applied to each threshold separately.
        seed: Seed for ``np.random.default_rng`` (>= 0).

    Returns:
        ``(point, low, high)``, each shaped ``(K,)``.

    Raises:
        ValueError: If ``scores`` is not 2-D or has fewer than 2 runs, ``taus`` is invalid, or a
            bootstrap argument is out of range.
    """
    arr = _as_scores(scores, min_runs=MIN_BOOTSTRAP_RUNS)
    thresholds = _as_taus(taus)
    _check_bootstrap_args(reps, level, seed)
    rng = np.random.default_rng(seed)
    replicates = np.stack([_profile(_stratified_resample(arr, rng), thresholds) for _ in range(reps)])
    low, high = _percentile_bounds(replicates, level)
    return _profile(arr, thresholds), np.asarray(low), np.asarray(high)
