"""The PettingZoo parallel env: API and seed tests, documented spaces, human agent, episode end, errors."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

pettingzoo_test = pytest.importorskip("pettingzoo.test")

from olive_bench.envs import OBSERVATION_NAMES, HipExoEnv
from olive_bench.envs.multi import (
    AGENT_OBSERVATION_INDICES,
    AGENT_OBSERVATION_NAMES,
    EXO_OBSERVATION_LAYOUT,
    EXO_OBSERVATION_NAMES,
    EXO_OBSERVATION_SLICES,
    HUMAN_OBSERVATION_LAYOUT,
    HUMAN_OBSERVATION_SLICES,
    HipExoParallelEnv,
    make_parallel,
    parallel_env,
    run_per_side,
)
from olive_bench.envs.registration import users_in_split
from olive_bench.specs import load_user


@pytest.mark.parametrize("with_human", [False, True])
def test_parallel_api_test_passes_and_agents_empty_at_the_end(with_human: bool) -> None:
    env = parallel_env("flat", "P1", with_human=with_human)
    # the API test sets env.max_cycles = num_cycles, so every one of its episodes ends by truncation
    pettingzoo_test.parallel_api_test(env, num_cycles=150)
    assert env.agents == []
    env.close()


def test_parallel_seed_test_passes() -> None:
    pettingzoo_test.parallel_seed_test(lambda: parallel_env("uneven", "P2", with_human=True), num_cycles=100)


def _trajectory(env: HipExoParallelEnv, seed: int, steps: int = 200) -> list:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        actions = {a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
                   for a in env.agents}
        obs, rew, term, trunc, info = env.step(actions)
        out.append((obs, rew, term, trunc, info["exo_left"]["metabolic_rate"], info["exo_left"]["com"]))
    return out


def _same(x: list, y: list) -> bool:
    def flat(t: object) -> list:
        if isinstance(t, dict):
            return [v for k in sorted(t) for v in flat(t[k])]
        if isinstance(t, (list, tuple)):
            return [v for item in t for v in flat(item)]
        return [np.asarray(t).tobytes()]

    return flat(x) == flat(y)


def test_same_seed_same_trajectory_in_fresh_envs() -> None:
    # PettingZoo's parallel_seed_test stops after its first step (``any(dict)`` is true for any
    # non-empty dict of agents), so this checks whole trajectories, like tests/test_determinism.py.
    a = _trajectory(parallel_env("uneven", "P2", with_human=True), 3)
    b = _trajectory(parallel_env("uneven", "P2", with_human=True), 3)
    c = _trajectory(parallel_env("uneven", "P2", with_human=True), 4)
    assert _same(a, b)
    assert not _same(a, c)


def test_same_seed_same_trajectory_after_another_episode() -> None:
    env = parallel_env("uneven", "P2", with_human=True)
    a = _trajectory(env, 3, steps=50)
    b = _trajectory(env, 3, steps=50)
    assert _same(a, b)


def test_exo_observation_is_documented_by_name() -> None:
    assert len(EXO_OBSERVATION_LAYOUT) == 19 == len(EXO_OBSERVATION_NAMES)
    sizes = {k: s.stop - s.start for k, s in EXO_OBSERVATION_SLICES.items()}
    assert sizes == {"imu": 6, "hip": 2, "emg": 4, "vibration": 1, "pelvis": 2, "context": 4}
    for group, sl in EXO_OBSERVATION_SLICES.items():
        assert all(EXO_OBSERVATION_LAYOUT[i][1] == group for i in range(sl.start, sl.stop))
    left, right = AGENT_OBSERVATION_NAMES["exo_left"], AGENT_OBSERVATION_NAMES["exo_right"]
    assert left[:6] == tuple(f"imu_left_{k}_{x}" for k in ("acc", "gyro") for x in "xyz")
    assert left[6:8] == ("hip_angle_left", "hip_velocity_left")
    assert left[8:12] == ("emg_left_gluteus_maximus", "emg_left_rectus_femoris", "emg_left_biceps_femoris",
                          "emg_left_vastus_lateralis")
    assert left[12:15] == ("vibration_left", "hip_angle_right", "hip_velocity_right")
    assert right[6:8] == ("hip_angle_right", "hip_velocity_right") and right[12] == "vibration_right"
    assert right[13:15] == ("hip_angle_left", "hip_velocity_left")
    assert left[15:] == right[15:] == ("context_walk", "context_climb", "context_slope", "context_uneven")
    for agent in ("exo_left", "exo_right"):
        names = AGENT_OBSERVATION_NAMES[agent]
        assert tuple(OBSERVATION_NAMES[i] for i in AGENT_OBSERVATION_INDICES[agent]) == names
        # each side's own sensors, no element of the other side's IMU, EMG or vibration
        other = "right" if agent == "exo_left" else "left"
        assert not any(n.startswith((f"imu_{other}", f"emg_{other}", f"vibration_{other}")) for n in names)


def test_human_observation_is_documented_by_name() -> None:
    assert [n for n, _, _ in HUMAN_OBSERVATION_LAYOUT] == list(AGENT_OBSERVATION_NAMES["human"])
    assert AGENT_OBSERVATION_NAMES["human"] == (
        "felt_exo_torque_left", "felt_exo_torque_right", "emg_mean_left", "emg_mean_right",
        "emg_decrease", "effort_proxy", "stability")
    sizes = {k: s.stop - s.start for k, s in HUMAN_OBSERVATION_SLICES.items()}
    assert sizes == {"felt": 2, "emg": 2, "summary": 3}


def test_spaces_observations_rewards_and_state() -> None:
    env = parallel_env("flat", "P1", with_human=True, context="oracle")
    assert env.possible_agents == ["exo_left", "exo_right", "human"]
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    assert env.observation_space("exo_left").shape == (19,) and env.observation_space("human").shape == (7,)
    assert env.action_space("exo_right").shape == (1,) and env.action_space("exo_right").low[0] == -1.0
    assert env.action_space("human").low[0] == 0.0 and env.action_space("human").high[0] == 1.0
    obs, infos = env.reset(seed=1)
    for _ in range(30):
        obs, rew, _, _, infos = env.step({"exo_left": np.array([0.2], np.float32),
                                          "exo_right": np.array([-0.1], np.float32),
                                          "human": np.array([0.5], np.float32)})
    full = env.state()
    assert full.shape == (30,)
    for agent in ("exo_left", "exo_right"):
        assert obs[agent] in env.observation_space(agent)
        np.testing.assert_array_equal(obs[agent], full[AGENT_OBSERVATION_INDICES[agent]])
    # the oracle context reaches both sides
    assert obs["exo_left"][EXO_OBSERVATION_SLICES["context"]].sum() == 1.0
    assert obs["human"] in env.observation_space("human")
    info = infos["human"]
    np.testing.assert_allclose(obs["human"][0:2], np.clip(info["exo_torque"] / 15.0, -1, 1), rtol=1e-6)
    np.testing.assert_allclose(obs["human"][2:4], [full[16:20].mean(), full[20:24].mean()], rtol=1e-5)
    assert rew["exo_left"] == rew["exo_right"]
    assert rew["human"] == pytest.approx(float(np.clip(1.0 - full[16:24].mean(), 0.0, 1.0)), rel=1e-6)
    assert set(infos["exo_left"]) >= {"metabolic_rate", "exo_torque", "reward_terms", "safety_events"}
    assert env.render() is None  # render_mode=None: delegates to HipExoEnv.render


def test_human_at_one_half_is_the_single_agent_env() -> None:
    """Reliance 0.5 is the user's own adaptation rate: the same trajectory as HipExoEnv."""
    single, multi = HipExoEnv("P3", "flat"), parallel_env("flat", "P3", with_human=True)
    o1, _ = single.reset(seed=9)
    o2, _ = multi.reset(seed=9)
    np.testing.assert_array_equal(o1[AGENT_OBSERVATION_INDICES["exo_left"]], o2["exo_left"])
    for k in range(200):
        u = np.array([0.3 * np.sin(0.05 * k), -0.2], np.float32)
        o1, r1, *_ = single.step(u)
        _, r2, *_ = multi.step({"exo_left": u[:1], "exo_right": u[1:], "human": np.array([0.5], np.float32)})
    np.testing.assert_array_equal(o1, multi.state())
    assert r1 == r2["exo_left"]
    np.testing.assert_array_equal(single.sim.memory.expected_exo, multi.sim.memory.expected_exo)


def _expected_exo_after(reliance: float, steps: int = 600) -> tuple[float, float]:
    env = parallel_env("flat", "P1", with_human=True)
    env.reset(seed=0)
    for _ in range(steps):
        env.step({"exo_left": np.array([0.4], np.float32), "exo_right": np.array([0.4], np.float32),
                  "human": np.array([reliance], np.float32)})
    rate = env.sim.memory.adaptation_rate
    return float(np.abs(env.sim.memory.expected_exo).sum()), rate


def test_human_action_scales_the_users_adaptation() -> None:
    base = load_user("P1").physiology.adaptation_rate
    never, r0 = _expected_exo_after(0.0)
    own, r_half = _expected_exo_after(0.5)
    twice, r1 = _expected_exo_after(1.0)
    assert (r0, r_half, r1) == pytest.approx((0.0, base, 2.0 * base))
    # reliance 0: the user never learns to expect the help (only the reset's zero-torque step adapts)
    assert never < 0.01 * own
    assert own < twice
    # constant 6 Nm flexion assistance: twice the rate gets markedly closer to expecting it in full
    assert twice > 1.2 * own


def test_reset_restores_the_users_own_adaptation_rate() -> None:
    env = parallel_env("flat", "P1", with_human=True)
    env.reset(seed=0)
    env.step({"exo_left": np.zeros(1), "exo_right": np.zeros(1), "human": np.ones(1)})
    assert env.sim.memory.adaptation_rate == pytest.approx(2 * load_user("P1").physiology.adaptation_rate)
    env.reset(seed=0)
    assert env.sim.memory.adaptation_rate == load_user("P1").physiology.adaptation_rate


def test_truncation_at_max_cycles_empties_agents() -> None:
    env = parallel_env("flat", "P1", with_human=True, max_cycles=5)
    env.reset(seed=0)
    zero = {"exo_left": np.zeros(1), "exo_right": np.zeros(1), "human": np.full(1, 0.5)}
    for k in range(5):
        assert env.agents == ["exo_left", "exo_right", "human"]
        obs, rew, term, trunc, infos = env.step(zero)
    assert trunc == {"exo_left": True, "exo_right": True, "human": True}
    assert term == {"exo_left": False, "exo_right": False, "human": False}
    assert set(obs) == set(rew) == set(infos) == {"exo_left", "exo_right", "human"}
    assert env.agents == []
    assert env.step(zero) == ({}, {}, {}, {}, {})
    env.reset()
    assert env.agents == ["exo_left", "exo_right", "human"]


def test_a_fall_terminates_every_agent(monkeypatch: pytest.MonkeyPatch) -> None:
    env = parallel_env("flat", "P1")
    env.reset(seed=0)
    real_step = env.env.step

    def falling_step(action: np.ndarray) -> tuple:
        obs, reward, _, truncated, info = real_step(action)
        return obs, reward, True, truncated, {**info, "fall": True}

    monkeypatch.setattr(env.env, "step", falling_step)
    _, _, term, trunc, infos = env.step({"exo_left": np.zeros(1), "exo_right": np.zeros(1)})
    assert term == {"exo_left": True, "exo_right": True} and not any(trunc.values())
    assert infos["exo_left"]["fall"] and env.agents == []


def test_make_parallel_carries_the_registered_id_over() -> None:
    env = make_parallel("olive_bench/HipExo-Stairs-Hemiparetic-v0")
    assert env.env.users == ("Hemiparetic",) and env.env.terrain == "stairs" and env.max_cycles == 6000
    pop = make_parallel("olive_bench/HipExo-Flat-v0", with_human=True, max_cycles=10)
    assert pop.env.users == users_in_split("train") and pop.max_cycles == 10
    assert "human" in pop.possible_agents
    assert parallel_env("flat", None).env.users == users_in_split("train")


def test_bad_arguments_list_the_valid_choices() -> None:
    terrains = "course, flat, slope, stairs, uneven"
    users = "HeavyTall, Hemiparetic, Older, P1, P2, P3, P4, P5, P6"
    with pytest.raises(ValueError, match=f"unknown terrain 'mud'; valid choices: {terrains}$"):
        parallel_env("mud")
    with pytest.raises(ValueError, match=f"unknown user 'P9'; valid choices: {users}$"):
        parallel_env("flat", "P9")
    with pytest.raises(ValueError, match="unknown terrain 'mud'; valid choices"):
        make_parallel("olive_bench/HipExo-Mud-P1-v0")
    with pytest.raises(ValueError, match="unknown user 'P9'; valid choices"):
        make_parallel("olive_bench/HipExo-Flat-P9-v0")
    valid = f"valid choices: Terrain in Course, Flat, Slope, Stairs, Uneven; User in {users}$"
    with pytest.raises(ValueError, match=r"unknown environment ID 'CartPole-v1'; valid IDs .*" + valid):
        make_parallel("CartPole-v1")
    with pytest.raises(ValueError, match="unknown environment ID 'olive_bench/HipExo-Flat-P1-v1'"):
        make_parallel("olive_bench/HipExo-Flat-P1-v1")
    with pytest.raises(ValueError, match="context must be one of none, oracle"):
        parallel_env("flat", "P1", context="always")
    with pytest.raises(ValueError, match="max_cycles must be a positive integer"):
        parallel_env("flat", "P1", max_cycles=0)
    env = parallel_env("flat", "P1", with_human=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no action for live agent.* human"):
        env.step({"exo_left": np.zeros(1), "exo_right": np.zeros(1)})
    with pytest.raises(ValueError, match=r"action of 'exo_left' must hold one value \(shape \(1,\)\)"):
        env.step({"exo_left": np.zeros(2), "exo_right": np.zeros(1), "human": np.zeros(1)})
    with pytest.raises(ValueError, match="action of 'human' must be finite"):
        env.step({"exo_left": np.zeros(1), "exo_right": np.zeros(1), "human": np.full(1, np.nan)})


def test_run_per_side_constant_torques_reach_the_actuators() -> None:
    env = parallel_env("flat", "P1")
    left, right = 0.4, -0.3
    infos = run_per_side(env, lambda obs: np.array([left]), lambda obs: right, steps=300, seed=0)
    assert len(infos) == 300 and not any(i["fall"] for i in infos)
    tail = np.array([i["exo_torque"] for i in infos[-50:]])  # (50, 2) Nm after the actuator's first-order lag
    np.testing.assert_allclose(tail.mean(axis=0), [15.0 * left, 15.0 * right], atol=0.1)
    assert np.sign(tail).tolist() == [[1.0, -1.0]] * 50


def test_run_per_side_stops_at_the_end_of_the_episode() -> None:
    env = parallel_env("flat", "P1", with_human=True, max_cycles=7)
    infos = run_per_side(env, lambda o: 0.0, lambda o: 0.0, steps=20, seed=0, human_policy=lambda o: 1.0)
    assert len(infos) == 7
    assert env.agents == []
