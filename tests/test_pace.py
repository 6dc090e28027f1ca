"""The pace regulator (``ExoSimulator._keep_pace``): the simulated users walk at their preferred speed."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import landing_shift

from olive_bench.sim import memory_store, simulator
from olive_bench.sim.simulator import (
    CONTROL_PERIOD_S,
    PACE_CLEAR_M,
    PACE_PUSH_MAX_WEIGHT,
    PACE_STEP_MIN,
    ExoSimulator,
)


def _regulated(sim: ExoSimulator, speed: float, seconds: float, level: bool = True) -> None:
    for _ in range(round(seconds / CONTROL_PERIOD_S)):
        sim._keep_pace(speed, level)


def test_shorter_steps_when_fast_and_a_push_when_slow():
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    preferred = sim.user.gait.speed_mps
    mem = sim.memory
    mem.pace_step, mem.pace_push = 1.0, 0.0
    sim._speed_lp = preferred

    _regulated(sim, 1.1 * preferred, 10.0)  # 10 % too fast for 10 s
    assert mem.pace_push == 0.0
    assert 0.9 < mem.pace_step < 0.995
    assert sim.planner.pace == mem.pace_step

    _regulated(sim, 0.9 * preferred, 60.0)  # then too slow: the steps come back to the plan and a push grows
    assert mem.pace_step == 1.0
    assert mem.pace_push > 0.0

    _regulated(sim, 0.0, 600.0)  # both stay in their ranges however long the error lasts
    weight = sim.total_mass_kg * simulator.GRAVITY_MPS2
    assert mem.pace_push == pytest.approx(PACE_PUSH_MAX_WEIGHT * weight)
    _regulated(sim, 3.0 * preferred, 600.0)
    assert (mem.pace_step, mem.pace_push) == (PACE_STEP_MIN, 0.0)


def test_no_adaptation_off_level_ground():
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    mem = sim.memory
    mem.pace_step, mem.pace_push = 0.95, 5.0
    _regulated(sim, 0.0, 5.0, level=False)
    assert (mem.pace_step, mem.pace_push) == (0.95, 5.0)
    assert sim._speed_lp < 0.01  # the filter still follows the speed


def test_older_walks_at_its_preferred_speed_and_without_the_regulator_did_not(monkeypatch):
    """Flat, zero torque, 20 s after 5 s. Older's feet land past their footholds (``LATE_LANDING_UNTIL``)
    and, unregulated, the walk drifted 13 % fast (40 s after 10 s: 1.129 m/s against 1.00)."""
    regulated = landing_shift.walk("Older", "flat", None, seconds=25.0, settle=5.0, seed=0)
    assert regulated.falls == 0
    assert regulated.speed_ratio == pytest.approx(1.0, abs=0.01)

    monkeypatch.setattr(memory_store, "load", lambda *args: None)  # practise the unregulated memory here
    monkeypatch.setattr(simulator, "PACE_STEP_GAIN_PER_S", 0.0)
    monkeypatch.setattr(simulator, "PACE_PUSH_GAIN", 0.0)
    simulator._warm_memory.cache_clear()
    try:
        free = landing_shift.walk("Older", "flat", None, seconds=25.0, settle=5.0, seed=0)
    finally:
        simulator._warm_memory.cache_clear()
    assert free.speed_ratio > 1.08


def test_the_regulator_adapts_only_away_from_slopes_and_stairs():
    """The stairs and slope laps' landings are 2-3 m long: no sample there is 3 m clear of an incline."""
    assert all(ExoSimulator("P1", "flat")._pace_ground)
    assert not any(ExoSimulator("P1", "stairs")._pace_ground)
    assert not any(ExoSimulator("P1", "slope")._pace_ground)
    course = ExoSimulator("P1", "course")
    clear = np.array(course._pace_ground)
    xs = course.terrain.xs
    first_flat = course.terrain.spans[0]  # 25 m of flat ground, then stairs
    inside = (xs > first_flat.x0 + PACE_CLEAR_M + 0.01) & (xs < first_flat.x1 - PACE_CLEAR_M - 0.01)
    assert clear[inside].all()
    assert not clear[(xs > first_flat.x1 - PACE_CLEAR_M + 0.01) & (xs < first_flat.x1)].any()
