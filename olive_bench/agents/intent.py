"""Locomotion-intent estimator: walk, climb, slope or uneven from the last second of device sensors.

The estimator keeps a causal window of the last ``window_steps`` observations (100 control steps =
1.0 s by default, about one stride), summarises each sensor channel by its mean, standard deviation,
minimum and maximum over the window, standardises these features and feeds them to a small
one-hidden-layer perceptron (numpy only, no torch or sklearn at run time)::

    est = IntentEstimator.load_shipped()      # agents/intent_estimator.npz
    est.reset()                               # at the start of every session
    probs = est.update(observation)           # every 10 ms control step; shape (4,), sums to 1
    est.intent                                # "walk", "climb", "slope" or "uneven"

Training data come from rolling out the TRAINING users only (``users_in_split("train")``) under zero
torque and under small assistive or random torques; labels are the simulator's ``info["intent"]``.
Held-out users are used only by :func:`evaluate`. Command line::

    python -m olive_bench.agents.intent train      # writes agents/intent_estimator.npz and .json
    python -m olive_bench.agents.intent evaluate   # per-class accuracy on held-out users, latency

``olive_bench.envs.wrappers.IntentContext`` writes the estimate into the observation's context slice.
This module imports gymnasium (and the simulator) only inside the functions that roll out episodes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

INTENTS: tuple[str, ...] = ("walk", "climb", "slope", "uneven")
"""Classes, in the order of the observation's context one-hot (``olive_bench.sim.terrain.INTENTS``)."""
N_INTENTS = len(INTENTS)
OBSERVATION_SIZE = 30
"""Length of a HipExo observation."""
CONTEXT_SLICE = slice(26, 30)
"""Observation slice of the intent one-hot; never read by the estimator."""
CONTROL_PERIOD_S = 0.01
"""Time between two observations (s)."""

BASE_CHANNELS: tuple[int, ...] = tuple(range(16)) + (24, 25)
"""Observation indices used by default: both thigh IMUs (0-11), hip angles and velocities (12-15),
strut vibration (24-25)."""
EMG_CHANNELS: tuple[int, ...] = tuple(range(16, 24))
"""EMG envelopes (16-23); off by default because electrode gains change from session to session."""
STATISTICS: tuple[str, ...] = ("mean", "std", "min", "max")
"""Window statistics per channel, in feature order (features are statistic-major: all means first)."""
DEFAULT_WINDOW_STEPS = 100
"""Default window: 100 control steps = 1.0 s, about one stride, so the statistics hardly depend on phase."""
RESYNC_EVERY_STEPS = 1000
"""The running sums are recomputed exactly from the window this often (steps), so rounding cannot drift."""
FILE_FORMAT = "olive_bench.intent_estimator"
FILE_VERSION = 1
LEG_PAIRS: tuple[tuple[int, int], ...] = (tuple((i, i + 6) for i in range(6)) + ((12, 13), (14, 15))
                                          + tuple((i, i + 4) for i in range(16, 20)) + ((24, 25),))
"""(left, right) observation indices of the same signal on both legs."""
_REQUIRED_KEYS = ("format", "format_version", "intents", "window_steps", "channels", "leg_sorted",
                  "feature_mean", "feature_std", "w1", "b1", "w2", "b2")

DEFAULT_FILE = "intent_estimator.npz"
"""Name of the shipped estimator, next to the agent cards (``olive_bench.agents.cards.card_file``)."""
DEFAULT_METADATA_FILE = "intent_estimator.json"

TRAIN_TERRAINS: tuple[str, ...] = ("flat", "stairs", "slope", "uneven", "course")
TERRAIN_SECONDS: dict[str, float] = {"flat": 20.0, "stairs": 40.0, "slope": 40.0, "uneven": 30.0, "course": 70.0}
"""Simulated seconds per (user, policy, terrain) rollout; the course needs about 65 s for one lap."""
POLICIES: tuple[str, ...] = ("zero", "random", "velocity")
"""Data-collection policies: zero torque; smooth random torque; torque proportional to hip velocity."""
RANDOM_TORQUE_MAX = 0.25
"""Largest smooth-random torque (fraction of the device limit)."""
RANDOM_TORQUE_TAU_S = 0.3
"""Correlation time of the smooth-random torque (s)."""
VELOCITY_GAIN_RANGE = (0.02, 0.08)
"""Per-episode gain of the velocity-proportional torque (fraction of the limit per rad/s)."""
VELOCITY_TORQUE_MAX = 0.3
"""Clip of the velocity-proportional torque (fraction of the device limit)."""
TRAIN_STRIDE_STEPS = 4
"""Training uses every 4th window (neighbouring windows overlap by 97 %)."""


class IntentFileError(ValueError):
    """An estimator file is missing keys, has the wrong format or version, or inconsistent shapes."""


# ------------------------------------------------------------------------------------------ model
@dataclasses.dataclass(frozen=True)
class IntentModel:
    """Parameters of a trained estimator (what the ``.npz`` file holds)."""

    window_steps: int
    """Window length (control steps of 10 ms)."""
    channels: tuple[int, ...]
    """Observation indices summarised, length C (never the context slice 26-29)."""
    feature_mean: np.ndarray
    """Standardisation offset, shape (F,), F = 4 C, in the units of each feature."""
    feature_std: np.ndarray
    """Standardisation scale, shape (F,), positive."""
    w1: np.ndarray
    """Hidden-layer weights, shape (F, H)."""
    b1: np.ndarray
    """Hidden-layer bias, shape (H,)."""
    w2: np.ndarray
    """Output weights, shape (H, 4)."""
    b2: np.ndarray
    """Output bias, shape (4,)."""
    leg_sorted: bool = False
    """Replace each left/right pair of features by (larger, smaller), so the model cannot tell the legs
    apart: an asymmetric gait looks the same whichever side is affected."""

    @property
    def n_features(self) -> int:
        """F = 4 statistics times C channels."""
        return len(STATISTICS) * len(self.channels)

    def validate(self, source: str = "model") -> None:
        """Raise :class:`IntentFileError` naming ``source`` when shapes or values are inconsistent."""
        f, h = self.n_features, self.b1.shape[0] if self.b1.ndim == 1 else -1
        expected = {"feature_mean": (f,), "feature_std": (f,), "w1": (f, h), "b1": (h,), "w2": (h, N_INTENTS),
                    "b2": (N_INTENTS,)}
        for key, shape in expected.items():
            got = getattr(self, key).shape
            if got != shape:
                raise IntentFileError(f"{source}: {key} must have shape {shape} for {len(self.channels)} channels "
                                      f"and {h} hidden units; got {got}")
        if self.window_steps < 2:
            raise IntentFileError(f"{source}: window_steps must be at least 2; got {self.window_steps}")
        bad = [c for c in self.channels if not 0 <= c < CONTEXT_SLICE.start]
        if bad:
            raise IntentFileError(f"{source}: channels must be observation indices 0-{CONTEXT_SLICE.start - 1} "
                                  f"(the context slice is the output); got {bad}")
        if not all(np.isfinite(getattr(self, k)).all() for k in expected):
            raise IntentFileError(f"{source}: parameters must be finite")
        if (self.feature_std <= 0).any():
            raise IntentFileError(f"{source}: feature_std must be positive")

    def logits(self, z: np.ndarray) -> np.ndarray:
        """Class scores of standardised features ``z``, shape (..., F) -> (..., 4)."""
        return np.tanh(z @ self.w1 + self.b1) @ self.w2 + self.b2

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """Class probabilities of raw window features, shape (..., F) -> (..., 4), rows sum to 1."""
        if self.leg_sorted:
            features = leg_sort(features, self.channels)
        s = self.logits((features - self.feature_mean) / self.feature_std)
        s = s - s.max(axis=-1, keepdims=True)
        e = np.exp(s)
        return e / e.sum(axis=-1, keepdims=True)


def leg_sort(features: np.ndarray, channels: Sequence[int]) -> np.ndarray:
    """Features (..., 4 C) with every left/right pair (``LEG_PAIRS``) of each statistic sorted, larger first.

    Both members of a pair must be among ``channels``; a channel without its partner is left as is.
    """
    pos = {c: i for i, c in enumerate(channels)}
    pairs = [(pos[a], pos[b]) for a, b in LEG_PAIRS if a in pos and b in pos]
    if not pairs:
        return features
    c = len(channels)
    first = np.array([s * c + a for s in range(len(STATISTICS)) for a, _ in pairs])
    second = np.array([s * c + b for s in range(len(STATISTICS)) for _, b in pairs])
    out = np.array(features, dtype=np.float64, copy=True)
    x, y = out[..., first], out[..., second]
    out[..., first] = np.maximum(x, y)
    out[..., second] = np.minimum(x, y)
    return out


def save_model(model: IntentModel, path: str | Path) -> None:
    """Write ``model`` to ``path`` as an uncompressed ``.npz`` (no pickled objects)."""
    model.validate(str(path))
    with open(path, "wb") as fh:  # a file handle keeps numpy from appending a second ".npz"
        np.savez(fh, format=np.array(FILE_FORMAT), format_version=np.array(FILE_VERSION),
                 intents=np.array(INTENTS), window_steps=np.array(model.window_steps),
                 leg_sorted=np.array(bool(model.leg_sorted)),
                 channels=np.array(model.channels, dtype=np.int64),
                 feature_mean=model.feature_mean, feature_std=model.feature_std,
                 w1=model.w1, b1=model.b1, w2=model.w2, b2=model.b2)


def load_model(path: str | Path) -> IntentModel:
    """Read a file written by :func:`save_model`; anything else raises :class:`IntentFileError`."""
    p = Path(path)
    if not p.is_file():
        raise IntentFileError(f"intent estimator file {p} does not exist; train one with "
                              f"'python -m olive_bench.agents.intent train --out {p}'")
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as err:  # not a zip, or pickled content
        raise IntentFileError(f"{p} is not an intent estimator .npz (expected keys {', '.join(_REQUIRED_KEYS)}; "
                              f"numpy could not read it: {err})") from err
    missing = [k for k in _REQUIRED_KEYS if k not in arrays]
    if missing:
        raise IntentFileError(f"{p} is not an intent estimator file: missing keys {missing} "
                              f"(expected {', '.join(_REQUIRED_KEYS)})")
    if str(arrays["format"]) != FILE_FORMAT:
        raise IntentFileError(f"{p}: format is {str(arrays['format'])!r}, expected {FILE_FORMAT!r}")
    if int(arrays["format_version"]) != FILE_VERSION:
        raise IntentFileError(f"{p}: format_version {int(arrays['format_version'])} is not supported; "
                              f"this code reads version {FILE_VERSION}")
    if tuple(str(s) for s in arrays["intents"]) != INTENTS:
        raise IntentFileError(f"{p}: classes are {arrays['intents'].tolist()}, expected {list(INTENTS)}")
    model = IntentModel(
        window_steps=int(arrays["window_steps"]), channels=tuple(int(c) for c in arrays["channels"]),
        leg_sorted=bool(arrays["leg_sorted"]),
        **{k: np.asarray(arrays[k], dtype=np.float64) for k in ("feature_mean", "feature_std", "w1", "b1", "w2", "b2")},
    )
    model.validate(str(p))
    return model


# ------------------------------------------------------------------------------------------ features
class WindowFeatures:
    """Causal window statistics of selected observation channels, updated in O(C) per step (plus min/max).

    Mean and standard deviation come from running sums of the window (values minus the first sample
    after :meth:`reset`, which keeps the sums well conditioned); minimum and maximum are taken over the
    ring buffer. Before the window is full the statistics cover the samples seen so far.
    """

    def __init__(self, channels: Sequence[int], window_steps: int) -> None:
        """Args: channels: observation indices (C); window_steps: window length W (control steps)."""
        self.channels = np.asarray(channels, dtype=np.intp)
        self.window_steps = int(window_steps)
        c = self.channels.size
        self._buf = np.zeros((self.window_steps, c))
        self._sum = np.zeros(c)
        self._sumsq = np.zeros(c)
        self._ref = np.zeros(c)
        self._count = 0
        self._steps = 0
        self._head = 0

    def reset(self) -> None:
        """Forget every sample (start of a session)."""
        self._count = 0
        self._steps = 0
        self._head = 0
        self._sum[:] = 0.0
        self._sumsq[:] = 0.0

    def update(self, observation: np.ndarray) -> np.ndarray:
        """Add one observation (shape (30,)) and return the features, shape (4 C,), statistic-major."""
        x = np.asarray(observation, dtype=np.float64)[self.channels]
        if self._steps == 0:
            self._ref = x.copy()
        x = x - self._ref
        if self._count == self.window_steps:
            old = self._buf[self._head]
            self._sum -= old
            self._sumsq -= old * old
        else:
            self._count += 1
        self._buf[self._head] = x
        self._sum += x
        self._sumsq += x * x
        self._head = (self._head + 1) % self.window_steps
        self._steps += 1
        filled = self._buf[: self._count]
        if self._steps % RESYNC_EVERY_STEPS == 0:
            self._sum = filled.sum(axis=0)
            self._sumsq = (filled * filled).sum(axis=0)
        n = self._count
        mean = self._sum / n
        std = np.sqrt(np.maximum(self._sumsq / n - mean * mean, 0.0))
        return np.concatenate([mean + self._ref, std, filled.min(axis=0) + self._ref, filled.max(axis=0) + self._ref])


def window_features(observations: np.ndarray, channels: Sequence[int], window_steps: int) -> np.ndarray:
    """Features of every causal window of one session, vectorised (training and tests).

    Args:
        observations: one session's observations from its reset on, shape (T, 30).
        channels: observation indices (C).
        window_steps: window length W (control steps).

    Returns:
        Shape (T, 4 C): row t summarises observations max(0, t - W + 1) .. t, as
        :meth:`WindowFeatures.update` does online (equal up to rounding).
    """
    obs = np.asarray(observations, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != OBSERVATION_SIZE:
        raise ValueError(f"observations must have shape (T, {OBSERVATION_SIZE}); got {obs.shape}")
    x = obs[:, np.asarray(channels, dtype=np.intp)]
    ref = x[0]
    xc = x - ref
    t = x.shape[0]
    zero = np.zeros((1, x.shape[1]))
    cs = np.concatenate([zero, np.cumsum(xc, axis=0)])
    cq = np.concatenate([zero, np.cumsum(xc * xc, axis=0)])
    hi = np.arange(1, t + 1)
    lo = np.maximum(hi - window_steps, 0)
    n = (hi - lo)[:, None].astype(np.float64)
    mean = (cs[hi] - cs[lo]) / n
    std = np.sqrt(np.maximum((cq[hi] - cq[lo]) / n - mean * mean, 0.0))
    padded = np.concatenate([np.repeat(x[:1], window_steps - 1, axis=0), x])  # repeating x0 keeps min/max exact
    windows = np.lib.stride_tricks.sliding_window_view(padded, window_steps, axis=0)  # (T, C, W)
    return np.concatenate([mean + ref, std, windows.min(axis=-1), windows.max(axis=-1)], axis=1)


# ------------------------------------------------------------------------------------------ estimator
class IntentEstimator:
    """Online intent estimate from device observations; see the module docstring for usage."""

    def __init__(self, model: IntentModel) -> None:
        model.validate()
        self.model = model
        self._features = WindowFeatures(model.channels, model.window_steps)
        self._probs = np.full(N_INTENTS, 1.0 / N_INTENTS)

    # -------------------------------------------------------------- files
    @classmethod
    def load(cls, path: str | Path) -> IntentEstimator:
        """An estimator from a ``.npz`` file written by :meth:`save`; a wrong file raises ``IntentFileError``."""
        return cls(load_model(path))

    @classmethod
    def load_shipped(cls) -> IntentEstimator:
        """The estimator shipped next to the agent cards (``agents/intent_estimator.npz``)."""
        from olive_bench.agents.cards import card_file

        return cls.load(card_file(DEFAULT_FILE))

    def save(self, path: str | Path) -> None:
        """Write the estimator's parameters (not its window) to ``path`` (.npz)."""
        save_model(self.model, path)

    # -------------------------------------------------------------- online use
    @property
    def window_steps(self) -> int:
        """Window length (control steps)."""
        return self.model.window_steps

    def reset(self) -> None:
        """Empty the window: call at every environment reset."""
        self._features.reset()
        self._probs = np.full(N_INTENTS, 1.0 / N_INTENTS)

    def update(self, observation: np.ndarray) -> np.ndarray:
        """Add one observation and return the class probabilities.

        Args:
            observation: a HipExo observation, shape (30,) (its context slice 26-29 is ignored).

        Returns:
            Probabilities of walk, climb, slope, uneven, shape (4,), float64, summing to 1.
        """
        obs = np.asarray(observation)
        if obs.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation must have shape ({OBSERVATION_SIZE},); got shape {obs.shape}")
        self._probs = self.model.probabilities(self._features.update(obs))
        return self._probs.copy()

    @property
    def probabilities(self) -> np.ndarray:
        """The last estimate, shape (4,) (uniform before the first update)."""
        return self._probs.copy()

    @property
    def intent_index(self) -> int:
        """Index into ``INTENTS`` of the most probable class of the last estimate."""
        return int(np.argmax(self._probs))

    @property
    def intent(self) -> str:
        """Most probable class of the last estimate: "walk", "climb", "slope" or "uneven"."""
        return INTENTS[self.intent_index]

    def predict(self, observations: np.ndarray) -> np.ndarray:
        """Most probable class index of every step of one session (from its reset on), shape (T, 30) -> (T,).

        Stateless: the online window is left untouched.
        """
        return np.argmax(self.predict_proba(observations), axis=1)

    def predict_proba(self, observations: np.ndarray) -> np.ndarray:
        """Probabilities of every step of one session, shape (T, 30) -> (T, 4); stateless."""
        return self.model.probabilities(window_features(observations, self.model.channels, self.model.window_steps))


# ------------------------------------------------------------------------------------------ training
@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Hyperparameters of :func:`train`."""

    seed: int = 0
    """Seeds the rollouts (sessions, random torques) and the weight initialisation."""
    window_steps: int = DEFAULT_WINDOW_STEPS
    """Feature window (control steps)."""
    use_emg: bool = False
    """Also summarise the eight EMG envelopes."""
    leg_sorted: bool = True
    """Sort each left/right feature pair (see ``IntentModel.leg_sorted``); helps the asymmetric held-out user."""
    hidden: int = 32
    """Hidden units of the perceptron (tanh)."""
    iterations: int = 1500
    """Full-batch Adam steps."""
    learning_rate: float = 0.01
    """Adam step size."""
    weight_decay: float = 1e-3
    """L2 penalty on the weights (not the biases), per sample-weighted loss."""
    seconds_scale: float = 1.0
    """Multiplies every rollout length in ``TERRAIN_SECONDS`` (smaller for a quick run)."""
    terrains: tuple[str, ...] = TRAIN_TERRAINS
    """Terrains rolled out for every training user."""

    def channels(self) -> tuple[int, ...]:
        """Observation indices the features use."""
        return BASE_CHANNELS + (EMG_CHANNELS if self.use_emg else ())


@dataclasses.dataclass
class Rollouts:
    """Observations and labels of many sessions, concatenated."""

    observations: list[np.ndarray] = dataclasses.field(default_factory=list)
    """One array of shape (T_i, 30) per session (from its reset on)."""
    labels: list[np.ndarray] = dataclasses.field(default_factory=list)
    """One int array of shape (T_i,) per session: index into ``INTENTS`` of ``info["intent"]``."""
    groups: list[tuple[str, str, str]] = dataclasses.field(default_factory=list)
    """(user, terrain, policy) of each session."""
    falls: int = 0
    """Sessions that ended in a fall (their data up to the fall are kept)."""

    @property
    def seconds(self) -> float:
        """Simulated seconds of data."""
        return sum(o.shape[0] for o in self.observations) * CONTROL_PERIOD_S

    def save(self, path: str | Path, key: str = "") -> None:
        """Write every session to one ``.npz`` (a cache of the rollouts; ``key`` names how they were made)."""
        with open(path, "wb") as fh:
            np.savez(fh, key=np.array(key), observations=np.concatenate(self.observations), labels=np.concatenate(self.labels),
                     lengths=np.array([o.shape[0] for o in self.observations]), groups=np.array(self.groups),
                     falls=np.array(self.falls))

    @classmethod
    def load(cls, path: str | Path) -> Rollouts:
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as d:
            cuts = np.cumsum(d["lengths"])[:-1]
            return cls(observations=np.split(d["observations"], cuts), labels=np.split(d["labels"], cuts),
                       groups=[tuple(str(x) for x in g) for g in d["groups"]], falls=int(d["falls"]))


def _policy_action(policy: str, obs: np.ndarray, state: np.ndarray, rng: np.random.Generator, gain: float) -> np.ndarray:
    """Next action of a data-collection policy; ``state`` (2,) holds the random torque and is updated in place."""
    if policy == "zero":
        return np.zeros(2)
    if policy == "random":
        k = CONTROL_PERIOD_S / RANDOM_TORQUE_TAU_S
        state += -k * state + math.sqrt(2.0 * k) * RANDOM_TORQUE_MAX * 0.5 * rng.standard_normal(2)
        return np.clip(state, -RANDOM_TORQUE_MAX, RANDOM_TORQUE_MAX)
    if policy == "velocity":
        return np.clip(gain * obs[14:16], -VELOCITY_TORQUE_MAX, VELOCITY_TORQUE_MAX)
    raise ValueError(f"unknown policy {policy!r}; valid choices: {', '.join(POLICIES)}")


def collect(users: Sequence[str], terrains: Sequence[str], policies: Sequence[str], seconds: dict[str, float],
            seed: int, *, log: Any = None, cache: str | Path | None = None) -> Rollouts:
    """Roll out every (user, terrain, policy) for ``seconds[terrain]`` simulated seconds.

    A fall ends the session and a new one (new seed) continues until the time is used up. Each rollout
    is seeded from ``seed`` and its position in the loops, so the result is deterministic.

    Args:
        users: user names; training code must pass only ``users_in_split("train")``.
        terrains: terrain names.
        policies: names in ``POLICIES``.
        seconds: simulated seconds per rollout, by terrain.
        seed: root seed.
        log: callable taking one string (progress), or None for silence.
        cache: a ``.npz`` of these exact rollouts to read if it exists (else they are simulated and
            written there); a cache made with other arguments raises ``ValueError``.
    """
    key = json.dumps({"users": list(users), "terrains": list(terrains), "policies": list(policies),
                      "seconds": {t: seconds[t] for t in terrains}, "seed": seed}, sort_keys=True)
    if cache is not None and Path(cache).is_file():
        with np.load(cache, allow_pickle=False) as d:
            found = str(d["key"]) if "key" in d.files else "(none)"
        if found != key:
            raise ValueError(f"rollout cache {cache} was made with {found}, not {key}; delete it or pass another path")
        if log is not None:
            log(f"rollouts read from cache {cache}")
        return Rollouts.load(cache)
    out = _simulate(users, terrains, policies, seconds, seed, log)
    if cache is not None:
        out.save(cache, key=key)
    return out


def _simulate(users: Sequence[str], terrains: Sequence[str], policies: Sequence[str], seconds: dict[str, float],
              seed: int, log: Any) -> Rollouts:
    """The rollouts of :func:`collect`, simulated."""
    import gymnasium as gym

    import olive_bench  # noqa: F401  (registers the IDs)
    from olive_bench.envs.registration import env_id

    for p in policies:
        if p not in POLICIES:
            raise ValueError(f"unknown policy {p!r}; valid choices: {', '.join(POLICIES)}")
    out = Rollouts()
    root = np.random.SeedSequence(seed)
    jobs = [(u, t, p) for u in users for t in terrains for p in policies]
    children = root.spawn(len(jobs))
    start = time.perf_counter()
    for j, ((user, terrain, policy), child) in enumerate(zip(jobs, children, strict=True)):
        rng = np.random.default_rng(child)
        steps_left = round(seconds[terrain] / CONTROL_PERIOD_S)
        env = gym.make(env_id(terrain, user), max_episode_steps=steps_left + 1)
        gain = float(rng.uniform(*VELOCITY_GAIN_RANGE))
        while steps_left > 0:
            obs, info = env.reset(seed=int(rng.integers(2**31)))
            state = np.zeros(2)
            obs_list, lab_list = [obs], [INTENTS.index(info["intent"])]
            for _ in range(steps_left - 1):
                obs, _, terminated, truncated, info = env.step(_policy_action(policy, obs, state, rng, gain))
                obs_list.append(obs)
                lab_list.append(INTENTS.index(info["intent"]))
                if terminated or truncated:
                    out.falls += int(terminated)
                    break
            steps_left -= len(obs_list)
            out.observations.append(np.asarray(obs_list, dtype=np.float32))
            out.labels.append(np.asarray(lab_list, dtype=np.int64))
            out.groups.append((user, terrain, policy))
        env.close()
        if log is not None:
            log(f"[{j + 1}/{len(jobs)}] {user:>11s} {terrain:<7s} {policy:<8s} "
                f"data {out.seconds:7.0f} s  falls {out.falls}  wall {time.perf_counter() - start:6.1f} s")
    return out


def _dataset(rollouts: Rollouts, channels: Sequence[int], window_steps: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Features (N, F) and labels (N,) of every ``stride``-th window of every session."""
    xs, ys = [], []
    for obs, lab in zip(rollouts.observations, rollouts.labels, strict=True):
        xs.append(window_features(obs, channels, window_steps)[::stride])
        ys.append(lab[::stride])
    return np.concatenate(xs), np.concatenate(ys)


def fit(x: np.ndarray, y: np.ndarray, config: TrainConfig, *, log: Any = None) -> IntentModel:
    """Train the perceptron on features ``x`` (N, F) and labels ``y`` (N,) with full-batch Adam.

    The loss is the class-balanced cross-entropy (each class weighs the same in total) plus an L2
    penalty on the weights; features are standardised with their training mean and std.
    """
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, 1]))
    if config.leg_sorted:
        x = leg_sort(x, config.channels())
    mean = x.mean(axis=0)
    std = np.maximum(x.std(axis=0), 1e-6)
    z = (x - mean) / std
    n, f = z.shape
    counts = np.bincount(y, minlength=N_INTENTS).astype(np.float64)
    if (counts == 0).any():
        raise ValueError(f"training data lack classes {[INTENTS[i] for i in np.flatnonzero(counts == 0)]}; "
                         f"add terrains that contain them (valid terrains include {', '.join(TRAIN_TERRAINS)})")
    sample_w = (1.0 / (N_INTENTS * counts))[y]  # sums to 1
    onehot = np.eye(N_INTENTS)[y]
    h = config.hidden
    params = {"w1": rng.normal(0.0, 1.0 / math.sqrt(f), (f, h)), "b1": np.zeros(h),
              "w2": rng.normal(0.0, 1.0 / math.sqrt(h), (h, N_INTENTS)), "b2": np.zeros(N_INTENTS)}
    m = {k: np.zeros_like(v) for k, v in params.items()}
    v2 = {k: np.zeros_like(v) for k, v in params.items()}
    beta1, beta2, eps = 0.9, 0.999, 1e-8
    for it in range(1, config.iterations + 1):
        a = np.tanh(z @ params["w1"] + params["b1"])
        s = a @ params["w2"] + params["b2"]
        s -= s.max(axis=1, keepdims=True)
        p = np.exp(s)
        p /= p.sum(axis=1, keepdims=True)
        ds = (p - onehot) * sample_w[:, None]  # d loss / d logits
        grads = {"w2": a.T @ ds + config.weight_decay * params["w2"], "b2": ds.sum(axis=0)}
        da = (ds @ params["w2"].T) * (1.0 - a * a)
        grads["w1"] = z.T @ da + config.weight_decay * params["w1"]
        grads["b1"] = da.sum(axis=0)
        for k in params:  # noqa: PLC0206  (params[k] is reassigned)
            m[k] = beta1 * m[k] + (1 - beta1) * grads[k]
            v2[k] = beta2 * v2[k] + (1 - beta2) * grads[k] ** 2
            m_hat = m[k] / (1 - beta1**it)
            v_hat = v2[k] / (1 - beta2**it)
            params[k] = params[k] - config.learning_rate * m_hat / (np.sqrt(v_hat) + eps)
        if log is not None and (it % 250 == 0 or it == 1):
            loss = -float((sample_w * np.log(np.maximum(p[np.arange(n), y], 1e-12))).sum())
            acc = balanced_accuracy(confusion_matrix(y, p.argmax(axis=1)))
            log(f"  Adam {it:5d}/{config.iterations}  loss {loss:.4f}  balanced train accuracy {acc:.3f}")
    return IntentModel(window_steps=config.window_steps, channels=config.channels(), feature_mean=mean,
                       feature_std=std, leg_sorted=config.leg_sorted, **params)


def train(config: TrainConfig, *, log: Any = None,
          cache: str | Path | None = None) -> tuple[IntentModel, dict[str, Any]]:
    """Collect training-user rollouts, fit the estimator; returns the model and its training metadata."""
    from olive_bench.envs.registration import users_in_split

    users = users_in_split("train")
    seconds = {t: TERRAIN_SECONDS[t] * config.seconds_scale for t in config.terrains}
    t0 = time.perf_counter()
    rollouts = collect(users, config.terrains, POLICIES, seconds, config.seed, log=log, cache=cache)
    collect_s = time.perf_counter() - t0
    x, y = _dataset(rollouts, config.channels(), config.window_steps, TRAIN_STRIDE_STEPS)
    if log is not None:
        log(f"training on {x.shape[0]} windows x {x.shape[1]} features "
            f"(class counts {dict(zip(INTENTS, np.bincount(y, minlength=N_INTENTS).tolist(), strict=True))})")
    model = fit(x, y, config, log=log)
    train_cm = confusion_matrix(y, np.argmax(model.probabilities(x), axis=1))
    meta = {
        "format": FILE_FORMAT, "format_version": FILE_VERSION, "config": dataclasses.asdict(config),
        "training_users": list(users), "terrains": list(config.terrains), "policies": list(POLICIES),
        "seconds_per_rollout": seconds, "seconds_of_data": round(rollouts.seconds, 2), "sessions": len(rollouts.labels),
        "falls": rollouts.falls, "windows": int(x.shape[0]), "window_stride_steps": TRAIN_STRIDE_STEPS,
        "collection_wall_s": round(collect_s, 1), "train_accuracy_per_class": _per_class(train_cm),
        "command": "python -m olive_bench.agents.intent train --seed " + str(config.seed),
    }
    return model, meta


# ------------------------------------------------------------------------------------------ evaluation
def confusion_matrix(y_true: np.ndarray, y_pred: np.ndarray) -> np.ndarray:
    """Counts, shape (4, 4): row = true class, column = predicted class (``INTENTS`` order)."""
    cm = np.zeros((N_INTENTS, N_INTENTS), dtype=np.int64)
    np.add.at(cm, (np.asarray(y_true), np.asarray(y_pred)), 1)
    return cm


def per_class_accuracy(cm: np.ndarray) -> np.ndarray:
    """Recall of each class, shape (4,); NaN for a class absent from the data."""
    totals = cm.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(totals > 0, np.diag(cm) / np.maximum(totals, 1), np.nan)


def balanced_accuracy(cm: np.ndarray) -> float:
    """Mean per-class accuracy over the classes present."""
    return float(np.nanmean(per_class_accuracy(cm)))


def _per_class(cm: np.ndarray) -> dict[str, float | None]:
    return {k: (None if math.isnan(v) else round(float(v), 4)) for k, v in zip(INTENTS, per_class_accuracy(cm),
                                                                              strict=True)}


def steady_mask(labels: np.ndarray, settle_steps: int) -> np.ndarray:
    """True where the label has not changed within the last ``settle_steps`` steps (and since the reset)."""
    lab = np.asarray(labels)
    idx = np.arange(lab.size)
    marks = np.concatenate([[0], np.flatnonzero(np.diff(lab) != 0) + 1])  # first step of each run of one label
    since = idx - marks[np.searchsorted(marks, idx, side="right") - 1]
    return since >= settle_steps


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Held-out accuracy and latency of an estimator."""

    users: tuple[str, ...]
    terrains: tuple[str, ...]
    seconds: float
    """Simulated seconds evaluated."""
    confusion: np.ndarray
    """Counts (4, 4), every step; rows true, columns predicted."""
    confusion_steady: np.ndarray
    """Counts (4, 4) of steps at least one window after the last label change."""
    per_user_accuracy: dict[str, float]
    """Balanced accuracy per user (every step)."""
    latency_ms: np.ndarray
    """Wall time of every ``update`` call (ms), shape (T,)."""

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable figures."""
        return {
            "users": list(self.users), "terrains": list(self.terrains), "seconds": round(self.seconds, 2),
            "accuracy_per_class": _per_class(self.confusion),
            "balanced_accuracy": round(balanced_accuracy(self.confusion), 4),
            "accuracy": round(float(np.trace(self.confusion) / self.confusion.sum()), 4),
            "steady_accuracy_per_class": _per_class(self.confusion_steady),
            "steady_balanced_accuracy": round(balanced_accuracy(self.confusion_steady), 4),
            "per_user_balanced_accuracy": {k: round(v, 4) for k, v in self.per_user_accuracy.items()},
            "confusion": self.confusion.tolist(),
            "latency_ms_mean": round(float(self.latency_ms.mean()), 4),
            "latency_ms_p99": round(float(np.percentile(self.latency_ms, 99)), 4),
        }

    def report(self) -> str:
        """A plain-text table: per-class accuracy, confusion matrix, latency."""
        acc, steady = per_class_accuracy(self.confusion), per_class_accuracy(self.confusion_steady)
        lines = [(f"held-out users {', '.join(self.users)}; terrains {', '.join(self.terrains)}; "
                  f"{self.seconds:.0f} s simulated, zero torque"),
                 f"{'class':<8s} {'steps':>7s} {'accuracy':>9s} {'steady':>7s}"]
        for i, name in enumerate(INTENTS):
            lines.append(f"{name:<8s} {int(self.confusion[i].sum()):7d} {acc[i]:9.3f} {steady[i]:7.3f}")
        lines.append(f"{'balanced':<8s} {int(self.confusion.sum()):7d} {balanced_accuracy(self.confusion):9.3f} "
                     f"{balanced_accuracy(self.confusion_steady):7.3f}")
        lines.append("(steady: steps at least one window after the last change of the true intent)")
        lines.append("confusion (rows true, columns predicted): " + " ".join(f"{n:>7s}" for n in INTENTS))
        for i, name in enumerate(INTENTS):
            lines.append(f"  {name:<8s}" + " " * 34 + " ".join(f"{c:7d}" for c in self.confusion[i]))
        lines.append("balanced accuracy per user: "
                     + ", ".join(f"{u} {a:.3f}" for u, a in self.per_user_accuracy.items()))
        lines.append(f"update() latency: mean {self.latency_ms.mean():.4f} ms, "
                     f"p99 {np.percentile(self.latency_ms, 99):.4f} ms, max {self.latency_ms.max():.4f} ms "
                     f"over {self.latency_ms.size} calls")
        return "\n".join(lines)


def evaluate(estimator: IntentEstimator | None = None, *, users: Sequence[str] | None = None,
             terrains: Sequence[str] = TRAIN_TERRAINS, seconds_scale: float = 1.0, seed: int = 12345,
             log: Any = None, cache: str | Path | None = None) -> Evaluation:
    """Accuracy of ``estimator`` (default: the shipped one) on held-out users under zero torque.

    The estimator runs online (``reset`` then ``update`` every step, as the wrapper does) and every
    ``update`` call is timed with ``time.perf_counter_ns``.

    Args:
        estimator: the estimator to evaluate; None loads ``agents/intent_estimator.npz``.
        users: users to evaluate; None means ``users_in_split("heldout")``.
        terrains: terrains rolled out for every user.
        seconds_scale: multiplies ``TERRAIN_SECONDS``.
        seed: root seed of the sessions (different from training seeds by default).
        log: callable taking one string (progress), or None.
        cache: rollout cache, as in :func:`collect`.
    """
    from olive_bench.envs.registration import users_in_split

    est = estimator if estimator is not None else IntentEstimator.load_shipped()
    names = tuple(users) if users is not None else users_in_split("heldout")
    seconds = {t: TERRAIN_SECONDS[t] * seconds_scale for t in terrains}
    rollouts = collect(names, terrains, ("zero",), seconds, seed, log=log, cache=cache)
    cm = np.zeros((N_INTENTS, N_INTENTS), dtype=np.int64)
    cm_steady = np.zeros_like(cm)
    per_user: dict[str, np.ndarray] = {u: np.zeros_like(cm) for u in names}
    latency: list[np.ndarray] = []
    for obs, lab, (user, _, _) in zip(rollouts.observations, rollouts.labels, rollouts.groups, strict=True):
        est.reset()
        pred = np.empty(lab.size, dtype=np.int64)
        ns = np.empty(lab.size, dtype=np.int64)
        for t in range(lab.size):
            o = obs[t]
            t0 = time.perf_counter_ns()
            p = est.update(o)
            ns[t] = time.perf_counter_ns() - t0
            pred[t] = int(np.argmax(p))
        c = confusion_matrix(lab, pred)
        cm += c
        per_user[user] += c
        keep = steady_mask(lab, est.window_steps)
        cm_steady += confusion_matrix(lab[keep], pred[keep])
        latency.append(ns / 1e6)
    return Evaluation(users=names, terrains=tuple(terrains), seconds=rollouts.seconds, confusion=cm,
                      confusion_steady=cm_steady, per_user_accuracy={u: balanced_accuracy(c) for u, c in per_user.items()},
                      latency_ms=np.concatenate(latency))


# ------------------------------------------------------------------------------------------ command line
def _agents_folder() -> Path:
    from olive_bench.agents.cards import agents_dir

    return agents_dir()


def main(argv: Sequence[str] | None = None) -> int:
    """``train`` or ``evaluate`` the intent estimator (see ``--help``)."""
    parser = argparse.ArgumentParser(prog="python -m olive_bench.agents.intent", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    tr = sub.add_parser("train", help="roll out training users, fit, write the .npz (and a .json of metadata)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--out", type=Path, default=None, help="output .npz (default: agents/intent_estimator.npz)")
    tr.add_argument("--window-steps", type=int, default=DEFAULT_WINDOW_STEPS)
    tr.add_argument("--hidden", type=int, default=TrainConfig.hidden)
    tr.add_argument("--iterations", type=int, default=TrainConfig.iterations)
    tr.add_argument("--emg", action="store_true", help="also use the EMG envelopes as features")
    tr.add_argument("--seconds-scale", type=float, default=1.0, help="scale every rollout length (quick runs)")
    tr.add_argument("--cache", type=Path, default=None, help="rollout cache .npz (read if present, else written)")
    tr.add_argument("--eval-cache", type=Path, default=None, help="held-out rollout cache .npz")
    tr.add_argument("--no-evaluate", action="store_true", help="skip the held-out evaluation stored in the .json")
    ev = sub.add_parser("evaluate", help="per-class accuracy on held-out users and update() latency")
    ev.add_argument("--model", type=Path, default=None, help=".npz to evaluate (default: the shipped one)")
    ev.add_argument("--seconds-scale", type=float, default=1.0)
    ev.add_argument("--seed", type=int, default=12345)
    ev.add_argument("--cache", type=Path, default=None, help="held-out rollout cache .npz")
    ev.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = parser.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, flush=True)

    if args.command == "train":
        config = TrainConfig(seed=args.seed, window_steps=args.window_steps, use_emg=args.emg, hidden=args.hidden,
                             iterations=args.iterations, seconds_scale=args.seconds_scale)
        out = args.out if args.out is not None else _agents_folder() / DEFAULT_FILE
        model, meta = train(config, log=log, cache=args.cache)
        save_model(model, out)
        log(f"wrote {out} ({out.stat().st_size / 1024:.1f} KiB)")
        if not args.no_evaluate:
            result = evaluate(IntentEstimator(model), log=log, cache=args.eval_cache)
            log(result.report())
            meta["heldout_evaluation"] = result.summary()
            meta["heldout_evaluation"]["command"] = "python -m olive_bench.agents.intent evaluate"
        meta_path = out.with_suffix(".json")
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        log(f"wrote {meta_path}")
        return 0
    est = IntentEstimator.load(args.model) if args.model is not None else IntentEstimator.load_shipped()
    result = evaluate(est, seconds_scale=args.seconds_scale, seed=args.seed, log=log, cache=args.cache)
    print(result.report())
    if args.json is not None:
        args.json.write_text(json.dumps(result.summary(), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
