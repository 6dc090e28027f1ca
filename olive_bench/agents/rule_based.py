"""The rule-based baseline: a finite-state machine over locomotion modes, one profile per mode.

Modes are the simulator's intents (``olive_bench.sim.terrain.INTENTS``): walk, climb (stairs), slope,
uneven (cobblestones). Once per stride (at each left-leg phase event of ``HipPhaseEstimator``) the
agent classifies the stride just finished from the observation alone:

1. **climb** if the mean over both legs of the stride's peak hip flexion exceeds
   ``climb_hip_max_deg`` (stair ascent lifts the thigh far more than level walking), or if it exceeds
   ``climb_down_hip_max_deg`` while the stride's smallest hip angle stays above ``climb_hip_min_deg``
   (on stairs, both ways, the hip never extends; uphill ramps reach about 0 deg, level ground -7 deg;
   downhill ramps stay flexed too but flex less in swing);
2. else **slope** if that peak exceeds ``slope_hip_max_deg`` (uphill ramps need more flexion than
   level ground) or the stride's hip range is below ``slope_hip_range_deg`` (downhill ramps shorten
   the hip excursion);
3. else **uneven** if the mean actuator-strut vibration RMS (observation 24-25) over the stride
   exceeds ``uneven_vibration_n`` (cobblestones shake the strut);
4. else **walk**.

Hysteresis: a new mode must be the classification of ``confirm_strides`` consecutive strides before
the agent switches to it. The thresholds sit between the per-terrain means of these features measured
on zero-torque walking of P1 and P4 with the ground truth ``info["intent"]``
(``python benchmarks/measure_modes.py`` prints the features per terrain and the detection accuracy;
on 9d11c22): peak hip flexion flat 42.9 +/- 9.3 deg, cobbles 44.6 +/- 1.2, slope up 57.4 +/- 5.0, slope
down 35.8 +/- 3.8, stairs up 72.5 +/- 13.9, stairs down 49.9 +/- 3.4; smallest hip angle per stride flat
-7.1 +/- 5.1 deg, slope up -3.3 +/- 1.4, slope down 4.9 +/- 4.0, stairs up 10.3 +/- 7.0, stairs down
9.6 +/- 3.1; hip range flat 50.0 +/- 7.8 deg, slope down 31.0 +/- 7.5; strut vibration flat 35.5 +/- 10.5
N, cobbles 82.4 +/- 15.8, other terrains 22-46. Version 2 (2026-12-24) added ``climb_down_hip_max_deg``:
the second climb rule used ``slope_hip_max_deg`` (51 deg), which a stair descent's stride cleared while
its swing hip flexed to 65 deg, but not since the simulator's descent came down to people's 35-40 deg.

When the environment is made with ``context="oracle"`` (or an intent-estimator wrapper fills the
context slice, observation 26-29), a non-zero context one-hot sets the mode directly, without
hysteresis, and the detector is bypassed.

Each mode has one four-parameter profile (``<mode>_onset``, ``<mode>_peak``, ``<mode>_end`` as
fractions of the gait cycle, ``<mode>_torque`` a signed fraction of the torque limit, flexion
positive), applied to each leg at its own estimated phase. The walk profile is the flexion pulse of
Static v1 (45-60-90 % at 0.6 of the limit, ``benchmarks/tune_static.py``; Static v2 adds an
extension pulse, which one profile per mode cannot hold); the others are set from the literature and were
not tuned: stair ascent and uphill walking need more hip extension work in early stance (DOMAIN.md
sections 1-2, Montgomery and Grabowski: the hip's share of positive work rises uphill), so climb and
slope assist extension from late swing through mid-stance; on cobblestones the walk profile is kept at
a lower torque.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from olive_bench.agents.base import (
    ACTION_SIZE,
    AgentContext,
    ParametricAgent,
    check_observation,
    merge_params,
)
from olive_bench.agents.phase import HipPhaseEstimator
from olive_bench.agents.profiles import check_fraction, check_timing, profile_value

MODES = ("walk", "climb", "slope", "uneven")
"""Locomotion modes, in the order of the context one-hot (observation 26-29)."""
CONTEXT_SLICE = slice(26, 30)
VIBRATION_SLICE = slice(24, 26)
CONTEXT_ON = 0.5
"""A context element above this value selects its mode."""

DEFAULT_PARAMS: dict[str, float | int] = {
    "walk_onset": 0.45, "walk_peak": 0.60, "walk_end": 0.90, "walk_torque": 0.6,
    "climb_onset": 0.95, "climb_peak": 0.15, "climb_end": 0.45, "climb_torque": -0.6,
    "slope_onset": 0.90, "slope_peak": 0.10, "slope_end": 0.40, "slope_torque": -0.6,
    "uneven_onset": 0.45, "uneven_peak": 0.60, "uneven_end": 0.90, "uneven_torque": 0.4,
    "climb_hip_max_deg": 66.0,
    "climb_hip_min_deg": 5.0,
    "climb_down_hip_max_deg": 43.0,
    "slope_hip_max_deg": 51.0,
    "slope_hip_range_deg": 36.0,
    "uneven_vibration_n": 70.0,
    "confirm_strides": 2,
}
"""Defaults of :class:`RuleBased`: profile times (cycle fractions), torques (signed fractions of the
limit), detector thresholds (deg, N) and the hysteresis (strides)."""
THRESHOLD_RANGES: dict[str, tuple[float, float]] = {
    "climb_hip_max_deg": (0.0, 120.0), "climb_hip_min_deg": (-60.0, 120.0), "climb_down_hip_max_deg": (0.0, 120.0),
    "slope_hip_max_deg": (0.0, 120.0),
    "slope_hip_range_deg": (0.0, 120.0), "uneven_vibration_n": (0.0, 2000.0),
}
MAX_CONFIRM_STRIDES = 20


class RuleBased(ParametricAgent):
    """Terrain-detecting finite-state machine that switches between four per-mode assistance profiles.

    Keyword args are ``DEFAULT_PARAMS`` (see the module docstring for the rules). Attributes: ``mode``
    (current mode name, one of ``MODES``), ``features`` (the last stride's detector inputs: peak hip
    flexion and hip range in deg, strut vibration in N) and ``candidate`` (the last stride's
    classification).
    """

    name = "rule-based"
    version = "2"

    def __init__(self, **params: Any) -> None:
        super().__init__(**merge_params(DEFAULT_PARAMS, params))
        self._build()
        self._start(0.01)

    def _build(self) -> None:
        p = self.params
        self.profiles: dict[str, tuple[float, float, float, float]] = {}
        for mode in MODES:
            onset, peak, end = (p[f"{mode}_{k}"] for k in ("onset", "peak", "end"))
            check_timing(onset, peak, end, f"RuleBased {mode} profile")
            torque = check_fraction(f"RuleBased {mode}_torque", p[f"{mode}_torque"], -1.0, 1.0)
            self.profiles[mode] = (float(onset), float(peak), float(end), torque)
        for key, (low, high) in THRESHOLD_RANGES.items():
            check_fraction(f"RuleBased {key}", p[key], low, high)
        n = p["confirm_strides"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_CONFIRM_STRIDES:
            raise ValueError(f"RuleBased confirm_strides must be an integer on [1, {MAX_CONFIRM_STRIDES}]; "
                             f"got {n!r}")

    def _start(self, dt_s: float) -> None:
        self.estimator = HipPhaseEstimator(dt_s=dt_s)
        self.mode = "walk"
        self.candidate = "walk"
        self.features: dict[str, float] = {}
        self._streak = 0
        self._events_seen = 0
        self._vib_sum = 0.0
        self._vib_n = 0

    def reset(self, seed: int, context: AgentContext) -> None:
        super().reset(seed, context)
        self._start(context.control_period_s)

    def classify(self, hip_max_deg: float, hip_range_deg: float, vibration_n: float) -> str:
        """The mode of one stride from its features (deg, deg, N), by the rules of the module docstring."""
        p = self.params
        hip_min_deg = hip_max_deg - hip_range_deg
        if hip_max_deg > p["climb_hip_max_deg"] or (
                hip_max_deg > p["climb_down_hip_max_deg"] and hip_min_deg > p["climb_hip_min_deg"]):
            return "climb"
        if hip_max_deg > p["slope_hip_max_deg"] or hip_range_deg < p["slope_hip_range_deg"]:
            return "slope"
        if vibration_n > p["uneven_vibration_n"]:
            return "uneven"
        return "walk"

    def act(self, observation: np.ndarray) -> np.ndarray:
        obs = check_observation(observation)
        est = self.estimator
        before = est.events[0]
        phase = est.update(obs)
        self._vib_sum += float(np.mean(np.abs(obs[VIBRATION_SLICE])))
        self._vib_n += 1
        if est.events[0] != before:
            self._stride_done()
        context = obs[CONTEXT_SLICE]
        if context.max() > CONTEXT_ON:
            self.mode = MODES[int(np.argmax(context))]
        out = np.zeros(ACTION_SIZE, dtype=np.float32)
        profile = self.profiles[self.mode]
        for side in (0, 1):
            if est.valid[side]:
                out[side] = profile_value(float(phase[side]), *profile)
        return np.clip(out, -1.0, 1.0)

    def _stride_done(self) -> None:
        """Classify the stride that the left leg's event just closed and apply the hysteresis."""
        est = self.estimator
        self._events_seen += 1
        vibration = self._vib_sum / max(self._vib_n, 1)
        self._vib_sum, self._vib_n = 0.0, 0
        if self._events_seen < 2 or min(est.events) < 2:  # the first event closes no full stride
            return
        hip_max = float(np.degrees(np.mean(est.stride_max)))
        hip_range = float(np.degrees(np.mean(est.stride_range)))
        self.features = {"hip_max_deg": hip_max, "hip_range_deg": hip_range, "vibration_n": vibration}
        candidate = self.classify(hip_max, hip_range, vibration)
        self._streak = self._streak + 1 if candidate == self.candidate else 1
        self.candidate = candidate
        if candidate != self.mode and self._streak >= self.params["confirm_strides"]:
            self.mode = candidate

    def load(self, path: Any) -> None:
        super().load(path)
        self._build()
