"""Shipped motor memories: one current file per user and terrain, reproducible by practising again."""

import numpy as np
import pytest

from olive_bench.sim import memory_store
from olive_bench.sim.simulator import practise_memory
from olive_bench.specs import load_device, load_terrain, load_user, terrain_names, user_names


@pytest.mark.parametrize("user", user_names())
@pytest.mark.parametrize("terrain", terrain_names())
def test_every_shipped_memory_is_current(user: str, terrain: str) -> None:
    stored = memory_store.load(load_user(user), load_device(), load_terrain(terrain))
    assert stored is not None, (
        f"motor memory for {user} on {terrain} is missing or stale: run `python -m olive_bench.sim.memory_store`"
    )
    assert np.isfinite(stored["base"]).all()


def test_practising_again_reproduces_the_shipped_memory() -> None:
    user, device, terrain = load_user("P1"), load_device(), load_terrain("flat")
    stored = memory_store.load(user, device, terrain)
    assert stored is not None
    fresh = practise_memory(user, device, terrain)
    assert np.array_equal(fresh.base, stored["base"])
    assert np.array_equal(fresh.push, stored["push"]) and np.array_equal(fresh.lift, stored["lift"])


def test_a_practice_walk_without_a_settled_step_is_an_error() -> None:
    """A memory needs the settled part of its practice walk for its effort references (mean activation and
    net power); a walk too short to have one (or one that falls at every step) says so instead of
    shipping NaN references, which would make fatigue, EMG and the observation NaN."""
    with pytest.raises(RuntimeError, match=r"user 'P1' cannot practise walking on terrain 'flat'.*0 falls"):
        practise_memory(load_user("P1"), load_device(), load_terrain("flat"), length_scale=1e-6)
