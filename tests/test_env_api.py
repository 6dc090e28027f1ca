"""The Gymnasium suite: every registered ID passes Gymnasium's checker; spaces, info and errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import olive_bench
from olive_bench.envs import OBSERVATION_NAMES, OBSERVATION_SLICES, env_id, suite, suites
from olive_bench.envs.hip_exo import OBSERVATION_LAYOUT, REWARD_TERMS

ALL_IDS = olive_bench.register_all()
INFO_KEYS = {
    "metabolic_rate", "human_hip_torque", "exo_torque", "com", "com_velocity", "guide_force", "guide_power",
    "gait_phase", "heel_strike", "walking_steps", "terrain", "intent", "fall", "safety_events", "reward_terms",
}


def test_every_terrain_and_user_is_registered() -> None:
    assert len(ALL_IDS) == 5 * (9 + 1)
    assert "olive_bench/HipExo-Course-P3-v0" in ALL_IDS
    assert "olive_bench/HipExo-Stairs-Hemiparetic-v0" in ALL_IDS
    assert "olive_bench/HipExo-Uneven-v0" in ALL_IDS


@pytest.mark.parametrize("eid", ALL_IDS)
def test_gymnasium_env_checker_passes(eid: str) -> None:
    env = gym.make(eid)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_suites() -> None:
    s = suites()
    assert set(s) == {"paper", "heldout", "train", "terrain"}
    assert s["paper"] == tuple(f"olive_bench/HipExo-Course-P{i}-v0" for i in range(1, 7))
    assert all(any(u in e for u in ("Older", "Hemiparetic", "HeavyTall")) for e in s["heldout"])
    assert not any(any(u in e for u in ("Older", "Hemiparetic", "HeavyTall")) for e in s["train"])
    with pytest.raises(ValueError, match="unknown suite 'papers'; valid choices: paper, heldout, train, terrain"):
        suite("papers")


def test_population_env_never_draws_a_heldout_user() -> None:
    env = gym.make("olive_bench/HipExo-Flat-v0")
    drawn = {env.reset(seed=s)[1]["user"] for s in range(12)}
    assert drawn <= {f"P{i}" for i in range(1, 7)}
    assert len(drawn) >= 3


def test_observation_layout_is_documented_by_name() -> None:
    assert len(OBSERVATION_NAMES) == 30 == len(OBSERVATION_LAYOUT)
    sizes = {k: s.stop - s.start for k, s in OBSERVATION_SLICES.items()}
    assert sizes == {"imu": 12, "hip": 4, "emg": 8, "vibration": 2, "context": 4}
    for group, sl in OBSERVATION_SLICES.items():
        assert all(OBSERVATION_LAYOUT[i][1] == group for i in range(sl.start, sl.stop))
    assert OBSERVATION_NAMES[12] == "hip_angle_left" and OBSERVATION_NAMES[29] == "context_uneven"


def test_info_has_ground_truth_with_stable_names_at_every_step() -> None:
    env = gym.make(env_id("flat", "P1"))
    obs, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    for _ in range(30):
        obs, reward, _terminated, _truncated, info = env.step(env.action_space.sample())
        assert INFO_KEYS <= set(info)
        assert set(info["reward_terms"]) == set(REWARD_TERMS)
        assert all(0.0 <= v <= 1.0 for v in info["reward_terms"].values())
        assert 0.0 <= reward <= 1.0
        assert np.isfinite(obs).all() and obs.dtype == np.float32
        assert info["human_hip_torque"].shape == (2,) and info["com"].shape == (3,)
        assert info["terrain"] == "flat" and info["intent"] == "walk"
        assert np.all(np.abs(info["exo_torque"]) <= 15.0 + 1e-6)


def test_context_is_zero_unless_oracle() -> None:
    sl = OBSERVATION_SLICES["context"]
    obs, _ = gym.make(env_id("stairs", "P1")).reset(seed=0)
    assert not obs[sl].any()
    obs, _ = gym.make(env_id("stairs", "P1"), context="oracle").reset(seed=0)
    assert obs[sl].tolist() == [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.array([0.0, np.inf])])
def test_non_finite_action_raises_naming_the_value(bad: np.ndarray) -> None:
    env = gym.make(env_id("flat", "P1"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be finite; got \[.*(nan|inf)"):
        env.step(bad)


def test_wrong_action_shape_raises_with_expected_shape() -> None:
    env = gym.make(env_id("flat", "P1")).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"must have shape \(2,\).*got shape \(3,\)"):
        env.step(np.zeros(3))


def test_out_of_box_actions_are_clipped_and_counted() -> None:
    env = gym.make(env_id("flat", "P1"))
    env.reset(seed=0)
    for _ in range(5):
        *_, info = env.step(np.array([3.0, -3.0]))
    assert info["safety_events"]["action_clipped"] == 5
    assert np.all(np.abs(info["exo_torque"]) <= 15.0 + 1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"terrain": "ice"}, "unknown terrain 'ice'; valid choices: course, flat, slope, stairs, uneven"),
        ({"user": "P0"}, "unknown user 'P0'; valid choices: HeavyTall, Hemiparetic, Older, P1"),
        ({"context": "truth"}, "context must be one of none, oracle; got 'truth'"),
        ({"reward_weights": (1.0, -1.0, 0.0)}, "reward_weights must be three non-negative"),
        ({"render_mode": "human"}, "render_mode must be None or one of"),
    ],
)
def test_bad_keyword_values_list_the_valid_choices(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        olive_bench.envs.HipExoEnv(**kwargs)


def test_env_id_helper_lists_valid_choices() -> None:
    assert env_id("course", "P2") == "olive_bench/HipExo-Course-P2-v0"
    with pytest.raises(ValueError, match="unknown terrain 'Flat'"):
        env_id("Flat", "P1")


def test_rgb_render_where_gl_is_available() -> None:
    env = gym.make(env_id("flat", "P1"), render_mode="rgb_array")
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # noqa: BLE001 - any GL failure means no usable OpenGL on this machine
        pytest.skip(f"no software GL available: {exc}")
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
