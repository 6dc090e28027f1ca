"""An agent fed by the intent estimator: the context it sees, and the mode it follows."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from olive_bench.agents.base import AgentContext
from olive_bench.agents.cards import build_agent
from olive_bench.agents.with_intent import WithIntent


def test_rule_based_follows_the_estimated_climb_on_a_heldout_users_stairs() -> None:
    agent = build_agent("rule-based-intent")
    env = gym.make("olive_bench/HipExo-Stairs-Older-v0")
    obs, _ = env.reset(seed=3)
    agent.reset(0, AgentContext.from_env(env))
    agree = []
    for _ in range(2500):
        action = agent.act(obs)
        seen = agent._last
        assert seen[26:30].sum() == 1.0 and set(np.unique(seen[26:30])) == {0.0, 1.0}
        assert np.array_equal(seen[:26], obs[:26].astype(np.float32))
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        agree.append(agent.current_mode == info["intent"])
    # measured 0.98 for P1 (training user); bound with margin for a held-out user
    assert np.mean(agree[300:]) > 0.85


def test_bad_modes_and_privileged_inner_agents_are_refused() -> None:
    with pytest.raises(ValueError, match="mode must be one of onehot, probabilities"):
        WithIntent("rule-based", mode="soft")
    with pytest.raises(ValueError, match="unknown agent 'nobody'"):
        WithIntent("nobody")
