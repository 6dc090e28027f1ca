"""The stair swing's clearance lift (``GaitPlanner._stair_swing_foot``) changes at bounded rates, turns
from rising to falling over several steps and is gone by the landing, and its ankle target nears the
legs' reach limit smoothly (``_within_reach``), so that a stair swing's set-points do not jump or kink
from one control step to the next."""

import math

import numpy as np
import pytest

from olive_bench.sim import human
from olive_bench.sim.simulator import START_X_M, ExoSimulator
from olive_bench.sim.terrain import GAIT_MODES

_STAIR_MODES = {GAIT_MODES.index("stairs_up"), GAIT_MODES.index("stairs_down")}


def _planner(user: str = "P1") -> human.GaitPlanner:
    return ExoSimulator(user, "stairs").planner


def _open_loop(planner: human.GaitPlanner, seconds: float = 30.0):
    """The planner alone (open loop, 100 Hz) from a reset on the stairs course: its targets, step by step."""
    planner.reset(START_X_M, np.random.default_rng(0))
    dt = 0.01
    for k in range(int(seconds / dt)):
        yield planner.targets(k * dt, dt)


def _stair_swing_second_differences(user: str, seconds: float = 30.0) -> list[float]:
    """|second difference| (deg) of the hip and knee set-points over three control steps of a leg in a stair
    swing, planner only (``_open_loop``)."""
    targets = list(_open_loop(_planner(user), seconds))
    out = []
    for a, b, c in zip(targets, targets[1:], targets[2:]):
        for side in (0, 1):
            if any(g.stance[side] for g in (a, b, c)) or b.mode[side] not in _STAIR_MODES:
                continue
            out += [abs(math.degrees(c.q[side][j] - 2.0 * b.q[side][j] + a.q[side][j])) for j in (0, 1)]
    return out


@pytest.mark.parametrize("user", ["P1", "HeavyTall"])
def test_a_stair_swing_does_not_jump_between_control_steps(user):
    # measured on 78dbf66: worst 5.7 deg (P1) and 3.7 deg (HeavyTall); on e94a843 (the lift turning in one
    # step) 8.5 and 6.9; on 94ae461 (reach clamped hard) 11.0 and 8.9; with the lift applied in full at once
    # and stopped at 90 % of the swing (before 94ae461) 27.1 and 30.3 deg
    d2 = _stair_swing_second_differences(user)
    assert len(d2) > 2000  # the 30 s cover both flights
    assert max(d2) < 8.0


def test_targets_within_the_soft_reach_are_kept_and_farther_ones_stay_inside_the_limit():
    planner = _planner()
    leg = planner.dims.thigh_m + planner.dims.shank_m
    hip = (0.3, 0.9)
    near = (hip[0] + 0.2 * leg, hip[1] - 0.9 * leg)  # 0.92 of the leg's length
    assert planner._within_reach(hip, near) == near
    for stretch in (0.96, 1.0, 1.1, 2.0):
        ankle = (hip[0] + 0.6 * stretch * leg, hip[1] - 0.8 * stretch * leg)
        ax, az = planner._within_reach(hip, ankle)
        dist = math.hypot(ax - hip[0], az - hip[1]) / leg
        assert human.STAIR_REACH_SOFT_FROM < dist <= human.IK_REACH + 1e-12
        assert math.isclose(math.atan2(ax - hip[0], az - hip[1]), math.atan2(0.6, -0.8))  # along the same line


def test_the_eased_distance_grows_smoothly_through_the_soft_reach():
    planner = _planner()
    leg = planner.dims.thigh_m + planner.dims.shank_m
    hip = (0.0, 0.0)
    stretches = np.linspace(0.90, 1.05, 1501)
    eased = np.array([-planner._within_reach(hip, (0.0, -s * leg))[1] / leg for s in stretches])
    slope = np.diff(eased) / np.diff(stretches)
    assert np.all(slope > 0.0)  # monotone: a farther target is never put nearer
    assert np.max(np.abs(np.diff(slope))) < 0.01  # no corner: the slope changes by < 1 % between 0.1 mm steps
    assert math.isclose(slope[0], 1.0) and slope[-1] < 0.1


def test_with_the_reach_clamped_hard_the_same_swings_kink_more(monkeypatch):
    # open loop over 30 s, second differences above 4 deg, P1: eased 3 (78dbf66; 12 on e94a843, whose lift
    # turned in one step), clamped hard 41
    kinks = sum(d > 4.0 for d in _stair_swing_second_differences("P1"))
    monkeypatch.setattr(human, "STAIR_REACH_SOFT_FROM", human.IK_REACH - 1e-9)
    hard = sum(d > 4.0 for d in _stair_swing_second_differences("P1"))
    assert kinks < 10 < 25 < hard


def test_without_the_bounds_the_same_swings_jump(monkeypatch):
    monkeypatch.setattr(human, "STAIR_LIFT_RISE_M_PER_STEP", 10.0)
    monkeypatch.setattr(human, "STAIR_LIFT_FALL_M_PER_STEP", 10.0)
    monkeypatch.setattr(human, "STAIR_LIFT_TURN_M_PER_STEP2", 100.0)
    monkeypatch.setattr(human, "STAIR_LIFT_FADE_FROM", 1.0 - 1e-9)
    assert max(_stair_swing_second_differences("P1")) > 20.0


def _stair_lift_rate_changes(user: str = "P1", seconds: float = 30.0) -> list[float]:
    """Changes (m per step) of the stair lift's per-step change within each stair swing, planner only."""
    planner = _planner(user)
    history: list[list[tuple[object, float]]] = [[], []]
    for _ in _open_loop(planner, seconds):
        for side in (0, 1):
            history[side].append((planner._stair_lift_of[side], planner._stair_lift[side]))
    out = []
    for rows in history:
        for (fa, a), (fb, b), (fc, c) in zip(rows, rows[1:], rows[2:]):
            if fa is not None and fa is fb is fc:
                out.append((c - b) - (b - a))
    return out


def test_a_rising_stair_lift_turns_to_falling_over_several_steps():
    changes = _stair_lift_rate_changes()
    assert min(changes) >= -human.STAIR_LIFT_TURN_M_PER_STEP2 - 1e-12
    assert sum(c < -0.5 * human.STAIR_LIFT_TURN_M_PER_STEP2 for c in changes) > 10  # the bound is met, often


def test_without_the_turn_bound_the_lift_turns_in_one_step(monkeypatch):
    monkeypatch.setattr(human, "STAIR_LIFT_TURN_M_PER_STEP2", 1.0)
    # rising at up to 1.5 cm a step, then falling at 0.8: a change of up to 2.3 cm in one step
    assert min(_stair_lift_rate_changes()) < -0.015
