"""The one interface every controller implements, and the zero-torque reference agent.

The harness drives an agent through a session like this::

    agent.reset(seed, context)            # once per session
    action = agent.act(observation)       # every 10 ms control step
    agent.observe(Transition(...))        # after env.step, for online learners
    agent.save(path) / agent.load(path)   # checkpoints

An agent sees only the observation (30 floats, ``olive_bench.envs.hip_exo.OBSERVATION_LAYOUT``) and
the reward, never the ground truth in ``info``. An agent that needs privileged information (a
teacher) sets ``privileged = True``; the leaderboard refuses such agents.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

OBSERVATION_SIZE = 30
"""Length of the observation vector of every HipExo environment."""
ACTION_SIZE = 2
"""Left and right hip torque, each a fraction of the device limit on [-1, 1]."""


@dataclasses.dataclass(frozen=True)
class AgentContext:
    """What an agent may know about the environment before the session starts.

    Everything here is known to a real device: its own sensors and limits, not the user's body.
    """

    env_id: str
    """The registered Gymnasium ID of the session."""
    observation_slices: dict[str, slice]
    """Observation groups by name (``imu``, ``hip``, ``emg``, ``vibration``, ``context``)."""
    observation_names: tuple[str, ...]
    """Name of every observation element, in order (length 30)."""
    control_period_s: float
    """Time between two ``act`` calls (s); 0.01 for every HipExo environment."""
    torque_limit_nm: float
    """Device torque limit (Nm): an action of 1.0 commands this torque."""

    @classmethod
    def from_env(cls, env: Any, env_id: str | None = None) -> AgentContext:
        """The context of a made environment (wrapped or not)."""
        from olive_bench.envs.hip_exo import OBSERVATION_NAMES, OBSERVATION_SLICES
        from olive_bench.sim.simulator import CONTROL_PERIOD_S
        from olive_bench.specs import load_device

        name = env_id if env_id is not None else (env.spec.id if getattr(env, "spec", None) else "unregistered")
        return cls(env_id=name, observation_slices=dict(OBSERVATION_SLICES), observation_names=OBSERVATION_NAMES,
                   control_period_s=CONTROL_PERIOD_S, torque_limit_nm=load_device().torque_limit_nm)


@dataclasses.dataclass(frozen=True)
class Transition:
    """One control step as an online learner sees it."""

    observation: np.ndarray
    """Observation the action was chosen on, shape (30,)."""
    action: np.ndarray
    """Action the agent returned, shape (2,)."""
    reward: float
    """The environment's shaped reward for this step (sensor-based, on [0, 1])."""
    next_observation: np.ndarray
    """Observation after the step, shape (30,)."""
    terminated: bool
    """The session ended in a fall."""
    truncated: bool
    """The session ended by its length limit."""


@runtime_checkable
class Agent(Protocol):
    """Every controller the harness can run."""

    name: str
    """Short identifier, used in result files and leaderboards."""
    version: str
    """Version of the agent's code or parameters; bump it when behaviour changes."""
    privileged: bool
    """True when the agent uses information a real device could not sense (refused by leaderboards)."""

    def reset(self, seed: int, context: AgentContext) -> None:
        """Start a session. Learners keep what they learned unless the harness builds a new agent."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action for an observation of shape (30,): float32 array of shape (2,) on [-1, 1]."""

    def observe(self, transition: Transition) -> None:
        """Take in the step just made (a no-op for agents that do not learn online)."""

    def save(self, path: str | Path) -> None:
        """Write the agent's state to ``path`` (a file)."""

    def load(self, path: str | Path) -> None:
        """Restore the state written by :meth:`save`."""


class ParametricAgent:
    """Base for agents whose state is a small dict of parameters (no learning, JSON checkpoints).

    Subclasses set ``name`` and ``version``, keep their parameters in ``self.params`` (a JSON-serialisable
    dict) and implement :meth:`act`; :meth:`reset` stores the context and the seed.
    """

    name = "parametric"
    version = "0"
    privileged = False

    def __init__(self, **params: Any) -> None:
        self.params: dict[str, Any] = dict(params)
        self.context: AgentContext | None = None
        self.seed = 0

    def reset(self, seed: int, context: AgentContext) -> None:
        self.seed = int(seed)
        self.context = context

    def act(self, observation: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def observe(self, transition: Transition) -> None:
        return None

    def save(self, path: str | Path) -> None:
        state = {"name": self.name, "version": self.version, "params": self.params}
        Path(path).write_text(json.dumps(state, indent=2, sort_keys=True))

    def load(self, path: str | Path) -> None:
        state = json.loads(Path(path).read_text())
        if state.get("name") != self.name:
            raise ValueError(f"{path} holds a checkpoint of agent {state.get('name')!r}, not {self.name!r}")
        self.params = dict(state["params"])


class Unassisted(ParametricAgent):
    """Zero torque: the reference every effort reduction is measured against (the device worn, passive)."""

    name = "unassisted"
    version = "1"

    def act(self, observation: np.ndarray) -> np.ndarray:
        return np.zeros(ACTION_SIZE, dtype=np.float32)


def merge_params(defaults: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` updated with ``given``; a key not in ``defaults`` raises ``ValueError`` naming the valid ones."""
    unknown = set(given) - set(defaults)
    if unknown:
        raise ValueError(f"unknown parameters {sorted(unknown)}; valid: {', '.join(defaults)}")
    return {**defaults, **given}


def check_observation(observation: np.ndarray) -> np.ndarray:
    """The observation as a float64 array of shape (30,); anything else raises ``ValueError``."""
    obs = np.asarray(observation, dtype=np.float64)
    if obs.shape != (OBSERVATION_SIZE,):
        raise ValueError(f"observation must have shape ({OBSERVATION_SIZE},); got shape {obs.shape}")
    return obs
