"""A joint-space swing clears the ground from a pelvis that sags below its plan (``GaitPlanner.targets``'s
``actual_pelvis`` and ``_swing_joints``'s clearance search in ``olive_bench.sim.human``)."""

import copy
import sys
from pathlib import Path

import numpy as np
import pytest

from olive_bench.sim.human import SWING_LIFT_RISE_PER_STEP
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from validate_sim import task_seed  # the seed of section 5b's stairs runs (benchmarks/stair_flights.py)


def planner_in_left_mid_swing():
    """P1's planner on flat ground with the left leg in mid-swing (phase 0.78 to 0.80, where the clearance
    search is on); returns the planner, its gait-clock time, the actual ankle x (2,) and the actual pelvis
    (x, z, pitch)."""
    sim = ExoSimulator("P1", "flat")
    out = sim.reset(np.random.default_rng(0))
    for _ in range(300):  # 3 s: past the start-up
        out = sim.step(np.zeros(2))
    while not 0.78 <= out.gait_phase[0] < 0.80:
        out = sim.step(np.zeros(2))
    ankles = [float(sim.data.xpos[b, 0]) for b in sim.h.foot_bodies]
    pelvis = [float(sim.data.qpos[i]) for i in sim.h.qpos_root]
    return sim.planner, sim.clock, ankles, pelvis


def test_a_pelvis_below_its_plan_flexes_the_swing_leg_further() -> None:
    planner, clock, ankles, pelvis = planner_in_left_mid_swing()

    def swing_leg(dz: float, dpitch: float = 0.0) -> tuple[float, ...]:
        tg = copy.deepcopy(planner).targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (0.0, 700.0),
                                            None, [pelvis[0], pelvis[1] + dz, pelvis[2] + dpitch])
        assert not tg.stance[0]
        return tg.q[0]

    # without an actual pelvis the search places the leg on the planned one; so it does for a pelvis
    # where it is (a few millimetres from its plan), or above it or pitched back: no lift at all
    planned = copy.deepcopy(planner).targets(clock, CONTROL_PERIOD_S, CONTROL_PERIOD_S, ankles, (0.0, 700.0)).q[0]
    assert swing_leg(0.0) == swing_leg(0.10) == swing_leg(0.0, -0.1) == planned
    # 4 cm below its plan, or pitched 0.1 rad further forward, the search wants a lift (in steps of 0.02 rad
    # of hip and 0.04 of knee), which rises by at most SWING_LIFT_RISE_PER_STEP steps in one control step:
    # 4 cm below, by all of them
    rise = 0.02 * SWING_LIFT_RISE_PER_STEP
    sagging, pitched = swing_leg(-0.04), swing_leg(0.0, 0.1)
    assert sagging[0] - planned[0] == pytest.approx(rise)
    assert 0.0 < pitched[0] - planned[0] <= rise + 1e-12
    for low in (sagging, pitched):
        assert low[1] - planned[1] == pytest.approx(2.0 * (low[0] - planned[0]))
        assert low[2] == planned[2]  # the ankle's path is not part of the search


def test_p2_walks_the_level_ground_after_each_descent_without_stepping_in_place() -> None:
    """P2 on stairs at zero torque, section 5b's zero run on seed 0 (130 s): before the clearance search
    saw the sagging pelvis, the 3 m of level ground after a descent took up to 9.95 s and 19 steps (the
    pelvis, 1.4 cm below its plan and pitched 1.4 deg forward, put the swing toe on the ground at 90 % of
    the cycle, every foot landed 15 cm short and the re-anchoring kept the next steps short too); now each
    takes less than 5 s."""
    seed = task_seed(0, "sweep/stairs/P2")
    sim = ExoSimulator("P2", "stairs")
    out = sim.reset(np.random.default_rng([seed, 0]))
    spans: list[list] = []  # [label, control steps]
    for _ in range(round(130.0 / CONTROL_PERIOD_S)):
        out = sim.step(np.zeros(2))
        assert not out.fall
        if not spans or spans[-1][0] != out.terrain:
            spans.append([out.terrain, 0])
        spans[-1][1] += 1
    after_descent = [n * CONTROL_PERIOD_S for (before, _), (label, n) in zip(spans[:-2], spans[1:-1])
                     if before == "stairs_down" and label == "flat"]
    assert len(after_descent) >= 5
    assert max(after_descent) < 5.0, after_descent
