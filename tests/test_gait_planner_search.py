"""The gait planner's foothold search: the scalar loop of ``GaitPlanner._plan_next`` against its NumPy
reference ``_plan_next_reference``, to the bit, on every terrain kind and in the no-clean-foothold case."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from olive_bench.sim.human import GaitPlanner, _linspace8
from olive_bench.sim.simulator import ExoSimulator


def test_linspace8_is_numpys_linspace_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    pairs = [(float(a), float(a + d)) for a, d in zip(rng.uniform(-60, 60, 500), rng.uniform(0.0, 1.5, 500))]
    pairs += [(1.0, 1.0), (0.0, 0.0), (-3.2, -3.2), (5e-324, 1e-323), (2.5, -1.25)]
    for a, b in pairs:
        assert np.array(_linspace8(a, b)).tobytes() == np.linspace(a, b, 8).tobytes(), (a, b)


def _planned_pairs(planner: GaitPlanner, steps: int) -> list[tuple[tuple, tuple]]:
    """Plan ``steps`` footfalls ahead of ``planner`` twice, by the scalar search and by the reference, each
    on its own copy; returns the (scalar, reference) footfalls and generator states side by side."""
    fast, slow = copy.deepcopy(planner), copy.deepcopy(planner)
    pairs = []
    for _ in range(steps):
        fast._plan_next()
        slow._plan_next_reference()
        pairs.append(((fast.footfalls[-1], fast._variability_rng.bit_generator.state["state"]),
                      (slow.footfalls[-1], slow._variability_rng.bit_generator.state["state"])))
    return pairs


@pytest.mark.parametrize("user, terrain", [("P1", "flat"), ("P3", "course"), ("HeavyTall", "stairs"),
                                           ("Older", "slope"), ("P5", "uneven")])
def test_the_scalar_foothold_search_plans_the_references_footfalls(user: str, terrain: str) -> None:
    sim = ExoSimulator(user, terrain)
    sim.reset(np.random.default_rng(1))
    zero = np.zeros(2)
    compared = 0
    for block in range(6):  # from six points of a walk over the lap
        for _ in range(150):
            sim.step(zero)
        for (f_fast, s_fast), (f_slow, s_slow) in _planned_pairs(sim.planner, 40):
            assert f_fast == f_slow  # every field: time, position, height, pitch, side, mode
            assert s_fast == s_slow  # the same draws of the step-length variation
            compared += 1
    assert compared == 240


def test_without_a_clean_foothold_both_take_the_least_overhang() -> None:
    sim = ExoSimulator("P3", "course")
    sim.reset(np.random.default_rng(2))
    for _ in range(200):
        sim.step(np.zeros(2))
    clean = [fast for fast, _ in _planned_pairs(sim.planner, 60)]
    planner = copy.deepcopy(sim.planner)
    planner._foothold_ok = np.zeros_like(planner._foothold_ok)  # no candidate is clean
    planner._foothold_ok_bytes = (bytes(planner._foothold_ok.shape[1]),) * 2
    # an overhang that falls along the lap (plus ties where it is flat), so that the choice is the
    # fallback's own: long steps, unlike the clean search's
    ramp = -np.floor(np.arange(planner._spread.shape[1]) / 7.0) * 1e-3
    planner._spread = np.stack([ramp, ramp])
    pairs = _planned_pairs(planner, 60)
    assert all(fast == slow for fast, slow in pairs)
    assert [fast for fast, _ in pairs] != clean
