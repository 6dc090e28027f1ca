"""Every environment ID, generated from the suite files, and the named suites.

IDs (namespace ``olive_bench``, version ``v0``):
  * ``olive_bench/HipExo-{Terrain}-{User}-v0`` for every terrain and every user;
  * ``olive_bench/HipExo-{Terrain}-v0``, drawing a training-population user at each reset (held-out
    users are never drawn).
Suites: ``paper`` (the paper's mixed course for P1-P6), ``heldout`` (every terrain for each held-out
user), ``train`` (every terrain for each training user), ``terrain`` (every terrain, one ID each,
population users).
"""

from __future__ import annotations

import functools

import gymnasium as gym

from olive_bench.specs import load_user, terrain_names, user_names

NAMESPACE = "olive_bench"
VERSION = 0
MAX_EPISODE_STEPS = 6000
"""Default time limit: 6000 control steps of 10 ms = 60 s of walking."""
_ENTRY_POINT = "olive_bench.envs.hip_exo:HipExoEnv"


def terrain_title(terrain: str) -> str:
    """'flat' -> 'Flat'."""
    return terrain.capitalize()


def env_id(terrain: str, user: str | None = None) -> str:
    """The registered ID of a terrain and user (``user=None``: the training population)."""
    if terrain not in terrain_names():
        raise ValueError(f"unknown terrain {terrain!r}; valid choices: {', '.join(terrain_names())}")
    if user is None:
        return f"{NAMESPACE}/HipExo-{terrain_title(terrain)}-v{VERSION}"
    if user not in user_names():
        raise ValueError(f"unknown user {user!r}; valid choices: {', '.join(user_names())}")
    return f"{NAMESPACE}/HipExo-{terrain_title(terrain)}-{user}-v{VERSION}"


def users_in_split(split: str) -> tuple[str, ...]:
    """Users whose spec says ``split`` ("train" or "heldout"), sorted."""
    if split not in ("train", "heldout"):
        raise ValueError(f"split must be 'train' or 'heldout'; got {split!r}")
    return tuple(u for u in user_names() if load_user(u).split == split)


@functools.cache
def register_all() -> tuple[str, ...]:
    """Register every ID with Gymnasium (idempotent); returns the IDs."""
    ids: list[str] = []
    train = users_in_split("train")
    for terrain in terrain_names():
        for user in user_names():
            name = env_id(terrain, user)
            gym.register(id=name, entry_point=_ENTRY_POINT, max_episode_steps=MAX_EPISODE_STEPS,
                         kwargs={"user": user, "terrain": terrain})
            ids.append(name)
        name = env_id(terrain)
        gym.register(id=name, entry_point=_ENTRY_POINT, max_episode_steps=MAX_EPISODE_STEPS,
                     kwargs={"terrain": terrain, "population": train})
        ids.append(name)
    return tuple(ids)


def suites() -> dict[str, tuple[str, ...]]:
    """Named suites of environment IDs."""
    train, heldout = users_in_split("train"), users_in_split("heldout")
    return {
        "paper": tuple(env_id("course", u) for u in train),
        "heldout": tuple(env_id(t, u) for u in heldout for t in terrain_names()),
        "train": tuple(env_id(t, u) for u in train for t in terrain_names()),
        "terrain": tuple(env_id(t) for t in terrain_names()),
    }


def suite(name: str) -> tuple[str, ...]:
    """The IDs of a named suite; unknown names raise ``ValueError`` listing the valid ones."""
    all_suites = suites()
    if name not in all_suites:
        raise ValueError(f"unknown suite {name!r}; valid choices: {', '.join(all_suites)}")
    return all_suites[name]
