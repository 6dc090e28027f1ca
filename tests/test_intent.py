"""The intent estimator (``olive_bench.agents.intent``) and the ``IntentContext`` wrapper."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import olive_bench  # noqa: F401  (registers the IDs)
from olive_bench.agents.cards import card_file
from olive_bench.agents.intent import (
    DEFAULT_FILE,
    DEFAULT_METADATA_FILE,
    INTENTS,
    IntentEstimator,
    IntentFileError,
    WindowFeatures,
    balanced_accuracy,
    confusion_matrix,
    load_model,
    save_model,
    window_features,
)
from olive_bench.envs.registration import env_id, users_in_split
from olive_bench.envs.wrappers import INTENT_INFO_KEY, IntentContext, make_with_intent

MAX_FILE_BYTES = 200 * 1024
HELDOUT_USER = "Older"
HELDOUT_STEPS = {"stairs": 2000, "flat": 800}
"""Steps of the short held-out rollout: 20 s on stairs (up, landing, down) and 8 s of level walking."""
MIN_HELDOUT_ACCURACY = 0.90
"""Bound on the accuracy over every step of the short Older rollout (measured 0.997 with the shipped file)."""
WRAP_STEPS = 150


@pytest.fixture(scope="module")
def shipped() -> IntentEstimator:
    return IntentEstimator.load_shipped()


@pytest.fixture(scope="module")
def heldout_rollout() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Zero-torque observations (T, 30) and true intent indices (T,) of a held-out user, by terrain."""
    out = {}
    for terrain, steps in HELDOUT_STEPS.items():
        env = gym.make(env_id(terrain, HELDOUT_USER), max_episode_steps=steps)
        obs, info = env.reset(seed=7)
        observations, labels = [obs], [INTENTS.index(info["intent"])]
        for _ in range(steps - 1):
            obs, _, terminated, _, info = env.step(np.zeros(2))
            assert not terminated, "the held-out walker fell under zero torque"
            observations.append(obs)
            labels.append(INTENTS.index(info["intent"]))
        env.close()
        out[terrain] = (np.asarray(observations), np.asarray(labels))
    return out


def _online(est: IntentEstimator, observations: np.ndarray) -> np.ndarray:
    est.reset()
    return np.array([est.update(o) for o in observations])


# ---------------------------------------------------------------------------- shipped file
def test_shipped_file_is_small_and_trained_on_training_users_only() -> None:
    path = card_file(DEFAULT_FILE)
    assert path.stat().st_size < MAX_FILE_BYTES
    meta = json.loads(card_file(DEFAULT_METADATA_FILE).read_text())
    assert tuple(meta["training_users"]) == users_in_split("train")
    assert not set(meta["training_users"]) & set(users_in_split("heldout"))
    assert set(meta["heldout_evaluation"]["users"]) == set(users_in_split("heldout"))


def test_shipped_estimator_outputs_probabilities(shipped: IntentEstimator, heldout_rollout) -> None:
    obs, _ = heldout_rollout["flat"]
    probs = _online(shipped, obs[:300])
    assert probs.shape == (300, len(INTENTS))
    assert np.all(probs >= 0.0)
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-12)
    assert shipped.intent in INTENTS
    assert shipped.intent_index == int(np.argmax(probs[-1]))


def test_context_slice_is_ignored(shipped: IntentEstimator, heldout_rollout) -> None:
    obs, _ = heldout_rollout["flat"]
    poisoned = obs[:200].copy()
    poisoned[:, 26:30] = np.eye(4, dtype=np.float32)[np.arange(200) % 4]
    np.testing.assert_array_equal(_online(shipped, obs[:200]), _online(shipped, poisoned))


def test_heldout_accuracy_on_stairs_and_flat(shipped: IntentEstimator, heldout_rollout) -> None:
    cm = np.zeros((4, 4), dtype=np.int64)
    for obs, labels in heldout_rollout.values():
        cm += confusion_matrix(labels, np.argmax(_online(shipped, obs), axis=1))
    assert set(np.flatnonzero(cm.sum(axis=1))) == {INTENTS.index("walk"), INTENTS.index("climb")}
    accuracy = np.trace(cm) / cm.sum()
    assert accuracy > MIN_HELDOUT_ACCURACY, f"accuracy {accuracy:.3f}; confusion\n{cm}"
    assert balanced_accuracy(cm) > MIN_HELDOUT_ACCURACY


def test_leg_sorted_model_cannot_tell_the_legs_apart(shipped: IntentEstimator, heldout_rollout) -> None:
    assert shipped.model.leg_sorted
    obs, _ = heldout_rollout["stairs"]
    mirror = np.r_[6:12, 0:6, 13, 12, 15, 14, 20:24, 16:20, 25, 24, 26:30]  # swap left and right
    np.testing.assert_allclose(shipped.predict_proba(obs[:, mirror]), shipped.predict_proba(obs), atol=1e-12)


def test_online_equals_batch(shipped: IntentEstimator, heldout_rollout) -> None:
    obs, _ = heldout_rollout["stairs"]
    np.testing.assert_allclose(_online(shipped, obs), shipped.predict_proba(obs), atol=1e-9)


def test_window_features_incremental_matches_batch() -> None:
    rng = np.random.default_rng(3)
    obs = rng.normal(0.0, 1.0, (2300, 30)) * 5.0 + 9.8  # beyond the running sums' resynchronisation at 1000
    channels, window = (0, 5, 12, 24), 37
    online = WindowFeatures(channels, window)
    got = np.array([online.update(o) for o in obs])
    want = window_features(obs, channels, window)
    np.testing.assert_allclose(got, want, atol=1e-9)
    t = 500  # row t is the statistics of obs[t - window + 1 : t + 1]
    block = obs[t - window + 1: t + 1][:, channels]
    np.testing.assert_allclose(want[t], np.concatenate([block.mean(0), block.std(0), block.min(0), block.max(0)]))
    np.testing.assert_allclose(want[0, 4:8], 0.0)  # one sample: no spread


# ---------------------------------------------------------------------------- files
def test_save_load_round_trip(shipped: IntentEstimator, heldout_rollout, tmp_path) -> None:
    path = tmp_path / "copy.npz"
    shipped.save(path)
    again = IntentEstimator.load(path)
    obs, _ = heldout_rollout["stairs"]
    np.testing.assert_array_equal(_online(shipped, obs[:400]), _online(again, obs[:400]))


def test_wrong_files_raise_clear_errors(shipped: IntentEstimator, tmp_path) -> None:
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.zeros(3))
    with pytest.raises(IntentFileError, match="missing keys"):
        IntentEstimator.load(other)
    text = tmp_path / "text.npz"
    text.write_text("not a zip")
    with pytest.raises(IntentFileError, match="not an intent estimator"):
        IntentEstimator.load(text)
    with pytest.raises(IntentFileError, match="does not exist"):
        IntentEstimator.load(tmp_path / "absent.npz")
    good = tmp_path / "good.npz"
    save_model(shipped.model, good)
    arrays = dict(np.load(good))
    arrays["format_version"] = np.array(99)
    bad_version = tmp_path / "v99.npz"
    np.savez(bad_version, **arrays)
    with pytest.raises(IntentFileError, match="format_version 99"):
        load_model(bad_version)
    arrays = dict(np.load(good))
    arrays["w2"] = arrays["w2"][:, :3]
    bad_shape = tmp_path / "shape.npz"
    np.savez(bad_shape, **arrays)
    with pytest.raises(IntentFileError, match="w2 must have shape"):
        load_model(bad_shape)


# ---------------------------------------------------------------------------- wrapper
def _rollout(env: gym.Env, steps: int, seed: int) -> tuple[np.ndarray, list[str]]:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out, names = [obs], [info.get(INTENT_INFO_KEY, "")]
    for _ in range(steps):
        obs, _, _, _, info = env.step(rng.uniform(-0.2, 0.2, 2))
        out.append(obs)
        names.append(info.get(INTENT_INFO_KEY, ""))
    return np.asarray(out), names


@pytest.mark.parametrize("mode", ["probabilities", "onehot"])
def test_wrapper_fills_context_and_keeps_the_rest(shipped: IntentEstimator, mode: str) -> None:
    name = env_id("stairs", "P2")
    raw, _ = _rollout(gym.make(name), WRAP_STEPS, seed=11)
    wrapped, names = _rollout(make_with_intent(name, estimator=shipped, mode=mode), WRAP_STEPS, seed=11)
    assert wrapped.dtype == np.float32 and wrapped.shape == raw.shape
    np.testing.assert_array_equal(wrapped[:, :26], raw[:, :26])
    assert np.all(raw[:, 26:30] == 0.0)
    probs = _online(shipped, raw)
    if mode == "probabilities":
        np.testing.assert_allclose(wrapped[:, 26:30], probs.astype(np.float32))
    else:
        np.testing.assert_array_equal(wrapped[:, 26:30], np.eye(4, dtype=np.float32)[np.argmax(probs, axis=1)])
    assert names == [INTENTS[i] for i in np.argmax(probs, axis=1)]


def test_wrapper_resets_estimator_and_is_deterministic(shipped: IntentEstimator) -> None:
    env = make_with_intent(env_id("flat", "P3"), estimator=shipped)
    first, _ = _rollout(env, WRAP_STEPS, seed=5)
    second, _ = _rollout(env, WRAP_STEPS, seed=5)  # same env: the window must start empty again
    fresh, _ = _rollout(make_with_intent(env_id("flat", "P3")), WRAP_STEPS, seed=5)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(first, fresh)


def test_wrapper_refuses_oracle_context_and_bad_mode() -> None:
    with pytest.raises(ValueError, match="context='none'"):
        make_with_intent(env_id("flat", "P1"), context="oracle")
    with pytest.raises(ValueError, match="context='none'"):
        IntentContext(gym.make(env_id("flat", "P1"), context="oracle"))
    with pytest.raises(ValueError, match="probabilities, onehot"):
        make_with_intent(env_id("flat", "P1"), mode="softmax")
