"""A swing foot that meets the ground early ends its step (``GaitPlanner`` and ``EARLY_STRIKE_*`` in
``olive_bench.sim.human``)."""

import copy
import sys
from pathlib import Path

import numpy as np
import pytest

from olive_bench.sim.human import (
    EARLY_STRIKE_BEFORE,
    EARLY_STRIKE_FROM,
    EARLY_STRIKE_LOAD_FRACTION,
    MAX_REANCHOR_M,
    MAX_STEP_TIME_CHANGE_S,
    MAX_STEP_TIME_RECOVERY_S,
    MIN_STEP_TIME_FRACTION,
)
from olive_bench.sim.model import GRAVITY_MPS2
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator


def planner_with_left_swing_at(phase: float):
    """P1's planner on flat ground, stepped until the left leg's planned phase reaches ``phase`` in its
    swing; returns the planner, its gait-clock time and the actual ankle x (2,)."""
    sim = ExoSimulator("P1", "flat")
    out = sim.reset(np.random.default_rng(0))
    for _ in range(300):  # 3 s: past the start-up
        out = sim.step(np.zeros(2))
    while not (phase <= out.gait_phase[0] < phase + 0.02):
        out = sim.step(np.zeros(2))
    ankles = [float(sim.data.xpos[b, 0]) for b in sim.h.foot_bodies]
    return sim.planner, sim.clock, ankles


@pytest.mark.parametrize("phase", [0.82, 0.86])
def test_a_loaded_foot_in_terminal_swing_ends_its_step_where_it_is(phase: float) -> None:
    planner, clock, ankles = planner_with_left_swing_at(phase)
    weight = planner.total_mass_kg * GRAVITY_MPS2
    planned = copy.copy(planner._next_same_side(planner._leg_index(clock, 0)))
    planned_ankle = planner._stance_foot(planned, 0.0, 0)[0]
    unloaded = copy.deepcopy(planner).targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (0.0, weight))
    assert not unloaded.heel_strike[0] and not unloaded.stance[0] and unloaded.phase[0] >= phase
    loaded = planner.targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (0.5 * weight, 0.5 * weight))
    assert loaded.heel_strike[0] and loaded.stance[0] and loaded.phase[0] < 0.01
    assert planner.early_strikes == 1
    landed = planner.footfalls[planner._leg_index(clock + CONTROL_PERIOD_S, 0)]
    assert landed.t == pytest.approx(clock + CONTROL_PERIOD_S) and planned.t > landed.t
    # the foothold moved to where the foot is, by at most the largest re-anchoring
    gap = ankles[0] - planned_ankle
    moved = planner._stance_foot(landed, 0.0, 0)[0] - planned_ankle
    assert moved == pytest.approx(np.clip(gap, -MAX_REANCHOR_M, MAX_REANCHOR_M), abs=1e-6)
    # the pelvis reference does not jump when the plan changes: the change blends in over REANCHOR_BLEND_S,
    # so it moves by less than half of the 13 mm it advances per step at P1's 1.3 m/s
    assert loaded.pelvis[0] == pytest.approx(unloaded.pelvis[0], abs=0.005)


def test_light_or_late_touches_leave_the_planned_strike() -> None:
    assert EARLY_STRIKE_FROM < EARLY_STRIKE_BEFORE < 1.0
    planner, clock, ankles = planner_with_left_swing_at(0.88)
    weight = planner.total_mass_kg * GRAVITY_MPS2
    light = 0.9 * EARLY_STRIKE_LOAD_FRACTION * weight
    tg = planner.targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (light, weight))
    assert not tg.heel_strike[0] and planner.early_strikes == 0
    planner, clock, ankles = planner_with_left_swing_at(0.92)  # within 10 % of the planned strike
    tg = planner.targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (weight, weight))
    assert not tg.heel_strike[0] and planner.early_strikes == 0


def test_after_a_step_cut_short_the_next_is_a_quick_recovery_step() -> None:
    """The step-time limit follows the actual steps: after an early strike the next step is at most
    MAX_STEP_TIME_CHANGE_S longer than the one cut short; the steps after that one ended on plan, so they
    lengthen by up to MAX_STEP_TIME_RECOVERY_S a step, back to the user's own."""
    planner, clock, ankles = planner_with_left_swing_at(0.82)
    weight = planner.total_mass_kg * GRAVITY_MPS2
    planner.targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (0.5 * weight, 0.5 * weight))
    assert planner.early_strikes == 1
    k = planner._leg_index(clock + CONTROL_PERIOD_S, 0)
    assert planner.footfalls[k].early and not any(f.early for f in planner.footfalls[k + 1:])
    own = planner._step_duration(0, 0)
    dts = [b.t - a.t for a, b in zip(planner.footfalls[k - 1:-1], planner.footfalls[k:])]
    assert dts[0] < own - 0.1  # the step cut short
    assert dts[1] == pytest.approx(dts[0] + MAX_STEP_TIME_CHANGE_S)  # a quick recovery step
    assert dts[2] == pytest.approx(min(dts[1] + MAX_STEP_TIME_RECOVERY_S, own))  # then back faster
    for a, b in zip(dts[1:-1], dts[2:]):
        assert a - 1e-9 <= b <= min(a + MAX_STEP_TIME_RECOVERY_S, own) + 1e-9
    assert dts[-1] == pytest.approx(own)


def test_steps_cut_short_again_and_again_do_not_ratchet_below_the_floor() -> None:
    """No step is planned quicker than MIN_STEP_TIME_FRACTION of the user's own step time, however short
    the last one was: steps that each end early cannot ratchet down (P1 fell so on the course under
    adversarial torque, its steps 0.13-0.17 s apart)."""
    planner, clock, _ = planner_with_left_swing_at(0.5)
    k = planner._leg_index(clock, 0)
    own = planner._step_duration(0, 0)
    planner.footfalls[k + 1].t = planner.footfalls[k].t + 0.1  # a step cut very short by an early strike
    planner.footfalls[k + 1].early = True
    del planner.footfalls[k + 2:]
    for _ in range(4):
        planner._plan_next()
    dts = [b.t - a.t for a, b in zip(planner.footfalls[k + 1:-1], planner.footfalls[k + 2:])]
    assert 0.1 + MAX_STEP_TIME_CHANGE_S < MIN_STEP_TIME_FRACTION * own  # so the floor binds
    assert dts[0] == pytest.approx(MIN_STEP_TIME_FRACTION * own)
    # the floor's step ended on plan, so the steps after it lengthen at the faster rate
    assert dts[1:] == pytest.approx([min(MIN_STEP_TIME_FRACTION * own + MAX_STEP_TIME_RECOVERY_S * (i + 1), own)
                                     for i in range(3)])


def test_where_the_gait_mode_changes_step_time_lengthens_only_slowly() -> None:
    """The quick return to the user's cadence (MAX_STEP_TIME_RECOVERY_S) holds only within one gait mode.
    Onto stairs, whose own steps are slower, step time lengthens by MAX_STEP_TIME_CHANGE_S at the first
    stair step, then quickly within the flight; with the quick return at every step P6 entered stairs at
    0.28-0.36 m/s over its slowest 10 s (``benchmarks/guide_catch.py``)."""
    sim = ExoSimulator("P1", "stairs")
    sim.reset(np.random.default_rng(0))
    planner = sim.planner
    start = len(planner.footfalls) - 2
    for _ in range(80):  # about three laps of the stairs terrain (29 m), planned ahead without walking them
        planner._plan_next()
    steps = planner.footfalls[start:]
    entries = 0
    for a, b, c in zip(steps, steps[1:], steps[2:]):
        last, dt = b.t - a.t, c.t - b.t
        assert not b.early
        limit = MAX_STEP_TIME_RECOVERY_S if c.mode == b.mode else MAX_STEP_TIME_CHANGE_S
        assert dt <= last + limit + 1e-9
        own = planner._step_duration(c.mode, c.side)
        if c.mode != b.mode and own > last + MAX_STEP_TIME_CHANGE_S:  # onto the slower stair steps
            entries += 1
            assert dt == pytest.approx(last + MAX_STEP_TIME_CHANGE_S)
    assert entries >= 3  # a flight up or down in each lap at least
    modes = [f.mode for f in steps]
    first_stair = next(i for i in range(1, len(steps)) if modes[i] != modes[i - 1])
    a, b, c = steps[first_stair - 1], steps[first_stair], steps[first_stair + 1]
    assert c.mode == b.mode  # the second stair step: back to the faster rate
    own = planner._step_duration(c.mode, c.side)
    assert c.t - b.t == pytest.approx(min(b.t - a.t + MAX_STEP_TIME_RECOVERY_S, own))


def test_an_extension_pulse_does_not_trap_the_walker_in_quick_short_steps() -> None:
    """P6 under the sweep's E2 profile (extension at 0.75 of the limit, 90-10-40 % of the cycle), the
    session of seed 3's sweep run: with step time lengthening back by only MAX_STEP_TIME_CHANGE_S a step,
    it shuffled at 0.21-0.39 m/s from 5 to 20 s (steps of 5-26 cm every 0.2-0.45 s, one in three cut short)
    and recovered only after 80 s. It now keeps its own pace; it prefers about 1.38 m/s at zero torque."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import validate_sim

    grid = {p["name"]: p for p in validate_sim.sweep_grid("limit")}
    spec = {"kind": "timing", **grid["E2 -0.75 90-10-40"]}
    sim = ExoSimulator("P6", "flat")
    ctrl = validate_sim.make_controller(spec, float(sim.user.mass_kg), float(sim.device.torque_limit_nm))
    ctrl.reset(0)
    out = sim.reset(np.random.default_rng([validate_sim.task_seed(3, "sweep/flat/P6"), 0]))
    x, early = {}, {}
    for k in range(1, 2001):
        out = sim.step(ctrl(out))
        assert not out.fall
        if k in (500, 2000):
            x[k], early[k] = float(out.com[0]), sim.planner.early_strikes
    speed = (x[2000] - x[500]) / 15.0
    assert speed > 1.2, speed
    assert early[2000] - early[500] <= 3  # the shuffle cut 16 steps short in those 15 s
