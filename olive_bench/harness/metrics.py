"""Per-run metrics computed from recorded ground-truth time series.

Every function here is pure: it takes numpy arrays (or floats) that a run recorded, validates them,
and returns a number or an array. Nothing is printed, cached or read from disk.

Conventions:
    * Time series are 1-D arrays shaped ``(T,)`` sampled uniformly at ``fs`` Hz unless stated.
    * Positions are in metres, velocities in m/s, speeds (velocity magnitudes) in m/s, metabolic
      rates in W (any consistent unit works for the relative metrics), latencies in seconds.
    * Invalid input raises :class:`ValueError` saying what was expected and what was given.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "com_variance",
    "convergence_step",
    "effort_reduction",
    "latency_percentiles",
    "learning_curve",
    "log_dimensionless_jerk",
    "margin_of_stability",
    "sparc",
    "symmetry_index",
]

# --- SPARC -----------------------------------------------------------------------------------------
MIN_SPARC_SAMPLES = 2
"""Fewest speed samples :func:`sparc` accepts."""

# --- LDLJ ------------------------------------------------------------------------------------------
MIN_LDLJ_SAMPLES = 3
"""Fewest speed samples :func:`log_dimensionless_jerk` accepts (a second difference needs three)."""

# --- Centre of mass --------------------------------------------------------------------------------
COM_COLUMNS = 3
"""Columns of a centre-of-mass trajectory: x (forward), y (lateral), z (vertical)."""
FORWARD_AXIS = 0
"""Column of the forward (walking-direction) coordinate in a ``(T, 3)`` CoM trajectory."""
VERTICAL_AXIS = 2
"""Column of the vertical coordinate in a ``(T, 3)`` CoM trajectory."""
MIN_COM_SAMPLES = 2
"""Fewest CoM samples :func:`com_variance` accepts (a linear fit needs two)."""

# --- Learning curves -------------------------------------------------------------------------------
FINAL_LEVEL_DIVISOR = 10
"""The final level of a learning curve averages its last ``max(1, B // FINAL_LEVEL_DIVISOR)`` bins."""
DEFAULT_CONVERGENCE_TOLERANCE = 0.05
"""Default relative band (5 %) around the final level within which a learning curve has settled."""
DEFAULT_BIN_STEPS = 100
"""Default number of walking steps per learning-curve bin."""

# --- Units -----------------------------------------------------------------------------------------
PERCENT = 100.0
"""Scale from a fraction to a percentage."""
MS_PER_S = 1000.0
"""Milliseconds per second."""
MEDIAN_PERCENTILE = 50.0
TAIL_PERCENTILE = 99.0
STANDARD_GRAVITY = 9.81
"""Gravitational acceleration in m/s^2 used by :func:`margin_of_stability` by default."""


# ==================================================================================================
# Validation helpers
# ==================================================================================================
def _as_finite_1d(values: np.ndarray, name: str, min_len: int = 1) -> np.ndarray:
    """Return ``values`` as a finite 1-D float array of at least ``min_len`` samples.

    Args:
        values: Array-like expected to have shape ``(T,)``.
        name: Argument name used in error messages.
        min_len: Smallest acceptable ``T``.

    Returns:
        The values as a float64 array shaped ``(T,)``.

    Raises:
        ValueError: If the array is not 1-D, is too short or holds NaN/inf.
    """
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array shaped (T,); got shape {arr.shape}")
    if arr.size < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples; got {arr.size}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"{name} must be finite; got {arr[bad]} at index {bad}")
    return arr


def _check_positive(value: float, name: str) -> float:
    """Return ``value`` as a float after checking it is finite and strictly positive.

    Args:
        value: The scalar to check.
        name: Argument name used in error messages.

    Returns:
        ``float(value)``.

    Raises:
        ValueError: If the value is not a finite number greater than zero.
    """
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return number


def _check_non_negative(arr: np.ndarray, name: str) -> None:
    """Raise if any entry of ``arr`` is negative.

    Args:
        arr: Array of any shape.
        name: Argument name used in error messages.

    Raises:
        ValueError: Naming the first negative value and its index.
    """
    if np.any(arr < 0.0):
        bad = int(np.flatnonzero(arr < 0.0)[0])
        raise ValueError(
            f"{name} must be non-negative (a speed is a velocity magnitude); got {arr[bad]} at index {bad}"
        )


def _check_same_shape(reference: np.ndarray, ref_name: str, other: np.ndarray, other_name: str) -> None:
    """Raise if two arrays differ in shape.

    Args:
        reference: First array.
        ref_name: Its argument name.
        other: Second array.
        other_name: Its argument name.

    Raises:
        ValueError: Stating both shapes.
    """
    if reference.shape != other.shape:
        raise ValueError(
            f"{other_name} must have the same shape as {ref_name} {reference.shape}; got {other.shape}"
        )


# ==================================================================================================
# Smoothness
# ==================================================================================================
def _sparc_fft_length(n_samples: int, padlevel: int) -> int:
    """Number of FFT points SPARC uses for a signal of ``n_samples`` samples.

    The length is the next power of two at or above ``n_samples * 2**padlevel``, which equals
    ``2 ** (ceil(log2(n_samples)) + padlevel)``.

    Args:
        n_samples: Signal length ``T`` (>= 1).
        padlevel: Zero-padding exponent (>= 0).

    Returns:
        The FFT length, a power of two.
    """
    return 1 << ((n_samples - 1).bit_length() + padlevel)


def sparc(
    speed: np.ndarray, fs: float, padlevel: int = 4, fc: float = 10.0, amp_th: float = 0.05
) -> float:
    """Spectral arc length (SPARC) smoothness of a speed profile.

    Follows Balasubramanian et al. (2012, 2015):

    1. Zero-pad the speed to ``N`` points, where ``N`` is the next power of two at or above
       ``T * 2**padlevel`` (equivalently ``2 ** (ceil(log2 T) + padlevel)``; for ``T = 200`` and
       ``padlevel = 4`` that is 4096). This is the convention that reproduces the published value
       -1.41403 for ``exp(-5 t^2)`` sampled at 100 Hz on ``t in [-1, 1)``; padding to exactly
       ``T * 2**padlevel`` points (3200) gives -1.41348 instead.
    2. Take the one-sided FFT magnitude on frequencies ``0 .. fs/2`` and normalise it by its DC value.
    3. Adaptive cut-off: keep frequencies ``<= fc`` Hz, then within those keep bins up to the last one
       whose normalised magnitude is ``>= amp_th`` (the DC bin is 1, so the band always starts at 0).
    4. Return minus the arc length of the normalised magnitude against frequency divided by the
       cut-off frequency ``f_c``: ``-sum(sqrt((df / f_c)^2 + dM^2))``.

    Values are negative; closer to zero means smoother.

    Args:
        speed: Speed profile (velocity magnitude) in m/s, shape ``(T,)``, ``T >= 2``, non-negative
            with a positive sum. Only its shape matters (SPARC is amplitude invariant).
        fs: Sampling frequency in Hz (> 0).
        padlevel: Zero-padding exponent (integer >= 0); see step 1.
        fc: Maximum cut-off frequency in Hz (> 0). Frequencies above Nyquist (``fs / 2``) are never
            used.
        amp_th: Normalised-magnitude threshold of the adaptive cut-off, in ``(0, 1]``.

    Returns:
        The spectral arc length (dimensionless, <= 0).

    Raises:
        ValueError: If any argument is out of range, or the cut-off leaves only the DC bin.
    """
    values = _as_finite_1d(speed, "speed", MIN_SPARC_SAMPLES)
    _check_non_negative(values, "speed")
    rate = _check_positive(fs, "fs")
    cutoff = _check_positive(fc, "fc")
    if isinstance(padlevel, bool) or not isinstance(padlevel, (int, np.integer)) or padlevel < 0:
        raise ValueError(f"padlevel must be an integer >= 0; got {padlevel!r}")
    if not (0.0 < float(amp_th) <= 1.0):
        raise ValueError(f"amp_th must be in (0, 1]; got {amp_th!r}")

    n_fft = _sparc_fft_length(values.size, int(padlevel))
    freqs = np.fft.rfftfreq(n_fft, d=1.0 / rate)
    magnitude = np.abs(np.fft.rfft(values, n=n_fft))
    dc = magnitude[0]
    if not dc > 0.0:
        raise ValueError(f"speed must have a positive sum (the DC magnitude); got sum {values.sum()}")
    magnitude = magnitude / dc

    in_band = magnitude[freqs <= cutoff]
    last = int(np.flatnonzero(in_band >= amp_th)[-1])
    if last == 0:
        raise ValueError(
            f"the cut-off keeps only the DC bin (frequency resolution {rate / n_fft} Hz, fc={fc} Hz, "
            f"amp_th={amp_th}); expected at least two bins: raise fc, padlevel or lower amp_th"
        )
    band_freqs = freqs[: last + 1]
    band_mag = magnitude[: last + 1]
    d_freq = np.diff(band_freqs) / band_freqs[-1]
    d_mag = np.diff(band_mag)
    return -float(np.sum(np.hypot(d_freq, d_mag)))


def log_dimensionless_jerk(speed: np.ndarray, fs: float) -> float:
    """Log dimensionless jerk (LDLJ) of a speed profile.

    ``LDLJ = -ln( (D^3 / v_peak^2) * integral (d^2 v / dt^2)^2 dt )`` with the discretisation that
    reproduces the published value -5.81636 for ``exp(-5 t^2)`` sampled at 100 Hz on ``t in [-1, 1)``:

    * duration ``D = T / fs`` (number of samples times the sample period, not ``(T - 1) / fs``);
    * second derivative by the plain second difference ``np.diff(v, 2) * fs**2`` (``T - 2`` values,
      no edge padding; ``np.gradient`` applied twice gives -5.8151 instead);
    * integral by a rectangle sum ``sum(jerk**2) / fs`` (a trapezoid gives -5.81625);
    * ``v_peak = max(v)``.

    Values are negative for typical movements; closer to zero (larger) means smoother. A profile
    whose second difference is identically zero (constant or linear speed) returns ``+inf``.

    Args:
        speed: Speed profile (velocity magnitude) in m/s, shape ``(T,)``, ``T >= 3``, non-negative
            with a positive peak.
        fs: Sampling frequency in Hz (> 0).

    Returns:
        The LDLJ (dimensionless).

    Raises:
        ValueError: If the profile is too short, negative, all zero or ``fs`` is not positive.
    """
    values = _as_finite_1d(speed, "speed", MIN_LDLJ_SAMPLES)
    _check_non_negative(values, "speed")
    rate = _check_positive(fs, "fs")
    v_peak = float(np.max(values))
    if v_peak <= 0.0:
        raise ValueError("speed must have a positive peak; got an all-zero profile")

    duration_s = values.size / rate
    jerk = np.diff(values, 2) * rate**2
    jerk_integral = float(np.sum(jerk**2)) / rate
    if jerk_integral == 0.0:
        return math.inf
    dimensionless_jerk = duration_s**3 / v_peak**2 * jerk_integral
    return -math.log(dimensionless_jerk)


# ==================================================================================================
# Effort
# ==================================================================================================
def effort_reduction(
    cost_assisted: float | np.ndarray, cost_reference: float | np.ndarray
) -> float | np.ndarray:
    """Relative reduction of a cost (e.g. metabolic rate) with assistance, in percent.

    ``100 * (reference - assisted) / reference``; positive means the assistance lowered the cost.

    Args:
        cost_assisted: Cost with assistance, a float or an array (e.g. W, shape ``S``).
        cost_reference: Cost without assistance (or with the baseline controller), same unit, a float
            or an array broadcastable against ``cost_assisted``. Every value must be > 0.

    Returns:
        The reduction in percent: a float when both inputs are scalars, otherwise an array with the
        broadcast shape.

    Raises:
        ValueError: If a reference value is <= 0 or not finite (naming it), or the shapes do not
            broadcast.
    """
    assisted = np.asarray(cost_assisted, dtype=float)
    reference = np.asarray(cost_reference, dtype=float)
    try:
        np.broadcast_shapes(assisted.shape, reference.shape)
    except ValueError:
        raise ValueError(
            f"cost_assisted shape {assisted.shape} and cost_reference shape {reference.shape} "
            "must broadcast together"
        ) from None
    invalid = ~(np.isfinite(reference) & (reference > 0.0))
    if np.any(invalid):
        bad = float(reference[invalid].ravel()[0])
        raise ValueError(f"cost_reference must be finite and > 0; got {bad}")
    reduction = PERCENT * (reference - assisted) / reference
    if reduction.ndim == 0:
        return float(reduction)
    return reduction


# ==================================================================================================
# Balance
# ==================================================================================================
def com_variance(com: np.ndarray) -> float:
    """Sway of the centre of mass: vertical variance plus detrended forward variance, in m^2.

    ``var(z - mean(z)) + var(x - linear_fit(x))`` where ``x`` is column 0 (forward), ``z`` column 2
    (vertical), the linear fit is a least-squares line against the sample index (progression at a
    steady speed is removed; the residual does not depend on the sampling rate for uniform
    sampling), and both variances are population variances (``ddof = 0``). The lateral column 1 is
    not used.

    Args:
        com: Centre-of-mass positions in metres, shape ``(T, 3)`` with columns (x forward, y lateral,
            z vertical), ``T >= 2``, uniformly sampled.

    Returns:
        The summed variance in m^2 (>= 0).

    Raises:
        ValueError: If ``com`` is not shaped ``(T, 3)`` with ``T >= 2`` or holds NaN/inf.
    """
    arr = np.asarray(com, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != COM_COLUMNS or arr.shape[0] < MIN_COM_SAMPLES:
        raise ValueError(
            f"com must be shaped (T, {COM_COLUMNS}) with T >= {MIN_COM_SAMPLES}; got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("com must be finite; got NaN or inf")
    vertical = arr[:, VERTICAL_AXIS]
    forward_residual = _linear_detrend(arr[:, FORWARD_AXIS])
    return float(np.var(vertical) + np.var(forward_residual))


def _linear_detrend(values: np.ndarray) -> np.ndarray:
    """Remove the least-squares line (against sample index) from a 1-D series.

    Args:
        values: Series shaped ``(T,)``, ``T >= 2``.

    Returns:
        The residual, shape ``(T,)``, with zero mean and zero slope.
    """
    index = np.arange(values.size, dtype=float)
    index -= index.mean()
    centred = values - values.mean()
    slope = float(np.dot(index, centred) / np.dot(index, index))
    return centred - slope * index


def margin_of_stability(
    com_x: np.ndarray,
    com_vx: np.ndarray,
    bos_front_x: np.ndarray,
    leg_length_m: float,
    g: float = STANDARD_GRAVITY,
) -> np.ndarray:
    """Anterior margin of stability (Hof et al. 2005).

    Extrapolated centre of mass ``XcoM = x + v / w0`` with ``w0 = sqrt(g / l)``;
    ``MoS = bos_front_x - XcoM``. Positive means the XcoM is behind the front of the base of support.

    Args:
        com_x: Forward CoM position in metres, shape ``(T,)``.
        com_vx: Forward CoM velocity in m/s, shape ``(T,)``.
        bos_front_x: Forward position of the front edge of the base of support in metres, ``(T,)``.
        leg_length_m: Pendulum (leg) length ``l`` in metres (> 0).
        g: Gravitational acceleration in m/s^2 (> 0).

    Returns:
        The margin of stability in metres, shape ``(T,)``.

    Raises:
        ValueError: If the arrays are not 1-D of equal shape, hold NaN/inf, or ``leg_length_m`` or
            ``g`` is not positive.
    """
    x = _as_finite_1d(com_x, "com_x")
    vx = _as_finite_1d(com_vx, "com_vx")
    bos = _as_finite_1d(bos_front_x, "bos_front_x")
    _check_same_shape(x, "com_x", vx, "com_vx")
    _check_same_shape(x, "com_x", bos, "bos_front_x")
    length = _check_positive(leg_length_m, "leg_length_m")
    gravity = _check_positive(g, "g")
    omega0 = math.sqrt(gravity / length)
    xcom = x + vx / omega0
    return bos - xcom


# ==================================================================================================
# Learning curves
# ==================================================================================================
def convergence_step(
    effort_per_bin: np.ndarray, tolerance: float = DEFAULT_CONVERGENCE_TOLERANCE
) -> tuple[int | None, bool]:
    """First bin from which a learning curve stays within a relative band of its final level.

    Rule, for a curve ``e`` of ``B`` bins:

    * final level ``L = mean(e[B - k:])`` with ``k = max(1, B // 10)`` (the last 10 % of bins,
      rounded down, at least one);
    * bin ``b`` is settled when ``|e[b] - L| <= tolerance * |L|``;
    * the convergence index is the smallest ``i`` such that every bin ``i, i+1, ..., B-1`` is
      settled (a curve that leaves the band and re-enters converges at the re-entry);
    * the result is censored (``(None, True)``) when no such ``i`` exists or ``i = B - 1``, i.e. the
      curve does not settle before its last bin. Otherwise it is ``(i, False)``.

    Args:
        effort_per_bin: Learning curve, e.g. mean metabolic rate per 100 walking steps (any
            consistent unit), shape ``(B,)``, ``B >= 1``, finite, with a non-zero final level.
        tolerance: Relative half-width of the band (> 0); 0.05 means 5 % of the final level.

    Returns:
        ``(index, censored)``: the bin index (0-based) and ``False``, or ``None`` and ``True``.

    Raises:
        ValueError: If the curve is not a finite 1-D array, its final level is zero, or
            ``tolerance`` is not positive.
    """
    curve = _as_finite_1d(effort_per_bin, "effort_per_bin")
    rel_tol = _check_positive(tolerance, "tolerance")
    n_bins = curve.size
    n_final = max(1, n_bins // FINAL_LEVEL_DIVISOR)
    final_level = float(np.mean(curve[n_bins - n_final :]))
    if final_level == 0.0:
        raise ValueError("effort_per_bin has a final level of 0; a relative tolerance needs a non-zero level")
    settled = np.abs(curve - final_level) <= rel_tol * abs(final_level)
    unsettled = np.flatnonzero(~settled)
    first = 0 if unsettled.size == 0 else int(unsettled[-1]) + 1
    if first >= n_bins - 1:
        return None, True
    return first, False


def learning_curve(
    walking_steps: np.ndarray, effort: np.ndarray, bin_steps: int = DEFAULT_BIN_STEPS
) -> np.ndarray:
    """Mean effort per bin of ``bin_steps`` walking steps.

    Control step ``t`` belongs to bin ``walking_steps[t] // bin_steps``, so bin ``b`` averages the
    control steps taken while the cumulative walking-step count was in
    ``[b * bin_steps, (b + 1) * bin_steps)``. With ``max_steps = walking_steps[-1]`` there are
    ``B = max_steps // bin_steps`` complete bins; control steps in the partial bin after them are
    dropped. A complete bin that holds no control step (the count jumped over it) is NaN. If fewer
    than ``bin_steps`` walking steps were recorded the result is empty.

    Args:
        walking_steps: Cumulative walking-step count at each control step, shape ``(T,)``,
            non-negative, integer-valued, non-decreasing.
        effort: Metabolic rate (e.g. W) at each control step, shape ``(T,)``.
        bin_steps: Walking steps per bin (integer >= 1).

    Returns:
        Mean effort per bin, shape ``(B,)``, in the unit of ``effort``.

    Raises:
        ValueError: If the arrays differ in shape, are not 1-D and finite, the step counts are
            negative, fractional or decreasing, or ``bin_steps`` is not a positive integer.
    """
    steps = _as_finite_1d(walking_steps, "walking_steps")
    values = _as_finite_1d(effort, "effort")
    _check_same_shape(steps, "walking_steps", values, "effort")
    if isinstance(bin_steps, bool) or not isinstance(bin_steps, (int, np.integer)) or bin_steps < 1:
        raise ValueError(f"bin_steps must be an integer >= 1; got {bin_steps!r}")
    if np.any(steps != np.floor(steps)) or np.any(steps < 0):
        raise ValueError("walking_steps must hold non-negative integer counts")
    decreasing = np.flatnonzero(np.diff(steps) < 0)
    if decreasing.size:
        at = int(decreasing[0]) + 1
        raise ValueError(
            f"walking_steps must be non-decreasing; got {steps[at]} after {steps[at - 1]} at index {at}"
        )
    n_bins = int(steps[-1]) // int(bin_steps)
    bin_index = steps.astype(np.int64) // int(bin_steps)
    keep = bin_index < n_bins
    sums = np.bincount(bin_index[keep], weights=values[keep], minlength=n_bins)
    counts = np.bincount(bin_index[keep], minlength=n_bins)
    means = np.full(n_bins, np.nan)
    np.divide(sums, counts, out=means, where=counts > 0)
    return means


# ==================================================================================================
# Timing and gait
# ==================================================================================================
def latency_percentiles(seconds: np.ndarray) -> dict[str, float]:
    """Summary of controller latencies in milliseconds.

    Percentiles use numpy's default linear interpolation between order statistics.

    Args:
        seconds: Latencies in seconds, shape ``(N,)``, ``N >= 1``, finite and non-negative.

    Returns:
        ``{"p50_ms": median, "p99_ms": 99th percentile, "mean_ms": mean, "n": N}`` with the first
        three in milliseconds and ``n`` the sample count (an int).

    Raises:
        ValueError: If the array is empty, not 1-D, or holds negative or non-finite values.
    """
    values = _as_finite_1d(seconds, "seconds")
    if np.any(values < 0.0):
        bad = int(np.flatnonzero(values < 0.0)[0])
        raise ValueError(f"seconds must be non-negative latencies; got {values[bad]} at index {bad}")
    millis = values * MS_PER_S
    return {
        "p50_ms": float(np.percentile(millis, MEDIAN_PERCENTILE)),
        "p99_ms": float(np.percentile(millis, TAIL_PERCENTILE)),
        "mean_ms": float(np.mean(millis)),
        "n": int(values.size),
    }


def symmetry_index(right: float, left: float) -> float:
    """Robinson symmetry index in percent: ``100 * (R - L) / (0.5 * (R + L))``.

    Zero is perfect symmetry; positive means the right side's value is larger.

    Args:
        right: Value for the right side (any unit, e.g. step length in m).
        left: Value for the left side, same unit.

    Returns:
        The symmetry index in percent.

    Raises:
        ValueError: If either value is not finite or their mean is zero.
    """
    r = float(right)
    l_value = float(left)
    if not (math.isfinite(r) and math.isfinite(l_value)):
        raise ValueError(f"right and left must be finite; got right={right!r}, left={left!r}")
    mean = 0.5 * (r + l_value)
    if mean == 0.0:
        raise ValueError(f"symmetry index is undefined when right + left == 0; got right={r}, left={l_value}")
    return PERCENT * (r - l_value) / mean
