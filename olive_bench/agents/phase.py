"""Gait-phase estimation from the hip encoders alone (observation indices 12-13, the flexion angles).

:class:`HipPhaseEstimator` is an event-based estimator with linear interpolation between events. For
each leg it watches the hip flexion angle cross the middle of its range over the last stride (a
sliding window of ``WINDOW_FRACTION`` stride periods, so the thresholds follow stairs and slopes) going into
flexion (late stance, just before toe-off). That **upward mid-range crossing** is the phase event:

* it is confirmed by a Schmitt trigger (the angle must first go ``HYSTERESIS_FRACTION`` of the range
  below the middle, then as far above it), and its time is the moment of the crossing itself,
  interpolated between the two control steps around it, so the hysteresis adds no delay;
* a refractory time of ``REFRACTORY_FRACTION`` of the stride period rejects a second crossing within
  one stride (the hip wiggles during stair descent);
* the stride period is the time between two events, smoothed over strides;
* the other leg's event re-anchors the estimate half-way through the stride, at the phase offset
  measured between the two legs (self-calibrated, starts at 0.5), so asymmetric gait is handled;
* between anchors the phase advances at 1 / period and stops just short of the next expected
  anchor until that anchor comes (a slower stride never runs the estimate through the next event).

Why this event: measured per stride on zero-torque walking of P1 and P4 with the ground truth
``info["gait_phase"]`` (a one-off development analysis, not a committed script), the upward mid-range
crossing comes at 0.648 (flat), 0.674 (cobbles), 0.659 / 0.637 (slope up / down) and 0.707 / 0.635
(stairs up / down), std within a terrain 0.005-0.04; the downward crossing (0.15-0.25, and erratic
on stair descent), the peak flexion (0.73-0.92) and the peak extension (0.23-0.45) move much more
with the terrain. ``UP_EVENT_PHASE`` is tuned on flat walking so that the estimate's mean error there
is near zero; ``python benchmarks/measure_modes.py`` prints the resulting phase RMSE per terrain.
The hip velocity is not used: it is far noisier than the angle around heel strike
(std up to 100 deg/s within 5 % of the cycle).
"""

from __future__ import annotations

import math

import numpy as np

HIP_ANGLE_SLICE = slice(12, 14)
"""Observation indices of the left and right hip flexion angles (rad)."""
UP_EVENT_PHASE = 0.66
"""Gait phase (fraction of the cycle, 0 = heel strike) of the upward mid-range hip-angle crossing."""
HYSTERESIS_FRACTION = 0.10
"""Fraction of the stride's hip range on either side of the middle that arms and confirms a crossing."""
REFRACTORY_FRACTION = 0.5
"""A crossing sooner than this fraction of the stride period after the last event is ignored."""
DEFAULT_STRIDE_S = 1.0
"""Stride period assumed before two events were seen (s); DOMAIN.md section 1: 0.99 s."""
MIN_STRIDE_S = 0.5
"""Shortest stride period accepted (s)."""
MAX_STRIDE_S = 2.5
"""Longest stride period accepted (s); a longer gap (a pause) keeps the previous estimate."""
PERIOD_SMOOTHING = 0.5
"""Weight of a new stride-period measurement in the running estimate (1 = no smoothing)."""
PERIOD_STEP = 0.25
"""A stride-period measurement is clipped to within this fraction of the current estimate."""
OFFSET_SMOOTHING = 0.2
"""Weight of a new left-right offset measurement in its running estimate."""
MAX_ADVANCE = 0.97
"""Largest phase advance from an anchor before the next anchor must come (fraction of the cycle)."""
WINDOW_FRACTION = 1.1
"""The middle and the range of the hip angle come from a sliding window this many stride periods long."""
WINDOW_CAPACITY = 300
"""Longest sliding window (control steps; 3 s at 10 ms)."""
MIN_RANGE_RAD = math.radians(8.0)
"""Smallest hip range the thresholds are built on (rad): standing still produces no events."""


class HipPhaseEstimator:
    """Per-leg gait phase on [0, 1) (0 = that leg's heel strike) from the hip flexion angles.

    Args:
        dt_s: time between two updates (s), the control period.
        event_phase: phase of the upward mid-range crossing (fraction of the cycle).
        use_other_leg: re-anchor each leg at the other leg's event too (two anchors per stride).

    Call :meth:`reset` at the start of a session and :meth:`update` once per control step with the full
    observation (30,). :attr:`phase` (2,) holds the latest estimate, :attr:`valid` (2,) whether a leg
    has shown its first event (before that its phase is 0 and meaningless), :attr:`period_s` the
    stride period estimates (s) and :attr:`stride_range` the last stride's hip range per leg (rad).
    """

    def __init__(self, dt_s: float = 0.01, event_phase: float = UP_EVENT_PHASE,
                 use_other_leg: bool = True) -> None:
        if not (math.isfinite(dt_s) and 0.0 < dt_s <= 0.1):
            raise ValueError(f"dt_s must be a control period on (0, 0.1] s; got {dt_s!r}")
        if not 0.0 <= event_phase < 1.0:
            raise ValueError(f"event_phase must be a fraction of the gait cycle on [0, 1); got {event_phase!r}")
        self.dt_s = float(dt_s)
        self.event_phase = float(event_phase)
        self.use_other_leg = bool(use_other_leg)
        self.reset()

    def reset(self) -> None:
        """Forget every event: no valid phase until each leg shows its first crossing."""
        self.time_s = 0.0
        self.phase = np.zeros(2)
        self.valid = np.zeros(2, dtype=bool)
        self.period_s = [DEFAULT_STRIDE_S, DEFAULT_STRIDE_S]
        self.offset = [0.5, 0.5]  # phase of leg s at the other leg's event
        self.stride_range = [0.0, 0.0]
        self.stride_max = [0.0, 0.0]
        self.events = [0, 0]  # events seen per leg
        self._prev_q: list[float | None] = [None, None]
        self._armed = [False, False]
        self._cross_t: list[float | None] = [None, None]
        self._event_t: list[float | None] = [None, None]
        self._anchor: list[tuple[float, float] | None] = [None, None]  # (phase, time)
        self._hi = [-math.inf, -math.inf]
        self._lo = [math.inf, math.inf]
        self._buffer = np.zeros((2, WINDOW_CAPACITY))  # recent hip angles per leg (rad), a ring
        self._count = [0, 0]

    def update(self, observation: np.ndarray) -> np.ndarray:
        """Take one observation (30,) and return the phase estimate (2,), fractions of the cycle."""
        self.time_s += self.dt_s
        q = np.asarray(observation, dtype=np.float64)[HIP_ANGLE_SLICE]
        fired = [self._detect(side, float(q[side])) for side in (0, 1)]
        for side in (0, 1):
            if fired[side] is not None:
                self._own_event(side, fired[side])
        for side in (0, 1):
            if fired[1 - side] is not None and self.use_other_leg:
                self._other_event(side, fired[1 - side])
            self._interpolate(side)
        return self.phase

    # ------------------------------------------------------------------ internals
    def _detect(self, side: int, q: float) -> float | None:
        """Track the leg's range; return the time of a confirmed upward mid-range crossing, else None."""
        t = self.time_s
        prev = self._prev_q[side]
        self._prev_q[side] = q
        count = self._count[side]
        self._buffer[side, count % WINDOW_CAPACITY] = q
        self._count[side] = count = count + 1
        n = min(count, WINDOW_CAPACITY, max(2, round(WINDOW_FRACTION * self.period_s[side] / self.dt_s)))
        window = self._buffer[side, (count - 1 - np.arange(n)) % WINDOW_CAPACITY]
        hi, lo = float(window.max()), float(window.min())
        mid = 0.5 * (hi + lo)
        band = HYSTERESIS_FRACTION * max(hi - lo, MIN_RANGE_RAD)
        self._hi[side], self._lo[side] = max(self._hi[side], q), min(self._lo[side], q)
        if prev is not None and prev <= mid < q:
            self._cross_t[side] = t - self.dt_s * (q - mid) / (q - prev)
        if q < mid - band:
            self._armed[side] = True
            return None
        if not (self._armed[side] and q > mid + band):
            return None
        t_cross = self._cross_t[side] if self._cross_t[side] is not None else t
        last = self._event_t[side]
        if last is not None and t_cross - last < REFRACTORY_FRACTION * self.period_s[side]:
            return None
        self._armed[side] = False
        return t_cross

    def _own_event(self, side: int, t_event: float) -> None:
        last = self._event_t[side]
        if last is not None:
            interval = t_event - last
            if MIN_STRIDE_S <= interval <= MAX_STRIDE_S:  # a missed event must not double the period
                period = self.period_s[side]
                measured = min(max(interval, (1.0 - PERIOD_STEP) * period), (1.0 + PERIOD_STEP) * period)
                self.period_s[side] += PERIOD_SMOOTHING * (measured - period)
        hi, lo = self._hi[side], self._lo[side]
        if hi > lo:  # extremes of the stride just completed
            self.stride_range[side] = hi - lo
            self.stride_max[side] = hi
        self._hi[side], self._lo[side] = -math.inf, math.inf
        self._event_t[side] = t_event
        self._anchor[side] = (self.event_phase, t_event)
        self.valid[side] = True
        self.events[side] += 1

    def _other_event(self, side: int, t_other: float) -> None:
        own = self._event_t[side]
        if own is None:
            return
        frac = ((t_other - own) / self.period_s[side]) % 1.0  # own events may have been missed
        if 0.2 < frac < 0.8:  # the other leg's event falls inside this leg's stride: learn the offset
            self.offset[side] += OFFSET_SMOOTHING * (frac - self.offset[side])
            self._anchor[side] = ((self.event_phase + self.offset[side]) % 1.0, t_other)

    def _interpolate(self, side: int) -> None:
        anchor = self._anchor[side]
        if anchor is None:
            return
        start, t_anchor = anchor
        advance = (self.time_s - t_anchor) / self.period_s[side]
        if start != self.event_phase:  # an other-leg anchor: stop short of the own event
            limit = (self.event_phase - start) % 1.0 * MAX_ADVANCE
        elif self.use_other_leg:  # an own anchor: the other leg's event is due at the offset; allow half
            limit = self.offset[side] + 0.5 * (1.0 - self.offset[side])  # the rest of the stride beyond it
        else:
            limit = MAX_ADVANCE
        self.phase[side] = (start + min(advance, limit)) % 1.0


def phase_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Signed circular difference estimate - truth on [-0.5, 0.5) (fractions of the cycle), any shape."""
    return np.mod(np.asarray(estimate) - np.asarray(truth) + 0.5, 1.0) - 0.5
