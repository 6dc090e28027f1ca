"""The stair swing's clearance lift (``GaitPlanner._stair_swing_foot``) changes at bounded rates and is
gone by the landing, so that a stair swing's set-points do not jump from one control step to the next."""

import math

import numpy as np
import pytest

from olive_bench.sim import human
from olive_bench.sim.simulator import START_X_M, ExoSimulator
from olive_bench.sim.terrain import GAIT_MODES

_STAIR_MODES = {GAIT_MODES.index("stairs_up"), GAIT_MODES.index("stairs_down")}


def _stair_swing_second_differences(user: str, seconds: float = 30.0) -> list[float]:
    """|second difference| (deg) of the hip and knee set-points over three control steps of a leg in a stair
    swing, planner only (open loop, 100 Hz) from a reset on the stairs course."""
    planner = ExoSimulator(user, "stairs").planner
    planner.reset(START_X_M, np.random.default_rng(0))
    dt = 0.01
    targets = [planner.targets(k * dt, dt) for k in range(int(seconds / dt))]
    out = []
    for a, b, c in zip(targets, targets[1:], targets[2:]):
        for side in (0, 1):
            if any(g.stance[side] for g in (a, b, c)) or b.mode[side] not in _STAIR_MODES:
                continue
            out += [abs(math.degrees(c.q[side][j] - 2.0 * b.q[side][j] + a.q[side][j])) for j in (0, 1)]
    return out


@pytest.mark.parametrize("user", ["P1", "HeavyTall"])
def test_a_stair_swing_does_not_jump_between_control_steps(user):
    # measured on 94ae461: worst 11.0 deg (P1) and 8.9 deg (HeavyTall); with the lift applied in full at
    # once and stopped at 90 % of the swing (before 94ae461) 27.1 and 30.3 deg
    d2 = _stair_swing_second_differences(user)
    assert len(d2) > 2000  # the 30 s cover both flights
    assert max(d2) < 14.0


def test_without_the_bounds_the_same_swings_jump(monkeypatch):
    monkeypatch.setattr(human, "STAIR_LIFT_RISE_M_PER_STEP", 10.0)
    monkeypatch.setattr(human, "STAIR_LIFT_FALL_M_PER_STEP", 10.0)
    monkeypatch.setattr(human, "STAIR_LIFT_FADE_FROM", 1.0 - 1e-9)
    assert max(_stair_swing_second_differences("P1")) > 20.0
