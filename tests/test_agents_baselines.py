"""The non-learning baselines: timing profile, hip-encoder phase estimator, Static and RuleBased."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import olive_bench  # noqa: F401 - registers the environments
from olive_bench.agents.base import Agent, AgentContext
from olive_bench.agents.cards import build_agent
from olive_bench.agents.phase import HipPhaseEstimator, phase_error
from olive_bench.agents.profiles import periodic_harmonics, profile_value, timing_profile
from olive_bench.agents.rule_based import RuleBased
from olive_bench.agents.static import Static

FLAT_PHASE_RMSE_BOUND = 0.04
"""Phase RMSE bound on 15 s of flat walking (fraction of the cycle); measured 0.8 % (P1) and 2.3 % (P4)
over 60 s by benchmarks/measure_modes.py."""


def make(terrain: str, user: str = "P1", **kwargs: object) -> tuple[gym.Env, AgentContext]:
    env_id = f"olive_bench/HipExo-{terrain.capitalize()}-{user}-v0"
    env = gym.make(env_id, **kwargs)
    return env, AgentContext.from_env(env.unwrapped, env_id)


def closed_loop(agent: Agent, steps: int, seed: int = 0, terrain: str = "flat") -> np.ndarray:
    env, ctx = make(terrain)
    agent.reset(seed, ctx)
    obs, _ = env.reset(seed=seed)
    actions = []
    for _ in range(steps):
        a = agent.act(obs)
        actions.append(a)
        obs, *_ = env.step(a)
    env.close()
    return np.array(actions)


@pytest.fixture(scope="module")
def flat_rollout() -> tuple[np.ndarray, np.ndarray]:
    """15 s of zero-torque flat walking of P1: observations (1500, 30) and true phase (1500, 2)."""
    env, _ = make("flat")
    obs, _ = env.reset(seed=3)
    observations, phases = [], []
    for _ in range(1500):
        obs, _, _, _, info = env.step(np.zeros(2))
        observations.append(obs)
        phases.append(info["gait_phase"])
    env.close()
    return np.array(observations), np.array(phases)


# ---------------------------------------------------------------------------- profile
def test_profile_has_zero_slope_at_its_ends_and_its_peak() -> None:
    onset, peak, end, h = 0.2, 0.4, 0.7, 0.8
    eps = 1e-6
    for t in (onset, peak, end):
        left, right = timing_profile(np.array([t - eps, t + eps]), onset, peak, end, h)
        assert abs(right - left) / (2 * eps) < 1e-3
    assert timing_profile(np.array([peak]), onset, peak, end, h)[0] == pytest.approx(h)
    assert timing_profile(np.array([onset, end, 0.9]), onset, peak, end, h) == pytest.approx([0, 0, 0])


def test_profile_wraps_through_heel_strike() -> None:
    phase = np.array([0.85, 0.95, 0.0, 0.1, 0.2, 0.3, 0.5])
    out = timing_profile(phase, 0.9, 0.1, 0.3, -1.0)
    assert out[0] == 0.0 and out[-1] == 0.0 and out[5] == 0.0
    assert out[3] == pytest.approx(-1.0)
    assert -1.0 < out[1] < 0.0 and -1.0 < out[2] < out[1]  # rising in magnitude towards the peak
    assert out[4] == pytest.approx(-0.5)  # half-way down the symmetric fall
    scalar = [profile_value(float(p), 0.9, 0.1, 0.3, -1.0) for p in phase]
    assert scalar == pytest.approx(out.tolist())


@pytest.mark.parametrize("times", [(0.4, 0.2, 0.7), (0.2, 0.7, 0.4), (0.3, 0.3, 0.6)])
def test_profile_rejects_bad_ordering(times: tuple[float, float, float]) -> None:
    with pytest.raises(ValueError, match="onset < peak < end"):
        timing_profile(np.zeros(3), *times, 1.0)


# ---------------------------------------------------------------------------- phase estimator
def test_phase_estimator_tracks_flat_walking(flat_rollout: tuple[np.ndarray, np.ndarray]) -> None:
    observations, truth = flat_rollout
    est = HipPhaseEstimator()
    estimates = np.array([est.update(o).copy() for o in observations])
    assert est.valid.all()
    err = phase_error(estimates[300:], truth[300:])
    assert float(np.sqrt(np.mean(err**2))) < FLAT_PHASE_RMSE_BOUND
    assert 0.9 < est.period_s[0] < 1.2  # DOMAIN.md stride time 0.99 s


def test_phase_estimator_uses_only_the_hip_angles(flat_rollout: tuple[np.ndarray, np.ndarray]) -> None:
    observations, _ = flat_rollout
    scrambled = observations.copy()
    scrambled[:, :12] = 7.0
    scrambled[:, 14:] = -3.0
    a, b = HipPhaseEstimator(), HipPhaseEstimator()
    for o, s in zip(observations[:400], scrambled[:400]):
        np.testing.assert_array_equal(a.update(o), b.update(s))


def test_phase_error_is_circular() -> None:
    assert phase_error(0.02, 0.98) == pytest.approx(0.04)
    assert phase_error(0.98, 0.02) == pytest.approx(-0.04)


# ---------------------------------------------------------------------------- agents
@pytest.mark.parametrize("cls", [Static, RuleBased])
def test_agent_protocol_bounds_and_determinism(cls: type) -> None:
    agent = cls()
    assert isinstance(agent, Agent)
    first = closed_loop(agent, 300, seed=5)
    second = closed_loop(cls(), 300, seed=5)
    assert first.dtype == np.float32 and first.shape == (300, 2)
    assert np.all(np.abs(first) <= 1.0)
    np.testing.assert_array_equal(first, second)
    assert np.abs(first[150:]).max() > 0.2  # it assists once the phase is locked


@pytest.mark.parametrize("card, cls", [("static", Static), ("rule-based", RuleBased)])
def test_cards_build_and_checkpoints_round_trip(card: str, cls: type, tmp_path, flat_rollout) -> None:
    agent = build_agent(card)
    assert isinstance(agent, cls) and agent.name == card
    path = tmp_path / "ckpt.json"
    agent.save(path)
    other = cls(**({"flexion_torque": 0.1} if cls is Static else {"walk_torque": 0.1}))
    other.name = card
    other.load(path)
    assert other.params == agent.params
    observations, _ = flat_rollout
    ctx = make("flat")[1]
    agent.reset(0, ctx)
    other.reset(0, ctx)
    acts = [(agent.act(o), other.act(o)) for o in observations[:400]]
    np.testing.assert_array_equal(np.array([a for a, _ in acts]), np.array([b for _, b in acts]))


def test_rule_based_detects_stairs_within_a_few_strides() -> None:
    agent = RuleBased()
    env, ctx = make("stairs")
    agent.reset(0, ctx)
    obs, info = env.reset(seed=0)
    strides_on_stairs, prev_phase = None, info["gait_phase"][0]
    for _ in range(1500):
        obs, _, _, _, info = env.step(agent.act(obs))
        if info["terrain"] == "stairs_up" and strides_on_stairs is None:
            strides_on_stairs = 0
        if strides_on_stairs is not None and info["gait_phase"][0] < prev_phase - 0.5:
            strides_on_stairs += 1
        prev_phase = info["gait_phase"][0]
        if agent.mode == "climb":
            break
    env.close()
    assert agent.mode == "climb"
    assert strides_on_stairs is not None and strides_on_stairs <= agent.params["confirm_strides"] + 2


def test_rule_based_follows_the_context_slice() -> None:
    agent = RuleBased()
    env, ctx = make("slope", context="oracle")
    agent.reset(0, ctx)
    obs, info = env.reset(seed=0)
    modes, intents = [], []
    for _ in range(700):
        obs, _, _, _, info = env.step(agent.act(obs))
        intents.append(info["intent"])
        modes.append(agent.mode)
    env.close()
    assert "slope" in intents
    assert modes[1:] == intents[:-1]  # the mode is the intent of the observation it acted on


@pytest.mark.parametrize("cls, kwargs, message", [
    (Static, {"flexion_torque": 1.5}, r"\[0, 1\]"),
    (Static, {"extension_onset": 1.2}, r"\[0, 1\)"),
    (Static, {"flexion_peak": 0.3}, "onset < peak < end"),
    (Static, {"bogus": 1.0}, "valid:"),
    (RuleBased, {"climb_torque": -2.0}, r"\[-1, 1\]"),
    (RuleBased, {"confirm_strides": 0}, r"\[1, 20\]"),
    (RuleBased, {"uneven_vibration_n": -5.0}, r"\[0, 2000\]"),
])
def test_bad_constructor_values_raise(cls: type, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


def test_periodic_harmonics_keeps_low_harmonics_and_drops_a_spike() -> None:
    phase = np.arange(50) / 50
    smooth = 2.0 + np.sin(2 * np.pi * phase) + 0.5 * np.cos(2 * np.pi * 3 * phase)
    spiky = smooth.copy()
    spiky[5] += 10.0
    assert periodic_harmonics(smooth, 3) == pytest.approx(smooth, abs=1e-12)
    assert periodic_harmonics(spiky, 3).max() < smooth.max() + 1.5  # the one-bin spike is spread thin
    assert periodic_harmonics(spiky, 0) == pytest.approx(np.full(50, spiky.mean()))
    with pytest.raises(ValueError, match=r"harmonics must be in \[0, 25\]"):
        periodic_harmonics(smooth, 26)


@pytest.mark.parametrize("hip_max, hip_range, vibration, mode", [
    (49.9, 40.3, 44.7, "climb"),  # stairs down on 9d11c22 (measure_modes.py means): v1 read it as walk
    (72.5, 62.2, 21.6, "climb"),  # stairs up
    (35.8, 31.0, 45.8, "slope"),  # slope down: flexed throughout, but the swing stays below 43 deg
    (57.4, 60.7, 25.3, "slope"),  # slope up: the hip extends past 5 deg
    (42.9, 50.0, 35.5, "walk"),
    (44.6, 53.1, 82.4, "uneven"),
])
def test_rule_based_classifies_each_terrains_mean_stride(hip_max, hip_range, vibration, mode) -> None:
    """The per-terrain mean strides of ``benchmarks/measure_modes.py`` (P1 and P4, zero torque) fall on
    their own side of every threshold, the stair descent by ``climb_down_hip_max_deg`` (version 2)."""
    assert RuleBased().classify(hip_max, hip_range, vibration) == mode
