"""The fixed-profile baseline: one gait-phase assistance profile for every user and terrain."""

from __future__ import annotations

from typing import Any

import numpy as np

from olive_bench.agents.base import ACTION_SIZE, AgentContext, ParametricAgent, check_observation
from olive_bench.agents.phase import HipPhaseEstimator
from olive_bench.agents.profiles import PulsePair

DEFAULT_PARAMS: dict[str, float] = {
    "flexion_onset": 0.45, "flexion_peak": 0.60, "flexion_end": 0.90, "flexion_torque": 0.6,
    "extension_onset": 0.90, "extension_peak": 0.10, "extension_end": 0.40, "extension_torque": 0.0,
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

    How the defaults were chosen: ``benchmarks/tune_static.py`` sweeps candidates built from the best
    families of the personalisation sweep of ``benchmarks/validate_sim.py`` (flexion 45-60-90 %,
    extension 90-10-40 %) on the training users P1-P6, flat (40 s) and course (70 s), seed 0,
    reduction (%) of the mean gross metabolic rate after 10 s against Unassisted; the defaults are the
    candidate with the largest mean reduction: the flexion pulse alone at 0.6 of the limit (9 Nm), the
    extension pulse disabled. Only three of the six candidates were run (the machine was shared; the
    first row comes from ``MUJOCO_GL=egl python benchmarks/tune_static.py``, stopped after that row,
    the other two from ``MUJOCO_GL=egl python benchmarks/tune_static.py --candidates 1,2``)::

        unassisted W/kg: P1/flat 3.483, P1/course 4.711, P2/flat 3.605, P2/course 4.799, P3/flat 3.174,
        P3/course 5.214, P4/flat 3.154, P4/course 4.533, P5/flat 3.560, P5/course 5.353, P6/flat 3.781,
        P6/course 6.199
        candidate            P1/f  P2/f  P3/f  P4/f  P5/f  P6/f  P1/c   P2/c  P3/c  P4/c  P5/c  P6/c  flat course mean falls
        flex 45-60-90 @0.6   3.40  1.22  2.93  1.78  1.72  1.01  1.75   4.88  0.16  6.72 -0.90  1.12  2.01  2.29  2.15  4
        ext 90-10-40 @0.6    3.07 -1.56  2.80  1.06  1.54  0.21  2.62 -10.53 0.72 -0.83  0.36 11.91  1.19  0.71  0.95  8
        flex+ext @0.4        4.59 -0.40  4.17  1.62  3.41  3.24  1.72  -3.42 1.68  0.47  0.43 -5.00  2.77 -0.69  1.04  1

    Single runs move by about +/-2 % without real assistance (validate_sim's noise reference), and the
    course runs include restarts after falls, so the ranking is weak evidence.
    """

    name = "static"
    version = "1"

    def __init__(self, **params: Any) -> None:
        unknown = set(params) - set(DEFAULT_PARAMS)
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}; valid: {', '.join(DEFAULT_PARAMS)}")
        super().__init__(**{**DEFAULT_PARAMS, **params})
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
