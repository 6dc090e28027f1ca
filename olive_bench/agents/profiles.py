"""Gait-phase assistance profiles: the four-parameter timing profile of DOMAIN.md section 2.

Times are fractions of the gait cycle on [0, 1) with 0 = the leg's heel strike; a profile may wrap
through heel strike (onset 0.9, peak 0.1, end 0.3 covers late swing and early stance).
"""

from __future__ import annotations

import numpy as np


def smoothstep(x: np.ndarray) -> np.ndarray:
    """The cubic 3x^2 - 2x^3 on [0, 1]: zero slope at both ends (Zhang et al. 2017's rise and fall)."""
    return x * x * (3.0 - 2.0 * x)


def timing_profile(phase: np.ndarray, onset: float, peak: float, end: float, peak_value: float) -> np.ndarray:
    """The four-parameter profile of DOMAIN.md section 2 at ``phase`` (fraction of the gait cycle).

    Zero outside [onset, end]; a cubic rise from onset to ``peak_value`` at ``peak`` and a cubic fall
    back to zero at ``end``, both with zero slope at their ends. Times are fractions of the cycle and
    may wrap through heel strike (onset 0.9, peak 0.1, end 0.3 covers late swing and early stance).
    The unit of the result is that of ``peak_value`` (its sign selects flexion or extension).

    Args:
        phase: gait phase, any shape, fractions of the cycle (taken modulo 1).
        onset, peak, end: times of the profile, fractions of the cycle; onset < peak < end going
            forward around the cycle from onset, spanning less than one cycle.
        peak_value: value at ``peak``.

    Returns:
        Array of the shape of ``phase`` (float64).

    Raises:
        ValueError: when the times are not ordered onset < peak < end around the cycle.
    """
    rise = (peak - onset) % 1.0
    total = (end - onset) % 1.0
    if not 0.0 < rise < total:
        raise ValueError(f"need onset < peak < end around the cycle; got {onset}, {peak}, {end}")
    d = np.mod(np.asarray(phase, dtype=float) - onset, 1.0)
    out = np.zeros_like(d)
    up = d < rise
    down = (d >= rise) & (d < total)
    out[up] = peak_value * smoothstep(d[up] / rise)
    out[down] = peak_value * (1.0 - smoothstep((d[down] - rise) / (total - rise)))
    return out


def profile_value(phase: float, onset: float, peak: float, end: float, peak_value: float) -> float:
    """:func:`timing_profile` at one phase (a Python float), without array overhead per control step."""
    rise = (peak - onset) % 1.0
    total = (end - onset) % 1.0
    if not 0.0 < rise < total:
        raise ValueError(f"need onset < peak < end around the cycle; got {onset}, {peak}, {end}")
    d = (phase - onset) % 1.0
    if d < rise:
        x = d / rise
        return peak_value * x * x * (3.0 - 2.0 * x)
    if d < total:
        x = (d - rise) / (total - rise)
        return peak_value * (1.0 - x * x * (3.0 - 2.0 * x))
    return 0.0


def check_timing(onset: float, peak: float, end: float, what: str = "profile") -> None:
    """Raise ``ValueError`` unless the three times lie on [0, 1) and are ordered around the cycle."""
    for key, v in (("onset", onset), ("peak", peak), ("end", end)):
        if not (isinstance(v, (int, float)) and 0.0 <= float(v) < 1.0):
            raise ValueError(f"{what}: {key} must be a fraction of the gait cycle on [0, 1); got {v!r}")
    rise = (peak - onset) % 1.0
    total = (end - onset) % 1.0
    if not 0.0 < rise < total:
        raise ValueError(f"{what}: need onset < peak < end going forward around the cycle (may wrap through "
                         f"heel strike); got onset {onset}, peak {peak}, end {end}")


def check_fraction(name: str, value: object, low: float = 0.0, high: float = 1.0) -> float:
    """``value`` as a float if it is a finite number on [low, high], else ``ValueError`` naming the range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= float(value) <= high:
        raise ValueError(f"{name} must be a number on [{low:g}, {high:g}]; got {value!r}")
    return float(value)


class PulsePair:
    """A flexion pulse plus an extension pulse, each a four-parameter profile, as one torque command.

    Args:
        flexion: (onset, peak, end, torque): times as fractions of the gait cycle, torque as a fraction
            of the device limit on [0, 1] (0 disables the pulse); the torque flexes the hip (positive).
        extension: the same for the extension pulse; its torque is applied with a negative sign.
        what: name used in error messages.
    """

    def __init__(self, flexion: tuple[float, float, float, float], extension: tuple[float, float, float, float],
                 what: str = "profile") -> None:
        self.pulses: list[tuple[float, float, float, float]] = []
        for label, sign, (onset, peak, end, torque) in (("flexion", 1.0, flexion), ("extension", -1.0, extension)):
            torque = check_fraction(f"{what}: {label}_torque", torque)
            check_timing(onset, peak, end, f"{what}: {label} pulse")
            self.pulses.append((float(onset), float(peak), float(end), sign * torque))

    def __call__(self, phase: float) -> float:
        """Torque (fraction of the limit, flexion positive) at ``phase`` (fraction of the cycle)."""
        return sum(profile_value(phase, *p) for p in self.pulses if p[3] != 0.0)


def periodic_harmonics(table: np.ndarray, harmonics: int) -> np.ndarray:
    """A periodic table's mean plus its first ``harmonics`` Fourier harmonics along the last axis.

    Gait curves are conventionally described by a few harmonics per stride; keeping them drops
    single-bin transients (a heel-strike spike in a phase-averaged torque) and keeps the pattern.

    Args:
        table: (..., n) values at n equally spaced phases of one cycle.
        harmonics: number of harmonics kept, 0 <= harmonics <= n // 2 (0 keeps only the mean).

    Returns:
        Array of the shape of ``table`` (float64), in its unit.

    Raises:
        ValueError: when ``harmonics`` is outside [0, n // 2].
    """
    values = np.asarray(table, dtype=float)
    n = values.shape[-1]
    if not 0 <= harmonics <= n // 2:
        raise ValueError(f"harmonics must be in [0, {n // 2}] for a table of {n} phases; got {harmonics}")
    spectrum = np.fft.rfft(values, axis=-1)
    spectrum[..., harmonics + 1:] = 0.0
    return np.fft.irfft(spectrum, n=n, axis=-1)
