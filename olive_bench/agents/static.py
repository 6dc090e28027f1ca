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
    ``MUJOCO_GL=egl python benchmarks/tune_static.py`` (535 s wall, 2026-12-12)::

        unassisted gross metabolic rate (W/kg), mean after 10 s: P1/flat 3.483, P1/course 4.711, P2/flat
        3.605, P2/course 4.799, P3/flat 3.174, P3/course 5.214, P4/flat 3.154, P4/course 4.449, P5/flat
        3.560, P5/course 5.353, P6/flat 3.781, P6/course 6.199
        candidate                  P1/f   P2/f   P3/f   P4/f   P5/f   P6/f   P1/c   P2/c   P3/c   P4/c   P5/c   P6/c   flat course   mean falls
        flex 45-60-90 @0.6         3.40   1.22   2.93   1.78   1.72   1.01   1.75   4.88   0.16   0.76  -0.90   1.12   2.01   1.30   1.65     0
        ext 90-10-40 @0.6          3.07  -1.56   2.80   1.06   1.54   0.21   2.62   0.05   0.72   2.57   0.36  -3.54   1.19   0.46   0.82     0
        flex+ext @0.4              4.59  -0.40   4.17   1.62   3.41   3.24   1.72  -3.42   1.68   4.63   0.43  -5.00   2.77   0.01   1.39     0
        flex+ext @0.6              6.55   2.66   5.06   2.81   4.85   1.70   2.62   4.16   2.66   2.39   0.33  -1.24   3.94   1.82   2.88     0
        flex+ext @0.8              8.36   0.80   7.49   4.08   6.07   2.87   3.29   5.36   2.33  -4.10   2.16  -1.15   4.95   1.31   3.13     0
        flex 50-65-85+ext @0.6     5.94  -0.28   6.27   3.12   4.31   1.39   3.97  -2.78   2.46  -0.66   0.86  -0.89   3.46   0.49   1.97     0
        reduction (%) of the gross metabolic rate against Unassisted; best mean: flex+ext @0.8 (+3.13 %); wall time 535 s

    Single runs move by about +/-2 % without real assistance (validate_sim's noise reference): the
    best two candidates (flex+ext at 0.6 and 0.8) are within that noise of each other.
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
