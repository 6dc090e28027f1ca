"""The approach to a stair ascent (``GaitPlanner._approach_step``): the last level steps place the last
level foot a set gap before the first riser, so that every flight starts the same way."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from validate_sim import task_seed

from olive_bench.sim.human import (
    APPROACH_STEPS,
    APPROACH_TOE_GAP_M,
    bounded_step,
)
from olive_bench.sim.model import FOOT_SPHERE_RADIUS_M
from olive_bench.sim.simulator import ExoSimulator
from olive_bench.sim.terrain import GAIT_MODES


def _walk_to_the_stairs(planner, start: float, last_len: float) -> float:
    """Follow the planner's level-step rule from a foot at ``start`` (m) after a step of ``last_len`` (m)
    until the next step would be onto the stairs; the last level foot's position (m)."""
    own = planner.level_step_m
    target = planner._approach_x[0]
    x, prev = start, last_len
    while x <= target - 0.5 * own:
        length = bounded_step(planner._approach_step(x, own, prev), prev)
        x, prev = x + length, length
    return x


@pytest.mark.parametrize("user", ["P1", "Older", "Hemiparetic", "HeavyTall"])
def test_walking_in_from_level_ground_ends_on_the_approach_foothold(user):
    planner = ExoSimulator(user, "stairs").planner
    riser = next(sp.x0 for sp in planner.terrain.spans if sp.label == "stairs_up")
    target = planner._approach_x[0]
    assert riser - (target + planner.ball[0] + FOOT_SPHERE_RADIUS_M) == pytest.approx(APPROACH_TOE_GAP_M)
    own = planner.level_step_m
    # from anywhere up to 3.5 steps before the approach starts, in the user's own steps or out of a
    # slower walk; the steps stay within the change bounds by construction of _walk_to_the_stairs
    for last_len in (0.45, own):
        for start in np.arange(target - 7.0 * own, target - (APPROACH_STEPS + 0.5) * own, 0.01):
            assert _walk_to_the_stairs(planner, float(start), last_len) == pytest.approx(target, abs=0.01)
    # straight off a descent (stair-length steps) it ends within 10 cm (P1: 9.6 cm at worst, HeavyTall 16)
    misses = [abs(_walk_to_the_stairs(planner, float(s), 0.28) - target)
              for s in np.arange(target - 7.0 * own, target - (APPROACH_STEPS + 0.5) * own, 0.01)]
    assert max(misses) < (0.17 if user == "HeavyTall" else 0.10)


def test_no_approach_without_an_ascent():
    for terrain in ("flat", "slope", "uneven"):
        planner = ExoSimulator("P1", terrain).planner
        assert planner._approach_x == []
        assert planner._approach_step(1.0, 0.6, 0.6) == 0.6
    planner = ExoSimulator("P1", "stairs").planner
    target = planner._approach_x[0]
    own = planner.level_step_m
    for left in (0.4 * own, (APPROACH_STEPS + 0.6) * own):  # the last half step, and before the approach
        assert planner._approach_step(target - left, own, own) == own


def test_every_ascent_starts_from_the_same_place_and_costs_the_same():
    """P1 on stairs, zero torque, 130 s from section 5b's seed 2, whose walk before the approach had 3 of 8
    flights at 5.6-8.2 W/kg against 4.7 (last level foot toe against the riser, or short of it). On 9d11c22
    (the descent's forward-and-down swing, the net-work cost) the toe gaps are 0.031-0.141 m but one of
    0.286 m, the eighth ascent's, whose approach starts on the level ground right after a descent; the
    flights cost 10.19-10.43 W/kg, that one 10.93 (6.6 % above the median)."""
    sim = ExoSimulator("P1", "stairs")
    riser = next(sp.x0 for sp in sim.terrain.spans if sp.label == "stairs_up")
    lap = sim.terrain.lap_m
    sim.reset(np.random.default_rng([task_seed(2, "sweep/stairs/P1"), 0]))
    settled: dict[int, tuple[float, float, int, object]] = {}  # id -> (t, lap x, mode, footfall), once settled
    flights: list[list[float]] = []
    label = None
    for _ in range(13000):
        out = sim.step(np.zeros(2))
        assert not out.fall
        for f in sim.planner.footfalls:
            if f.t < sim.clock - 0.5 and id(f) not in settled:
                settled[id(f)] = (f.t, f.x % lap, f.mode, f)  # holding f keeps its id from being reused
        if out.terrain == "stairs_up":
            if label != "stairs_up":
                flights.append([0.0, 0])
            flights[-1][0] += out.metabolic_rate
            flights[-1][1] += 1
        label = out.terrain
    order = sorted(settled.values(), key=lambda r: r[0])
    up = GAIT_MODES.index("stairs_up")
    last_level = [order[i - 1][1] for i in range(1, len(order)) if order[i][2] == up and order[i - 1][2] != up]
    front = sim.planner.ball[0] + FOOT_SPHERE_RADIUS_M
    gaps = [riser - (x + front) for x in last_level]
    assert len(gaps) >= 7
    assert all(0.03 < g < 0.30 for g in gaps), gaps
    assert sum(g < 0.15 for g in gaps) >= len(gaps) - 1, gaps
    costs = [s / n for s, n in flights if n > 400]  # whole flights (over 4 s)
    assert len(costs) >= 7
    assert max(costs) < 1.08 * float(np.median(costs)), costs
    assert sorted(costs)[-2] < 1.03 * float(np.median(costs)), costs
