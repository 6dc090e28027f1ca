"""Seeding: bit-identical trajectories in one process and across processes, vector envs, pickling."""

import hashlib
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np

import olive_bench  # noqa: F401  (registers the IDs)
from olive_bench.envs import env_id

EID = env_id("uneven", "P2")


def rollout_digest(eid: str, seed: int, steps: int = 150) -> str:
    """SHA-256 of every observation, reward and key ground-truth figure of a seeded rollout."""
    env = gym.make(eid)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    h = hashlib.sha256(obs.tobytes())
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        h.update(np.float64(info["metabolic_rate"]).tobytes())
        h.update(np.asarray(info["com"]).tobytes())
        if terminated or truncated:
            obs, info = env.reset()
    return h.hexdigest()


def test_same_seed_same_trajectory_in_process() -> None:
    assert rollout_digest(EID, 3) == rollout_digest(EID, 3)


def test_different_seed_different_trajectory() -> None:
    assert rollout_digest(EID, 3) != rollout_digest(EID, 4)


def test_same_seed_same_trajectory_across_processes() -> None:
    code = (
        "import sys; sys.path.insert(0, 'tests');"
        f"from test_determinism import rollout_digest; print(rollout_digest({EID!r}, 3))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip().splitlines()[-1] == rollout_digest(EID, 3)


def test_pickled_env_continues_identically() -> None:
    env = gym.make(EID)
    env.reset(seed=5)
    for _ in range(20):
        env.step(np.array([0.3, -0.2], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.1, 0.4], dtype=np.float32)
    for _ in range(20):
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


def test_vector_envs_sync_and_async_agree_with_single_envs() -> None:
    eid = env_id("flat", "P1")
    single = []
    for s in (11, 12):
        e = gym.make(eid)
        o, _ = e.reset(seed=s)
        for _ in range(10):
            o, *_ = e.step(np.zeros(2, dtype=np.float32))
        single.append(o)
    for mode in ("sync", "async"):
        venv = gym.make_vec(eid, num_envs=2, vectorization_mode=mode)
        obs, infos = venv.reset(seed=[11, 12])
        for _ in range(10):
            obs, _rew, _term, _trunc, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
        venv.close()
        assert obs.shape == (2, 30)
        assert np.array_equal(obs, np.stack(single)), mode
        assert "metabolic_rate" in infos


def test_reset_with_a_seed_does_not_depend_on_the_previous_episode() -> None:
    env = gym.make(EID)
    first, _ = env.reset(seed=9)
    for _ in range(137):
        env.step(np.array([0.5, -0.5], dtype=np.float32))
    again, _ = env.reset(seed=9)
    assert np.array_equal(first, again)
    a = np.array([0.2, 0.1], dtype=np.float32)
    fresh = gym.make(EID)
    fresh.reset(seed=9)
    for _ in range(40):
        o1, *_ = env.step(a)
        o2, *_ = fresh.step(a)
        assert np.array_equal(o1, o2)


def test_the_island_decomposition_left_off_changes_no_bit() -> None:
    # the model turns MuJoCo's constraint islands off for speed (one kinematic tree: at most one island);
    # switched back on, a random-torque rollout on cobblestones and on stairs gives the same bits
    import mujoco

    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    for eid in (EID, env_id("stairs", "P3")):
        digests = []
        for islands_on in (False, True):
            env = gym.make(eid)
            rng = np.random.default_rng(5)
            env.reset(seed=5)
            model = env.unwrapped.sim.model
            assert model.opt.disableflags & island  # off as built
            if islands_on:
                model.opt.disableflags &= ~island
            h = hashlib.sha256()
            for _ in range(300):
                obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
                h.update(obs.tobytes())
                h.update(env.unwrapped.sim.data.qpos.tobytes())
                h.update(env.unwrapped.sim.data.qacc.tobytes())
                assert not (terminated or truncated)
            assert env.unwrapped.sim.data.nisland == (1 if islands_on else 0)  # the switch took effect
            digests.append(h.hexdigest())
            env.close()
        assert digests[0] == digests[1], eid
