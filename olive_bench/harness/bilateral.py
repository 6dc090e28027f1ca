"""Run a pair of per-side agents on the PettingZoo environment and score them like any single agent.

``exo_left`` and ``exo_right`` of :class:`~olive_bench.envs.multi.HipExoParallelEnv` each see their own
19-value observation and command one hip. :class:`SidePair` holds one agent per side;
:class:`HalfAgent` turns any single-agent controller into a per-side one (it rebuilds the 30-value
observation from what its side sees, the other side's IMU, EMG and vibration left at zero, and keeps
its own side's torque). :func:`run_bilateral` walks the sessions of a per-side pair through the same
session loop and metrics as :func:`olive_bench.harness.runner.run`, so the records compare directly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from olive_bench.agents.base import OBSERVATION_SIZE, AgentContext, Transition

SIDES = ("exo_left", "exo_right")


class ParallelAsSession:
    """The Gymnasium-style ``reset``/``step`` view of a parallel env that the session loop drives.

    Observations and actions are dicts keyed by agent; the reward and ``info`` are ``exo_left``'s
    (both exoskeleton agents share the same reward and ground truth).
    """

    def __init__(self, parallel: Any) -> None:
        self.parallel = parallel

    @property
    def unwrapped(self) -> ParallelAsSession:
        return self

    @property
    def sim(self) -> Any:
        return self.parallel.sim

    def reset(self, seed: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, infos = self.parallel.reset(seed=seed)
        return obs, infos[SIDES[0]]

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.parallel.step(actions)
        return (obs, rewards[SIDES[0]], any(terminations.values()), any(truncations.values()), infos[SIDES[0]])

    def close(self) -> None:
        self.parallel.close()


class HalfAgent:
    """One side of a single-agent controller: it acts on its side's 19-value observation.

    The 30-value observation is rebuilt from the side's view (own IMU, hip, EMG, vibration; both hip
    encoders; context); the other side's IMU, EMG and vibration are zeros, as this side cannot sense
    them. A controller that reads only the hip encoders (``Static``) behaves exactly as it does on
    the single-agent environment.
    """

    privileged = False

    def __init__(self, agent: Any, side: str) -> None:
        from olive_bench.envs.multi import AGENT_OBSERVATION_INDICES

        if side not in SIDES:
            raise ValueError(f"side must be one of {', '.join(SIDES)}; got {side!r}")
        self.agent, self.side = agent, side
        self._index = AGENT_OBSERVATION_INDICES[side]
        self._column = SIDES.index(side)
        self.name = f"{agent.name}[{side}]"
        self.version = agent.version

    def full_observation(self, side_obs: np.ndarray) -> np.ndarray:
        """The 30-value observation this side can reconstruct, shape (30,)."""
        full = np.zeros(OBSERVATION_SIZE, dtype=np.float32)
        full[self._index] = side_obs
        return full

    def reset(self, seed: int, context: AgentContext) -> None:
        self.agent.reset(seed, context)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(self.agent.act(self.full_observation(observation)), dtype=np.float32)[self._column:self._column + 1]

    def observe(self, transition: Transition) -> None:
        # an online learner on one side learns from its own command alone; the other side's stays zero
        action = np.zeros(2, dtype=np.float32)
        action[self._column] = np.asarray(transition.action).reshape(-1)[0]
        self.agent.observe(Transition(self.full_observation(transition.observation), action, transition.reward,
                                      self.full_observation(transition.next_observation), transition.terminated,
                                      transition.truncated))

    def save(self, path: Any) -> None:
        self.agent.save(path)

    def load(self, path: Any) -> None:
        self.agent.load(path)


class SidePair:
    """Two per-side agents seen by the session loop as one agent acting on dict observations."""

    privileged = False
    version = "1"

    def __init__(self, left: Any, right: Any) -> None:
        self.left, self.right = left, right
        self.name = f"{left.name}+{right.name}"

    def reset(self, seed: int, context: AgentContext) -> None:
        self.left.reset(seed, context)
        self.right.reset(seed, context)

    def act(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {SIDES[0]: self.left.act(observation[SIDES[0]]), SIDES[1]: self.right.act(observation[SIDES[1]])}

    def observe(self, transition: Transition) -> None:
        for side, agent in zip(SIDES, (self.left, self.right), strict=True):
            agent.observe(Transition(transition.observation[side], transition.action[side], transition.reward,
                                     transition.next_observation[side], transition.terminated, transition.truncated))

    def save(self, path: Any) -> None:
        raise NotImplementedError("save each side's agent on its own")

    def load(self, path: Any) -> None:
        raise NotImplementedError("load each side's agent on its own")


def halves(card_name: str, agents_folder: str | None = None) -> SidePair:
    """A pair of two halves of the same agent card, each built fresh (they share nothing)."""
    from olive_bench.agents.cards import build_agent

    return SidePair(HalfAgent(build_agent(card_name, agents_folder), SIDES[0]),
                    HalfAgent(build_agent(card_name, agents_folder), SIDES[1]))


def run_bilateral(env_id: str, pair: SidePair, env_seeds: list[int], agent_seeds: list[int], walking_steps: int,
                  max_control_steps: int | None = None) -> list[dict[str, Any]]:
    """Walk one session per seed with a per-side pair on the parallel env; the session records.

    The records have the fields of the single-agent runner's sessions, so the same scoring applies.
    With the seeds of a :class:`~olive_bench.harness.protocol.RunSpec` (``spec.env_seed(s)``,
    ``spec.agent_seed(s)``) the pair meets the same sessions as single agents and the unassisted
    reference of that spec.
    """
    from olive_bench.envs.multi import make_parallel
    from olive_bench.harness.protocol import SECONDS_PER_WALKING_STEP_CAP
    from olive_bench.harness.session import CONTROL_HZ, run_session

    if len(env_seeds) != len(agent_seeds):
        raise ValueError(f"one agent seed per env seed: got {len(env_seeds)} and {len(agent_seeds)}")
    limit = max_control_steps or int(walking_steps * SECONDS_PER_WALKING_STEP_CAP * CONTROL_HZ)
    env = ParallelAsSession(make_parallel(env_id, max_cycles=limit))
    try:
        context = AgentContext.from_env(None, env_id)
        return [{"session": s, **run_session(env, pair, context, es, ag, walking_steps, limit)}
                for s, (es, ag) in enumerate(zip(env_seeds, agent_seeds, strict=True))]
    finally:
        env.close()
