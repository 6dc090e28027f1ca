"""The fixed-profile baseline: one gait-phase assistance profile for every user and terrain."""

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
from olive_bench.agents.profiles import PulsePair

DEFAULT_PARAMS: dict[str, float] = {
    "flexion_onset": 0.45, "flexion_peak": 0.60, "flexion_end": 0.90, "flexion_torque": 0.8,
    "extension_onset": 0.90, "extension_peak": 0.10, "extension_end": 0.40, "extension_torque": 0.8,
}
"""Defaults of :class:`Static` (times: fractions of the gait cycle; torques: fractions of the limit)."""


class Static(ParametricAgent):
    """One fixed assistance profile, driven by the hip-encoder phase estimate, the same for everyone.

    Each leg gets, at its own estimated gait phase (0 = heel strike, ``HipPhaseEstimator``), the sum of
    a flexion pulse (positive torque around push-off and early swing) and an extension pulse (negative
    torque in late swing and early stance), each a four-parameter profile (DOMAIN.md section 2). The
    action is the torque as a fraction of the device limit (15 Nm), clipped to [-1, 1]; it is zero for
    a leg until its first phase event (about half a stride after the reset).

    Args:
        flexion_onset, flexion_peak, flexion_end: flexion-pulse times, fractions of the gait cycle on
            [0, 1), ordered around the cycle (may wrap through heel strike).
        flexion_torque: flexion-pulse peak, fraction of the torque limit on [0, 1] (0 disables it).
        extension_onset, extension_peak, extension_end, extension_torque: the same for the extension
            pulse (applied with a negative sign).

    How the defaults were chosen: ``benchmarks/tune_static.py`` sweeps six candidates built from the
    best families of the personalisation sweep of ``benchmarks/validate_sim.py`` (flexion 45-60-90 %,
    extension 90-10-40 %) on the training users P1-P6, flat (40 s) and course (70 s), seed 0,
    reduction (%) of the mean gross metabolic rate after 10 s against Unassisted; the defaults are the
    candidate with the largest mean reduction: both pulses at 0.8 of the limit (12 Nm). Measured with
    ``MUJOCO_GL=egl python benchmarks/tune_static.py`` (329 s wall, 2026-12-12, on the simulator with
    step-length variability)::

        unassisted gross metabolic rate (W/kg), mean after 10 s: P1/flat 3.458, P1/course 4.844, P2/flat
        3.693, P2/course 4.496, P3/flat 3.144, P3/course 5.214, P4/flat 3.167, P4/course 4.418, P5/flat
        3.564, P5/course 5.262, P6/flat 3.829, P6/course 6.097
        candidate                  P1/f   P2/f   P3/f   P4/f   P5/f   P6/f   P1/c   P2/c   P3/c   P4/c   P5/c   P6/c   flat course   mean falls
        flex 45-60-90 @0.6         2.94  -1.13   3.18   2.37   2.73   1.57   1.21   0.98   2.23   1.24   1.64   0.58   1.94   1.31   1.63     0
        ext 90-10-40 @0.6          1.76   0.39   2.13   0.70   2.89   1.93   1.70   0.10   2.83  -9.83   1.38   1.66   1.63  -0.36   0.64     0
        flex+ext @0.4              3.48   1.81   4.41   1.69   3.11   2.72   2.00   5.08   3.21   1.24   1.81   1.77   2.87   2.52   2.69     0
        flex+ext @0.6              5.75   3.30   5.51   3.16   5.58   4.80   3.52 -14.00   3.88   1.95   4.11   2.17   4.68   0.27   2.48     0
        flex+ext @0.8              6.97   1.29   7.78   4.07   6.95   4.88   3.95  -7.27   4.97   2.80   4.62  -3.47   5.32   0.93   3.13     0
        flex 50-65-85+ext @0.6     4.60   1.85   5.29   2.57   5.22   4.44   3.43   1.15   3.09  -9.15   2.51  -3.15   4.00  -0.35   1.82     0
        reduction (%) of the gross metabolic rate against Unassisted; best mean: flex+ext @0.8 (+3.13 %); wall time 329 s

    The earlier run on the simulator without step-length variability also chose flex+ext @0.8 (+3.13 %,
    runner-up flex+ext @0.6 at +2.88 %). Single runs move by a few percent without real assistance, and by
    much more on the course when the walker stumbles at a stair-top or slope-top landing (the -7 to -14 %
    cells): the best three candidates (flex+ext at 0.4, 0.6 and 0.8) are within that noise of each other.
    """

    name = "static"
    version = "2"

    def __init__(self, **params: Any) -> None:
        super().__init__(**merge_params(DEFAULT_PARAMS, params))
        self._build()
        self.estimator = HipPhaseEstimator()

    def _build(self) -> None:
        p = self.params
        self.profile = PulsePair(
            (p["flexion_onset"], p["flexion_peak"], p["flexion_end"], p["flexion_torque"]),
            (p["extension_onset"], p["extension_peak"], p["extension_end"], p["extension_torque"]),
            what="Static")

    def reset(self, seed: int, context: AgentContext) -> None:
        super().reset(seed, context)
        self.estimator = HipPhaseEstimator(dt_s=context.control_period_s)

    def act(self, observation: np.ndarray) -> np.ndarray:
        phase = self.estimator.update(check_observation(observation))
        out = np.zeros(ACTION_SIZE, dtype=np.float32)
        for side in (0, 1):
            if self.estimator.valid[side]:
                out[side] = self.profile(float(phase[side]))
        return np.clip(out, -1.0, 1.0)

    def load(self, path: Any) -> None:
        super().load(path)
        self._build()
