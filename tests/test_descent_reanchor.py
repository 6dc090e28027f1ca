"""A foot going down stairs that lands behind its plan (``GaitPlanner._reanchor`` in
``olive_bench.sim.human``): it is re-planned onto the tread above only when it stands there."""

import copy

import numpy as np
import pytest

from olive_bench.sim import human
from olive_bench.sim.gait_events import FootLoads
from olive_bench.sim.human import (
    MAX_REANCHOR_UP_M,
    REANCHOR_CONTACT_TOLERANCE_M,
    REANCHOR_MAX_RISE_M,
)
from olive_bench.sim.simulator import ExoSimulator

RISE_M = 0.17
"""The stairs' rise (``envs/terrains/stairs.toml``)."""


def first_descending_footfall(behind_m: float, above_m: float, steps: int):
    """P1 on stairs, stepped (zero torque) until the left leg's current footfall goes down stairs with the
    surface ``behind_m`` behind it more than ``above_m`` higher; returns the planner and that footfall's
    index."""
    sim = ExoSimulator("P1", "stairs")
    sim.reset(np.random.default_rng(0))
    for _ in range(steps):
        sim.step(np.zeros(2))
        pl = sim.planner
        i = pl._leg_index(sim.clock, 0)
        f = pl.footfalls[i]
        if f.mode == human._STAIRS_DOWN and pl.terrain.height(f.x - behind_m, 0) > pl.terrain.height(f.x, 0) + above_m:
            return pl, i
    raise AssertionError(f"no descending footfall with the surface {behind_m} m behind it {above_m} m higher "
                         f"in {steps} steps")


@pytest.fixture(scope="module")
def descending():
    """A descending footfall just planned as the leg's current one."""
    return first_descending_footfall(0.3, 0.1, 2000)


def landed(planner, i: int, behind_m: float, contact_above_m: float):
    """A copy of ``planner`` after footfall ``i``'s foot landed ``behind_m`` behind its planned ankle x with
    its contacts ``contact_above_m`` above its planned tread; returns (footfall before, footfall after)."""
    pl = copy.deepcopy(planner)
    f = pl.footfalls[i]
    before = copy.copy(f)
    planned_x = pl._stance_foot(f, 0.0, f.side)[0]
    ground = pl.terrain.height(f.x, f.side)
    pl._reanchor(i, planned_x - behind_m, 0.0, ground + contact_above_m)
    return before, pl.footfalls[i]


def test_a_foot_standing_on_the_tread_above_is_planned_from_there(descending) -> None:
    planner, i = descending
    before, after = landed(planner, i, behind_m=0.25, contact_above_m=RISE_M)
    assert after.z - before.z == pytest.approx(RISE_M, abs=0.02)  # one tread up
    assert after.x - before.x == pytest.approx(-0.25, abs=1e-9)  # where the foot is, past MAX_REANCHOR_M
    assert landed(planner, i, behind_m=1.0, contact_above_m=2 * RISE_M)[1].x - before.x == pytest.approx(
        -MAX_REANCHOR_UP_M, abs=1e-9)  # a move is bounded


@pytest.mark.parametrize("contact_above_m", [0.0, 0.07, RISE_M - REANCHOR_CONTACT_TOLERANCE_M - 0.01, np.nan])
def test_a_heel_against_the_riser_keeps_the_foot_on_its_own_tread(descending, contact_above_m: float) -> None:
    """A foot on its own tread whose heel touches the riser behind it (or whose contacts are unknown) is
    not re-planned one tread up: its resting pose there only reflects the heel's footprint."""
    planner, i = descending
    before, after = landed(planner, i, behind_m=0.12, contact_above_m=contact_above_m)
    assert after.z - before.z < REANCHOR_MAX_RISE_M
    assert after.x - before.x > -0.12  # moved back less than the foot is behind


@pytest.fixture(scope="module")
def mid_flight():
    """A descending footfall mid-flight, with two treads above it within ``MAX_REANCHOR_UP_M``."""
    return first_descending_footfall(0.58, 0.3, 4000)


def test_a_foot_straddling_a_tread_edge_is_compared_with_the_tread_under_it(mid_flight) -> None:
    """A foot that landed two treads back with its contacts between the two treads above (straddling an
    edge) is not re-planned two treads up: its contacts are compared with the tread under its landed x, not
    with the one under the pose ``MAX_REANCHOR_M`` back (3654a11, under which Older stood still at the top
    of a descent)."""
    planner, i = mid_flight
    f = planner.footfalls[i]
    behind = next(b for b in np.arange(0.20, MAX_REANCHOR_UP_M, 0.01)
                  if planner._foot_pose_on_ground(f.x - b, f.side)[0] > f.z + 1.5 * RISE_M) + 0.02
    before, after = landed(planner, i, behind_m=behind, contact_above_m=1.7 * RISE_M)
    assert after.z - before.z < REANCHOR_MAX_RISE_M  # kept on its own tread
    before, after = landed(planner, i, behind_m=behind, contact_above_m=2 * RISE_M)
    assert after.z - before.z == pytest.approx(2 * RISE_M, abs=0.02)  # standing up there: planned from it
    assert after.x - before.x == pytest.approx(-behind, abs=1e-9)


def test_foot_contact_heights_are_where_the_feet_touch() -> None:
    """Standing on flat ground the loaded feet touch at the ground's height, weighted by their forces; an
    unloaded foot has no height."""
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    loads = FootLoads(sim.model, sim.h.foot_bodies.tolist())
    seen = 0
    for _ in range(300):
        sim.step(np.zeros(2))
        (left, right), (z_left, z_right) = loads.loads_and_heights(sim.data)
        assert (left, right) == loads(sim.data)
        for load, z in ((left, z_left), (right, z_right)):
            if load > 0.0:
                assert abs(z) < 0.005  # the floor's surface is z = 0 (contact points midway into it)
                seen += 1
            else:
                assert np.isnan(z)
    assert seen > 300  # both feet loaded in double support
