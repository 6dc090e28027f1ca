"""Give any agent an inferred context: the intent estimator fills the observation's context slice.

The agent-side counterpart of ``olive_bench.envs.wrappers.IntentContext``: the harness makes the
registered environment as it is, and this agent runs the shipped intent estimator
(``agents/intent_estimator.npz``, trained on the training users only) on every observation, writes
its one-hot (or probabilities) into observation 26-29 and hands the result to the inner agent. The
estimator's compute time counts in the agent's latency, as it would on the device.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from olive_bench.agents.base import AgentContext, Transition, check_observation

CONTEXT = slice(26, 30)
"""Observation indices of the context one-hot (walk, climb, slope, uneven)."""
MODES = ("onehot", "probabilities")


class WithIntent:
    """An inner agent (by card name) that sees the estimated intent in its context slice.

    Args:
        inner: Card name of the agent to wrap (it must not be privileged).
        mode: ``"onehot"`` (argmax of the estimate) or ``"probabilities"``.
    """

    privileged = False

    def __init__(self, inner: str, mode: str = "onehot") -> None:
        from olive_bench.agents.cards import build_agent
        from olive_bench.agents.intent import IntentEstimator

        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}; got {mode!r}")
        self.inner = build_agent(inner)
        if getattr(self.inner, "privileged", False):
            raise ValueError(f"agent {inner!r} is privileged; WithIntent wraps device-only agents")
        self.mode = mode
        self.estimator = IntentEstimator.load_shipped()
        self.name = f"{self.inner.name}+intent"
        self.version = "1"
        self._last = np.zeros(30, dtype=np.float32)

    def _with_context(self, observation: np.ndarray) -> np.ndarray:
        obs = check_observation(observation).astype(np.float32)
        probs = self.estimator.update(obs)
        if self.mode == "onehot":
            obs[CONTEXT] = 0.0
            obs[26 + int(np.argmax(probs))] = 1.0
        else:
            obs[CONTEXT] = probs
        return obs

    def reset(self, seed: int, context: AgentContext) -> None:
        self.estimator.reset()
        self.inner.reset(seed, context)

    def act(self, observation: np.ndarray) -> np.ndarray:
        self._last = self._with_context(observation)
        return self.inner.act(self._last)

    def observe(self, transition: Transition) -> None:
        # the next observation's context is filled on the next act; learners see the same estimate
        self.inner.observe(Transition(self._last, transition.action, transition.reward, transition.next_observation,
                                      transition.terminated, transition.truncated))

    def save(self, path: str | Path) -> None:
        self.inner.save(path)

    def load(self, path: str | Path) -> None:
        self.inner.load(path)

    @property
    def current_mode(self) -> Any:
        """The inner agent's mode, where it has one (``RuleBased.mode``)."""
        return getattr(self.inner, "mode", None)
