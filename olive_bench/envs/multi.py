"""PettingZoo front-end: decentralised bilateral control, optionally with the simulated user as an agent.

``HipExoParallelEnv`` runs the same simulator as the single-agent ``HipExoEnv`` (it wraps one
instance) and splits it into agents that act at the same 100 Hz control step:

* ``exo_left`` and ``exo_right`` each command one hip actuator, ``Box(-1, 1, (1,), float32)``, the
  torque as a fraction of the 15 Nm limit (positive flexes the hip). The two commands form the
  single-agent action ``[left, right]`` and pass the same safety layer.
* ``human`` (only with ``with_human=True``), for co-adaptation studies: ``Box(0, 1, (1,), float32)``
  sets how much the simulated user relies on the assistance they feel, by scaling the rate at which
  their motor memory learns to expect it (``MotorMemory.adapt``):
  ``adaptation_rate = base_rate * 2 * action``. 0 = never relies on the help (keeps producing all
  of their own torque), 0.5 = the user's own rate (``adaptation_rate`` of the user's spec, what the
  single-agent env uses), 1 = learns twice as fast. Values outside [0, 1] are clipped.

## Exoskeleton agents' observation, ``Box((19,), float32)``
Each side sees only its own sensors plus the shared pelvis-level signal (the other hip's encoder, as
both encoders sit on the pelvis frame) and the context. The layout is the same for both sides, so
one index means the same role for ``exo_left`` and ``exo_right`` (``EXO_OBSERVATION_LAYOUT``,
``EXO_OBSERVATION_SLICES``); ``AGENT_OBSERVATION_NAMES[agent]`` names the single-agent element each
entry is copied from and ``AGENT_OBSERVATION_INDICES[agent]`` is its index into the 30-vector:

| index | group | content | exo_left takes | exo_right takes |
|---|---|---|---|---|
| 0-5 | imu | own thigh IMU accelerometer x, y, z, gyroscope x, y, z | 0-5 | 6-11 |
| 6 | hip | own hip angle (rad) | 12 | 13 |
| 7 | hip | own hip velocity (rad/s) | 14 | 15 |
| 8-11 | emg | own gluteus maximus, rectus femoris, biceps femoris, vastus lateralis (MVC) | 16-19 | 20-23 |
| 12 | vibration | own strut vibration RMS (N) | 24 | 25 |
| 13 | pelvis | other side's hip angle (rad) | 13 | 12 |
| 14 | pelvis | other side's hip velocity (rad/s) | 15 | 14 |
| 15-18 | context | intent one-hot walk, climb, slope, uneven (zeros unless ``context="oracle"``) | 26-29 | 26-29 |

Bounds are the single-agent bounds of the same elements.

## Human agent's observation, ``Box((7,), float32)`` (``HUMAN_OBSERVATION_LAYOUT``)
| index | name | content |
|---|---|---|
| 0-1 | felt_exo_torque_left/right | exoskeleton torque the user feels (``info["exo_torque"]``) / 15 Nm, clipped to [-1, 1] |
| 2-3 | emg_mean_left/right | the user's own mean EMG of each leg's four muscles (MVC, as measured) |
| 4-6 | emg_decrease, effort_proxy, stability | the sensor-only reward terms (``info["reward_terms"]``) on [0, 1] |

No metabolic rate (ground truth) reaches any agent.

## Rewards
The exoskeleton agents share the single-agent env's shaped reward (the same number for both). The
human gets ``clip(1 - mean(EMG), 0, 1)``, the mean over all eight measured EMG channels (MVC).

## Episode end
A fall terminates every agent; ``max_cycles`` steps (default 6000, the registered time limit)
truncate every agent. Then ``agents`` is empty until the next ``reset``; ``step`` with no live agent
returns five empty dicts. Every agent's ``info`` is the single-agent env's ground-truth ``info``.

## Seeding
``reset(seed=...)`` seeds the wrapped env: the same seed and actions give identical trajectories.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

try:
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError('olive_bench.envs.multi needs PettingZoo: pip install "olive-bench[marl]"') from exc

from olive_bench.envs.hip_exo import (
    DEFAULT_REWARD_WEIGHTS,
    OBSERVATION_LAYOUT,
    OBSERVATION_NAMES,
    OBSERVATION_SLICES,
    HipExoEnv,
)
from olive_bench.envs.registration import MAX_EPISODE_STEPS, NAMESPACE, VERSION, register_all, users_in_split
from olive_bench.envs.registration import env_id as _env_id
from olive_bench.specs import load_device, terrain_names, user_names

EXO_LEFT, EXO_RIGHT, HUMAN = "exo_left", "exo_right", "human"
EXO_AGENTS = (EXO_LEFT, EXO_RIGHT)

_SINGLE = {name: i for i, name in enumerate(OBSERVATION_NAMES)}
_MUSCLES = ("gluteus_maximus", "rectus_femoris", "biceps_femoris", "vastus_lateralis")


def _exo_source_names(own: str, other: str) -> tuple[str, ...]:
    return (
        tuple(f"imu_{own}_{kind}_{axis}" for kind in ("acc", "gyro") for axis in "xyz")
        + (f"hip_angle_{own}", f"hip_velocity_{own}")
        + tuple(f"emg_{own}_{m}" for m in _MUSCLES)
        + (f"vibration_{own}", f"hip_angle_{other}", f"hip_velocity_{other}")
        + tuple(n for n in OBSERVATION_NAMES if n.startswith("context_"))
    )


EXO_OBSERVATION_LAYOUT: tuple[tuple[str, str, str], ...] = tuple(
    [(f"own_imu_{kind}_{axis}", "imu", "m/s^2" if kind == "acc" else "rad/s")
     for kind in ("acc", "gyro") for axis in "xyz"]
    + [("own_hip_angle", "hip", "rad"), ("own_hip_velocity", "hip", "rad/s")]
    + [(f"own_emg_{m}", "emg", "MVC") for m in _MUSCLES]
    + [("own_vibration", "vibration", "N")]
    + [("other_hip_angle", "pelvis", "rad"), ("other_hip_velocity", "pelvis", "rad/s")]
    + [(n, "context", "1") for n, g, _ in OBSERVATION_LAYOUT if g == "context"]
)
"""(role name, group, unit) of every element of an exoskeleton agent's observation, in order."""
EXO_OBSERVATION_NAMES: tuple[str, ...] = tuple(n for n, _, _ in EXO_OBSERVATION_LAYOUT)
EXO_OBSERVATION_SLICES: dict[str, slice] = {
    "imu": slice(0, 6), "hip": slice(6, 8), "emg": slice(8, 12), "vibration": slice(12, 13),
    "pelvis": slice(13, 15), "context": slice(15, 19),
}
"""Groups of an exoskeleton agent's observation (the same for both sides)."""

HUMAN_OBSERVATION_LAYOUT: tuple[tuple[str, str, str], ...] = (
    ("felt_exo_torque_left", "felt", "fraction of the torque limit"),
    ("felt_exo_torque_right", "felt", "fraction of the torque limit"),
    ("emg_mean_left", "emg", "MVC"),
    ("emg_mean_right", "emg", "MVC"),
    ("emg_decrease", "summary", "1"),
    ("effort_proxy", "summary", "1"),
    ("stability", "summary", "1"),
)
"""(name, group, unit) of every element of the human agent's observation, in order."""
HUMAN_OBSERVATION_NAMES: tuple[str, ...] = tuple(n for n, _, _ in HUMAN_OBSERVATION_LAYOUT)
HUMAN_OBSERVATION_SLICES: dict[str, slice] = {"felt": slice(0, 2), "emg": slice(2, 4), "summary": slice(4, 7)}
"""Groups of the human agent's observation."""

AGENT_OBSERVATION_INDICES: dict[str, np.ndarray] = {
    EXO_LEFT: np.array([_SINGLE[n] for n in _exo_source_names("left", "right")]),
    EXO_RIGHT: np.array([_SINGLE[n] for n in _exo_source_names("right", "left")]),
}
"""Index into the single-agent 30-vector of every element of each exoskeleton agent's observation."""
AGENT_OBSERVATION_NAMES: dict[str, tuple[str, ...]] = {
    EXO_LEFT: _exo_source_names("left", "right"),
    EXO_RIGHT: _exo_source_names("right", "left"),
    HUMAN: HUMAN_OBSERVATION_NAMES,
}
"""Name of every observation element of each agent (single-agent names for the exoskeleton agents)."""

_EMG = OBSERVATION_SLICES["emg"]
_EMG_LEFT, _EMG_RIGHT = slice(_EMG.start, _EMG.start + 4), slice(_EMG.start + 4, _EMG.stop)
_HUMAN_LOW = np.array([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
_HUMAN_HIGH = np.array([1.0, 1.0, 5.0, 5.0, 1.0, 1.0, 1.0], dtype=np.float32)
_ID_PATTERN = re.compile(rf"^{NAMESPACE}/HipExo-([A-Za-z]+)(?:-([A-Za-z0-9]+))?-v(\d+)$")


class HipExoParallelEnv(ParallelEnv):
    """Bilateral hip exoskeleton as two decentralised agents (and optionally the user); see the module doc.

    Arguments: ``user``, ``terrain``, ``population``, ``context``, ``reward_weights`` and
    ``render_mode`` as for ``HipExoEnv`` (the same errors for bad values); ``with_human`` adds the
    ``human`` agent; ``max_cycles`` (positive int, default 6000) is the time limit in control steps.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"], "render_fps": 50, "name": "olive_bench_hip_exo_parallel_v0",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        user: str = "P1",
        terrain: str = "flat",
        *,
        with_human: bool = False,
        max_cycles: int = MAX_EPISODE_STEPS,
        population: tuple[str, ...] | None = None,
        context: str = "none",
        reward_weights: tuple[float, float, float] = DEFAULT_REWARD_WEIGHTS,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1:
            raise ValueError(f"max_cycles must be a positive integer; got {max_cycles!r}")
        self.env = HipExoEnv(user=user, terrain=terrain, population=population, context=context,
                             reward_weights=reward_weights, render_mode=render_mode)
        """The wrapped single-agent env (its ``sim`` is the simulator of the current episode)."""
        self.with_human = bool(with_human)
        self.max_cycles = int(max_cycles)
        self.render_mode = render_mode
        self.possible_agents = [*EXO_AGENTS, *([HUMAN] if self.with_human else [])]
        self.agents: list[str] = []
        single = self.env.observation_space
        self.observation_spaces = {
            a: spaces.Box(single.low[AGENT_OBSERVATION_INDICES[a]], single.high[AGENT_OBSERVATION_INDICES[a]],
                          dtype=np.float32)
            for a in EXO_AGENTS
        }
        self.action_spaces: dict[str, spaces.Box] = {
            a: spaces.Box(-1.0, 1.0, (1,), np.float32) for a in EXO_AGENTS
        }
        if self.with_human:
            self.observation_spaces[HUMAN] = spaces.Box(_HUMAN_LOW, _HUMAN_HIGH, dtype=np.float32)
            self.action_spaces[HUMAN] = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.state_space = single
        """``state()`` is the single-agent 30-vector (sensors only), for centralised critics."""
        self._torque_limit = load_device().torque_limit_nm
        self._cycles = 0
        self._last_obs = np.zeros(single.shape, dtype=np.float32)

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def sim(self) -> Any:
        """The simulator of the current episode (None before the first reset)."""
        return self.env.sim

    # ------------------------------------------------------------------ PettingZoo API
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[
            dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self._restore_adaptation_rate()  # before the reset's first (zero-torque) step adapts
        obs, info = self.env.reset(seed=seed, options=options)
        self._restore_adaptation_rate()  # a population draw may have changed the simulator
        self._cycles = 0
        self.agents = list(self.possible_agents)
        return self._observations(obs, info), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool],
                                                      dict[str, bool], dict[str, dict[str, Any]]]:
        if not self.agents:
            return {}, {}, {}, {}, {}
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {', '.join(missing)}; "
                             f"live agents: {', '.join(self.agents)}")
        command = np.array([self._scalar(actions[a], a) for a in EXO_AGENTS])
        if self.with_human:
            reliance = min(max(self._scalar(actions[HUMAN], HUMAN), 0.0), 1.0)
            self.env.sim.memory.adaptation_rate = self._base_rate() * 2.0 * reliance
        obs, reward, terminated, _, info = self.env.step(command)
        self._cycles += 1
        truncated = self._cycles >= self.max_cycles
        live = self.agents
        observations = self._observations(obs, info)
        rewards = {a: float(reward) for a in EXO_AGENTS}
        if self.with_human:
            rewards[HUMAN] = float(np.clip(1.0 - float(obs[_EMG].mean()), 0.0, 1.0))
        terminations = {a: bool(terminated) for a in live}
        truncations = {a: bool(truncated) for a in live}
        infos = {a: dict(info) for a in live}
        if terminated or truncated:
            self.agents = []
            self._restore_adaptation_rate()
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def state(self) -> np.ndarray:
        """The single-agent observation of the last step (every sensor, both sides, and the context)."""
        return self._last_obs.copy()

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _scalar(action: Any, agent: str) -> float:
        a = np.asarray(action, dtype=np.float64)
        if a.size != 1:
            raise ValueError(f"action of {agent!r} must hold one value (shape (1,)); got shape {a.shape}")
        x = float(a.reshape(-1)[0])
        if not math.isfinite(x):
            raise ValueError(f"action of {agent!r} must be finite; got {x}")
        return x

    def _base_rate(self) -> float:
        return float(self.env.sim.user.physiology.adaptation_rate)

    def _restore_adaptation_rate(self) -> None:
        if self.with_human and self.env.sim is not None:
            self.env.sim.memory.adaptation_rate = self._base_rate()

    def _observations(self, obs: np.ndarray, info: dict[str, Any]) -> dict[str, np.ndarray]:
        self._last_obs = obs
        out = {a: obs[AGENT_OBSERVATION_INDICES[a]] for a in EXO_AGENTS}
        if self.with_human:
            terms = info["reward_terms"]
            h = np.empty(7, dtype=np.float64)
            h[0:2] = np.asarray(info["exo_torque"], dtype=np.float64) / self._torque_limit
            h[2] = obs[_EMG_LEFT].mean()
            h[3] = obs[_EMG_RIGHT].mean()
            h[4:7] = (terms["emg_decrease"], terms["effort_proxy"], terms["stability"])
            out[HUMAN] = np.clip(np.nan_to_num(h), _HUMAN_LOW, _HUMAN_HIGH).astype(np.float32)
        return out


def parallel_env(terrain: str = "flat", user: str | None = "P1", with_human: bool = False,
                 **kwargs: Any) -> HipExoParallelEnv:
    """A ``HipExoParallelEnv`` for one terrain and user.

    ``user=None`` draws a training-population user at each reset, like ``olive_bench/HipExo-{Terrain}-v0``.
    ``kwargs``: ``max_cycles``, ``context``, ``reward_weights``, ``render_mode`` (see ``HipExoParallelEnv``).
    An unknown terrain or user raises ``ValueError`` listing the valid choices.

    Example::

        env = parallel_env("stairs", "P2", with_human=True)
        obs, infos = env.reset(seed=0)
    """
    if terrain not in terrain_names():
        raise ValueError(f"unknown terrain {terrain!r}; valid choices: {', '.join(terrain_names())}")
    if user is None:
        if "population" in kwargs:
            return HipExoParallelEnv(terrain=terrain, with_human=with_human, **kwargs)
        train = users_in_split("train")
        return HipExoParallelEnv(terrain=terrain, with_human=with_human, population=train, **kwargs)
    if user not in user_names():
        raise ValueError(f"unknown user {user!r}; valid choices: {', '.join(user_names())}")
    return HipExoParallelEnv(user=user, terrain=terrain, with_human=with_human, **kwargs)


def make_parallel(env_id: str, with_human: bool = False, **kwargs: Any) -> HipExoParallelEnv:
    """The parallel env of any registered single-agent ID, e.g. ``"olive_bench/HipExo-Course-P3-v0"``.

    The ID's user (or population), terrain and time limit (as ``max_cycles``) carry over; ``kwargs``
    override them. An unknown ID raises ``ValueError`` naming the bad terrain or user and the valid
    choices, or the valid ID pattern.
    """
    ids = register_all()
    if env_id not in ids:
        match = _ID_PATTERN.match(env_id) if isinstance(env_id, str) else None
        if match is not None:
            # the single-agent errors name a bad terrain or user and list the valid choices
            _env_id(match.group(1).lower(), match.group(2))
        raise ValueError(
            f"unknown environment ID {env_id!r}; valid IDs are "
            f"{NAMESPACE}/HipExo-{{Terrain}}-{{User}}-v{VERSION} "
            f"or {NAMESPACE}/HipExo-{{Terrain}}-v{VERSION} (population), valid choices: Terrain in "
            f"{', '.join(t.capitalize() for t in terrain_names())}; User in {', '.join(user_names())}")
    spec = gym.spec(env_id)
    params: dict[str, Any] = dict(spec.kwargs)
    params["max_cycles"] = spec.max_episode_steps or MAX_EPISODE_STEPS
    params.update(kwargs)
    return HipExoParallelEnv(with_human=with_human, **params)


def run_per_side(
    env: HipExoParallelEnv,
    left_policy: Callable[[np.ndarray], Any],
    right_policy: Callable[[np.ndarray], Any],
    steps: int,
    seed: int | None,
    human_policy: Callable[[np.ndarray], Any] | None = None,
) -> list[dict[str, Any]]:
    """Run two per-side callables (observation -> action) for ``steps`` control steps from ``reset(seed)``.

    Returns the ground-truth ``info`` of every step after the reset (the reset's own info is not
    included), in order, for the same metrics as a single-agent run. The list is shorter than
    ``steps`` when the episode ends first (a fall: ``info["fall"]`` in the last entry, or
    ``max_cycles``). With a ``human`` agent, ``human_policy`` gives its action (default 0.5: the
    user's own adaptation rate).
    """
    if steps < 0:
        raise ValueError(f"steps must be non-negative; got {steps}")
    obs, _ = env.reset(seed=seed)
    infos: list[dict[str, Any]] = []
    for _ in range(steps):
        actions: dict[str, Any] = {
            EXO_LEFT: np.asarray(left_policy(obs[EXO_LEFT]), dtype=np.float32).reshape(1),
            EXO_RIGHT: np.asarray(right_policy(obs[EXO_RIGHT]), dtype=np.float32).reshape(1),
        }
        if HUMAN in env.agents:
            h = 0.5 if human_policy is None else human_policy(obs[HUMAN])
            actions[HUMAN] = np.asarray(h, dtype=np.float32).reshape(1)
        obs, _, terminations, truncations, step_infos = env.step(actions)
        infos.append(step_infos[EXO_LEFT])
        if any(terminations.values()) or any(truncations.values()):
            break
    return infos


__all__ = [
    "AGENT_OBSERVATION_INDICES", "AGENT_OBSERVATION_NAMES", "EXO_AGENTS", "EXO_OBSERVATION_LAYOUT",
    "EXO_OBSERVATION_NAMES", "EXO_OBSERVATION_SLICES", "HUMAN", "HUMAN_OBSERVATION_LAYOUT",
    "HUMAN_OBSERVATION_NAMES",
    "HUMAN_OBSERVATION_SLICES", "HipExoParallelEnv", "make_parallel", "parallel_env", "run_per_side",
]
