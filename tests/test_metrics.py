"""Tests for olive_bench.harness.metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from olive_bench.harness import metrics

FS_HZ = 100.0
SPARC_REFERENCE = -1.41403
LDLJ_REFERENCE = -5.81636
RIPPLE_HZ = 8.0
RIPPLE_AMPLITUDE = 0.2


def _gaussian_speed() -> np.ndarray:
    """Reference smooth speed profile exp(-5 t^2), 100 Hz, t in [-1, 1), shape (200,)."""
    t = np.arange(-1, 1, 0.01)
    return np.exp(-5 * t**2)


def _jerky_speed() -> np.ndarray:
    """The Gaussian profile with a multiplicative 8 Hz ripple (stays positive), shape (200,)."""
    t = np.arange(-1, 1, 0.01)
    return _gaussian_speed() * (1.0 + RIPPLE_AMPLITUDE * np.sin(2 * np.pi * RIPPLE_HZ * t))


# --- SPARC -----------------------------------------------------------------------------------------
def test_sparc_reference_value() -> None:
    assert metrics.sparc(_gaussian_speed(), FS_HZ) == pytest.approx(SPARC_REFERENCE, abs=1e-4)


def test_sparc_is_amplitude_invariant() -> None:
    speed = _gaussian_speed()
    assert metrics.sparc(3.7 * speed, FS_HZ) == pytest.approx(metrics.sparc(speed, FS_HZ), abs=1e-12)


def test_sparc_jerky_profile_is_lower() -> None:
    smooth = metrics.sparc(_gaussian_speed(), FS_HZ)
    jerky = metrics.sparc(_jerky_speed(), FS_HZ)
    assert jerky < smooth - 0.1


def test_sparc_rejects_negative_speed() -> None:
    speed = _gaussian_speed()
    speed[5] = -0.1
    with pytest.raises(ValueError, match=r"non-negative.*-0\.1.*index 5"):
        metrics.sparc(speed, FS_HZ)


def test_sparc_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"1-D array.*\(2, 100\)"):
        metrics.sparc(np.ones((2, 100)), FS_HZ)
    with pytest.raises(ValueError, match=r"fs must be a finite number > 0; got 0"):
        metrics.sparc(_gaussian_speed(), 0.0)
    with pytest.raises(ValueError, match=r"amp_th must be in \(0, 1\]; got 1.5"):
        metrics.sparc(_gaussian_speed(), FS_HZ, amp_th=1.5)
    with pytest.raises(ValueError, match=r"padlevel must be an integer >= 0; got -1"):
        metrics.sparc(_gaussian_speed(), FS_HZ, padlevel=-1)


def test_sparc_rejects_cutoff_with_only_dc() -> None:
    with pytest.raises(ValueError, match=r"only the DC bin"):
        metrics.sparc(_gaussian_speed(), FS_HZ, fc=0.001)


# --- LDLJ ------------------------------------------------------------------------------------------
def test_ldlj_reference_value() -> None:
    assert metrics.log_dimensionless_jerk(_gaussian_speed(), FS_HZ) == pytest.approx(
        LDLJ_REFERENCE, abs=1e-3
    )


def test_ldlj_hand_computed_discretisation() -> None:
    # v = [0, 1, 3, 2, 0] m/s at 2 Hz: second difference [1, -3, -1] * fs^2 = [4, -12, -4] m/s^3;
    # rectangle integral (16 + 144 + 16) / 2 = 88; D = 5 / 2 s; v_peak = 3 -> 2.5^3 / 9 * 88 = 1375 / 9.
    # (A trapezoid would give 80, a duration of (T - 1) / fs = 2 s another value.)
    speed = np.array([0.0, 1.0, 3.0, 2.0, 0.0])
    assert metrics.log_dimensionless_jerk(speed, 2.0) == pytest.approx(-math.log(1375.0 / 9.0), rel=1e-12)


def test_ldlj_is_amplitude_invariant() -> None:
    speed = _gaussian_speed()
    assert metrics.log_dimensionless_jerk(0.25 * speed, FS_HZ) == pytest.approx(
        metrics.log_dimensionless_jerk(speed, FS_HZ), abs=1e-9
    )


def test_ldlj_jerky_profile_is_lower() -> None:
    smooth = metrics.log_dimensionless_jerk(_gaussian_speed(), FS_HZ)
    jerky = metrics.log_dimensionless_jerk(_jerky_speed(), FS_HZ)
    assert jerky < smooth - 1.0


def test_ldlj_constant_speed_is_infinitely_smooth() -> None:
    assert metrics.log_dimensionless_jerk(np.full(50, 1.2), FS_HZ) == math.inf


def test_ldlj_rejects_short_or_zero_profiles() -> None:
    with pytest.raises(ValueError, match=r"at least 3 samples; got 2"):
        metrics.log_dimensionless_jerk(np.array([1.0, 2.0]), FS_HZ)
    with pytest.raises(ValueError, match=r"positive peak"):
        metrics.log_dimensionless_jerk(np.zeros(10), FS_HZ)


# --- Effort ----------------------------------------------------------------------------------------
def test_effort_reduction_known_values() -> None:
    assert metrics.effort_reduction(80.0, 100.0) == pytest.approx(20.0)
    assert metrics.effort_reduction(110.0, 100.0) == pytest.approx(-10.0)
    assert isinstance(metrics.effort_reduction(80.0, 100.0), float)
    result = metrics.effort_reduction(np.array([300.0, 450.0]), np.array([400.0, 500.0]))
    np.testing.assert_allclose(result, [25.0, 10.0])


@pytest.mark.parametrize("reference", [0.0, -5.0])
def test_effort_reduction_rejects_non_positive_reference(reference: float) -> None:
    with pytest.raises(ValueError, match=rf"cost_reference must be finite and > 0; got {reference}"):
        metrics.effort_reduction(10.0, reference)


def test_effort_reduction_names_bad_array_value() -> None:
    with pytest.raises(ValueError, match=r"got -3\.0"):
        metrics.effort_reduction(np.array([1.0, 1.0, 1.0]), np.array([2.0, -3.0, 4.0]))


# --- Centre of mass --------------------------------------------------------------------------------
def test_com_variance_removes_forward_progression() -> None:
    t = np.linspace(0.0, 10.0, 501)
    com = np.column_stack([1.3 * t + 0.2, 0.05 * np.sin(t), np.full_like(t, 0.95)])
    assert metrics.com_variance(com) == pytest.approx(0.0, abs=1e-20)


def test_com_variance_known_value() -> None:
    # z alternates 0.9 / 1.1 -> variance 0.01 m^2. x is a line plus a palindromic, zero-mean wiggle of
    # amplitude a (orthogonal to the centred sample index, so the fit leaves it intact): variance a^2.
    # The lateral column is large but must be ignored. Expected 0.01 + 0.0001 = 0.0101 m^2.
    a = 0.01
    wiggle = a * np.array([1, -1, -1, 1, 1, -1, -1, 1], dtype=float)
    index = np.arange(wiggle.size)
    x = 0.5 + 0.02 * index + wiggle
    y = 3.0 * np.sin(index)
    z = np.where(index % 2 == 0, 0.9, 1.1)
    assert metrics.com_variance(np.column_stack([x, y, z])) == pytest.approx(0.0101, rel=1e-9)


def test_com_variance_rejects_bad_shape() -> None:
    with pytest.raises(ValueError, match=r"\(T, 3\).*got shape \(10, 2\)"):
        metrics.com_variance(np.zeros((10, 2)))


# --- Margin of stability ---------------------------------------------------------------------------
def test_margin_of_stability_hand_computed() -> None:
    # g = 10, l = 0.1 -> w0 = 10 1/s; XcoM = x + v / 10.
    mos = metrics.margin_of_stability(
        com_x=np.array([0.0, 0.1]),
        com_vx=np.array([1.0, 0.5]),
        bos_front_x=np.array([0.3, 0.2]),
        leg_length_m=0.1,
        g=10.0,
    )
    np.testing.assert_allclose(mos, [0.2, 0.05], atol=1e-12)


def test_margin_of_stability_default_gravity() -> None:
    # l = 9.81 / 4 -> w0 = 2 1/s with g = 9.81; XcoM = 0 + 1 / 2 = 0.5 m.
    mos = metrics.margin_of_stability(np.array([0.0]), np.array([1.0]), np.array([0.6]), 9.81 / 4)
    np.testing.assert_allclose(mos, [0.1], atol=1e-12)


def test_margin_of_stability_rejects_mismatch_and_bad_length() -> None:
    with pytest.raises(ValueError, match=r"com_vx must have the same shape as com_x \(2,\); got \(3,\)"):
        metrics.margin_of_stability(np.zeros(2), np.zeros(3), np.zeros(2), 1.0)
    with pytest.raises(ValueError, match=r"leg_length_m must be a finite number > 0; got 0"):
        metrics.margin_of_stability(np.zeros(2), np.zeros(2), np.zeros(2), 0.0)


# --- Convergence -----------------------------------------------------------------------------------
def test_convergence_step_exponential_decay() -> None:
    # e_b = 1 + 2 exp(-b / 5); final level ~ 1; within 5 % once 2 exp(-b / 5) <= 0.05,
    # i.e. b >= 5 ln 40 = 18.44 -> bin 19 (bin 18: 0.0546 > 0.05, bin 19: 0.0447 <= 0.05).
    bins = np.arange(100)
    curve = 1.0 + 2.0 * np.exp(-bins / 5.0)
    assert metrics.convergence_step(curve) == (19, False)


def test_convergence_step_counts_last_entry_into_band() -> None:
    # Final level 1.0 (B = 10 -> last bin only); bin 1 is inside the band, bin 2 leaves it again.
    curve = np.array([2.0, 1.0, 1.5, 1.02, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert metrics.convergence_step(curve) == (3, False)
    # A 60 % band also holds bin 2 (|1.5 - 1| = 0.5) but not bin 0 (|2 - 1| = 1).
    assert metrics.convergence_step(curve, tolerance=0.6) == (1, False)


def test_convergence_step_final_level_averages_last_tenth() -> None:
    # B = 20 -> final level = mean of the last 2 bins = (1.05 + 1.15) / 2 = 1.1, band +-0.055, so
    # bins 10..19 are all settled. Using only the last bin (1.15) would leave bin 18 outside.
    curve = np.array([2.0] * 10 + [1.1] * 8 + [1.05, 1.15])
    assert metrics.convergence_step(curve) == (10, False)


def test_convergence_step_never_settles_is_censored() -> None:
    oscillating = np.tile([1.0, 2.0], 10)
    assert metrics.convergence_step(oscillating) == (None, True)


def test_convergence_step_settling_only_at_last_bin_is_censored() -> None:
    decreasing = np.linspace(10.0, 1.0, 10)
    assert metrics.convergence_step(decreasing) == (None, True)


def test_convergence_step_rejects_zero_final_level() -> None:
    with pytest.raises(ValueError, match=r"final level of 0"):
        metrics.convergence_step(np.array([1.0, 0.0]))


# --- Learning curve --------------------------------------------------------------------------------
def test_learning_curve_hand_made_example() -> None:
    walking_steps = np.array([0, 0, 1, 1, 2, 3, 3, 4, 5, 6, 7])
    effort = np.array([10.0, 20.0, 30.0, 40.0, 5.0, 7.0, 9.0, 100.0, 200.0, 300.0, 999.0])
    # bin_steps = 2 -> max_steps 7 // 2 = 3 bins: counts {0, 1} | {2, 3} | {4, 5}; count 6 and 7
    # fall in the partial fourth bin and are dropped.
    curve = metrics.learning_curve(walking_steps, effort, bin_steps=2)
    np.testing.assert_allclose(curve, [25.0, 7.0, 150.0])


def test_learning_curve_drops_partial_bin_and_marks_empty_bins() -> None:
    walking_steps = np.array([0, 1, 5, 6])
    effort = np.array([1.0, 3.0, 5.0, 7.0])
    curve = metrics.learning_curve(walking_steps, effort, bin_steps=2)
    assert curve.shape == (3,)
    np.testing.assert_allclose(curve[[0, 2]], [2.0, 5.0])
    assert np.isnan(curve[1])


def test_learning_curve_rejects_decreasing_steps() -> None:
    with pytest.raises(ValueError, match=r"non-decreasing; got 2.0 after 3.0 at index 2"):
        metrics.learning_curve(np.array([1, 3, 2]), np.ones(3), bin_steps=1)


# --- Latency ---------------------------------------------------------------------------------------
def test_latency_percentiles_known_values() -> None:
    seconds = np.arange(1, 101) / 1000.0  # 1 .. 100 ms
    summary = metrics.latency_percentiles(seconds)
    assert summary["p50_ms"] == pytest.approx(50.5)
    assert summary["p99_ms"] == pytest.approx(99.01)
    assert summary["mean_ms"] == pytest.approx(50.5)
    assert summary["n"] == 100
    assert set(summary) == {"p50_ms", "p99_ms", "mean_ms", "n"}


def test_latency_percentiles_rejects_empty() -> None:
    with pytest.raises(ValueError, match=r"at least 1 samples; got 0"):
        metrics.latency_percentiles(np.array([]))


# --- Symmetry --------------------------------------------------------------------------------------
def test_symmetry_index_known_value() -> None:
    # 100 * (0.66 - 0.54) / 0.6 = 20 %.
    assert metrics.symmetry_index(0.66, 0.54) == pytest.approx(20.0)
    assert metrics.symmetry_index(0.54, 0.66) == pytest.approx(-20.0)
    assert metrics.symmetry_index(1.0, 1.0) == 0.0


def test_symmetry_index_rejects_zero_mean() -> None:
    with pytest.raises(ValueError, match=r"undefined when right \+ left == 0"):
        metrics.symmetry_index(1.0, -1.0)
