"""Wrappers over the HipExo environments.

``IntentContext`` fills the observation's context slice (indices 26-29: walk, climb, slope, uneven)
with the estimate of the shipped intent estimator (``olive_bench.agents.intent``), so that a
controller written for ``context="oracle"`` can run on what a real device could sense::

    env = make_with_intent("olive_bench/HipExo-Course-P1-v0")                 # probabilities
    env = make_with_intent("olive_bench/HipExo-Course-P1-v0", mode="onehot")  # one-hot of the argmax

The estimator is imported when a wrapper is built (environments do not import agents at module level).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

if TYPE_CHECKING:
    from olive_bench.agents.intent import IntentEstimator

CONTEXT_SLICE = slice(26, 30)
"""Observation indices of the intent context (walk, climb, slope, uneven)."""
INTENT_OUTPUT_MODES = ("probabilities", "onehot")
"""What ``IntentContext`` writes: the four class probabilities, or the one-hot of the most probable class."""
INTENT_INFO_KEY = "intent_estimate"
"""``info`` key holding the estimated intent's name ("walk", "climb", "slope" or "uneven")."""


class IntentContext(gym.ObservationWrapper[np.ndarray, np.ndarray, np.ndarray]):
    """Writes the intent estimator's output into the observation's context slice 26-29.

    Every observation (from ``reset`` and each ``step``) is passed to the estimator's ``update``; the
    wrapped observation is a float32 copy with indices 26-29 replaced and the other 26 values unchanged.
    The estimator is reset before the environment resets, so every session starts with an empty window.
    ``info["intent_estimate"]`` names the most probable class. The observation space is unchanged
    (probabilities and one-hots both lie on the context slice's bounds [0, 1]).

    Args:
        env: a HipExo environment made with ``context="none"`` (``"oracle"`` raises ``ValueError``: the
            slice already holds the ground truth, and overwriting it would hide a configuration error).
        estimator: the estimator to run; None loads the shipped ``agents/intent_estimator.npz``.
        mode: "probabilities" (default; the four probabilities, summing to 1) or "onehot" (1 at the
            most probable class, 0 elsewhere, the format of the oracle context).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], estimator: IntentEstimator | None = None,
                 *, mode: str = "probabilities") -> None:
        if mode not in INTENT_OUTPUT_MODES:
            raise ValueError(f"mode must be one of {', '.join(INTENT_OUTPUT_MODES)}; got {mode!r}")
        context = getattr(env.unwrapped, "context", None)
        if context is None:
            raise ValueError(f"IntentContext wraps HipExo environments (with a 'context' argument); "
                             f"got {type(env.unwrapped).__name__}")
        if context != "none":
            raise ValueError(f"IntentContext needs an environment made with context='none'; this one has "
                             f"context={context!r}, whose slice 26-29 already holds the true intent. Make it "
                             f"with context='none' (the default) to use the estimator instead")
        shape = getattr(env.observation_space, "shape", None)
        if shape != (30,):
            raise ValueError(f"IntentContext expects observations of shape (30,); got {shape}")
        super().__init__(env)
        if estimator is None:
            from olive_bench.agents.intent import IntentEstimator

            estimator = IntentEstimator.load_shipped()
        self.estimator = estimator
        self.mode = mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the estimator, then the environment; returns the wrapped first observation."""
        self.estimator.reset()
        obs, info = self.env.reset(seed=seed, options=options)
        wrapped = self.observation(obs)
        return wrapped, {**info, INTENT_INFO_KEY: self.estimator.intent}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step the environment and wrap its observation; adds ``info["intent_estimate"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        wrapped = self.observation(obs)
        return wrapped, float(reward), terminated, truncated, {**info, INTENT_INFO_KEY: self.estimator.intent}

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """Update the estimator with ``observation`` (30,) and return a copy with slice 26-29 filled."""
        probs = self.estimator.update(observation)
        out = np.array(observation, dtype=np.float32, copy=True)
        if self.mode == "onehot":
            out[CONTEXT_SLICE] = 0.0
            out[CONTEXT_SLICE.start + int(np.argmax(probs))] = 1.0
        else:
            out[CONTEXT_SLICE] = probs
        return out


def make_with_intent(env_id: str, *, estimator: IntentEstimator | None = None, mode: str = "probabilities",
                     **kwargs: Any) -> IntentContext:
    """``gymnasium.make(env_id, **kwargs)`` wrapped in :class:`IntentContext` (see it for the arguments).

    ``kwargs`` go to ``gymnasium.make`` (for example ``max_episode_steps``); ``context="oracle"`` raises.
    """
    import olive_bench  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **kwargs)
    try:
        return IntentContext(env, estimator, mode=mode)
    except Exception:
        env.close()
        raise


__all__ = ["CONTEXT_SLICE", "INTENT_INFO_KEY", "INTENT_OUTPUT_MODES", "IntentContext", "make_with_intent"]
