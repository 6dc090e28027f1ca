"""One session of one agent: the act -> step -> observe loop, the ground-truth recording and its metrics.

The agent sees the observation and the reward only; this module reads the ground truth from ``info``
(and the feet's positions from the simulator, for the margin of stability) and reduces it to the
per-session record stored in a result file (``$defs/session`` of ``olive_bench/leaderboard/schema.json``).
Compute time is measured around
``act`` and ``observe`` only.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from olive_bench.agents.base import AgentContext, Transition
from olive_bench.harness import metrics
from olive_bench.sim.progress import MIN_WINDOW_SPEED_MPS, STALL_WINDOW_S, window_speeds
from olive_bench.sim.terrain import INTENTS

CONTROL_HZ = 100.0
"""Control rate of every HipExo environment (Hz): the sampling rate of the recorded series."""
TERRAIN_OF_INTENT = {"walk": "flat", "climb": "stairs", "slope": "slope", "uneven": "uneven"}
"""Per-terrain breakdown keys (the paper's four conditions) of each ground-truth intent."""
LEARNING_CURVE_BIN_STEPS = metrics.DEFAULT_BIN_STEPS
"""Walking steps per learning-curve bin."""
MIN_STRIDE_SAMPLES = 20
"""Strides shorter than this many control steps (0.2 s) are not scored (a stumble, not a stride)."""
LEG_LENGTH_PER_HEIGHT = 0.53
"""Hip-joint height as a fraction of body height (thigh 0.245 + shank 0.246 + ankle 0.039, DOMAIN.md 3)."""
PROGRESS_EVERY_STEPS = 25
"""Walking steps between two progress callbacks."""
_CHUNK = 8192
_COLUMNS = {"metabolic": 1, "walking_steps": 1, "com": 3, "com_velocity": 3, "com_jerk": 3, "intent": 1,
            "heel_strike": 2, "guide_force": 3, "guide_power": 1, "exo_torque": 2, "reward": 1, "latency": 1,
            "mos": 1}


class _Recorder:
    """Growable (T, k) float64 buffers, one per recorded quantity."""

    def __init__(self) -> None:
        self.n = 0
        self.cap = _CHUNK
        self.buf = {k: np.zeros((self.cap, c)) for k, c in _COLUMNS.items()}

    def row(self) -> int:
        if self.n == self.cap:
            self.cap *= 2
            for k, v in self.buf.items():  # in place: callers may hold a reference to the dict
                self.buf[k] = np.concatenate([v, np.zeros_like(v)])
        self.n += 1
        return self.n - 1

    def get(self, key: str) -> np.ndarray:
        v = self.buf[key][: self.n]
        return v[:, 0] if v.shape[1] == 1 else v


def _leading_ankle_x(env: Any) -> float:
    """Forward position of the leading ankle (m): the front of the base of support at heel strike."""
    sim = env.unwrapped.sim
    return float(np.max(sim.data.xpos[sim.h.foot_bodies, 0]))


def run_session(env: Any, agent: Any, context: AgentContext, env_seed: int, agent_seed: int,
                walking_steps: int, max_control_steps: int,
                progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Walk one session and return its record (``$defs/session`` of the leaderboard schema).

    Args:
        env: A made HipExo environment (wrappers allowed); it is reset with ``env_seed``.
        agent: An :class:`~olive_bench.agents.base.Agent`; ``reset(agent_seed, context)`` is called first.
        walking_steps: The session ends once this many walking steps (heel strikes) are done.
        max_control_steps: The session also ends after this many control steps (a stuck walker).
        progress: Called with the number of walking steps newly done, every few walking steps.
    """
    obs, info = env.reset(seed=env_seed)
    agent.reset(agent_seed, context)
    height = float(_user_height(info["user"]))
    rec = _Recorder()
    buf = rec.buf
    done_steps = reported = 0
    fell = truncated = False
    clock = time.perf_counter
    while done_steps < walking_steps and rec.n < max_control_steps:
        t0 = clock()
        action = agent.act(obs)
        t1 = clock()
        next_obs, reward, terminated, truncated, info = env.step(action)
        t2 = clock()
        agent.observe(Transition(obs, action, float(reward), next_obs, bool(terminated), bool(truncated)))
        t3 = clock()
        i = rec.row()
        buf["latency"][i] = (t1 - t0) + (t3 - t2)
        buf["metabolic"][i] = info["metabolic_rate"]
        buf["walking_steps"][i] = info["walking_steps"]
        buf["com"][i] = info["com"]
        buf["com_velocity"][i] = info["com_velocity"]
        buf["com_jerk"][i] = info["com_jerk"]
        buf["intent"][i] = INTENTS.index(info["intent"])
        strike = info["heel_strike"]
        buf["heel_strike"][i] = strike
        buf["guide_force"][i] = info["guide_force"]
        buf["guide_power"][i] = info["guide_power"]
        buf["exo_torque"][i] = info["exo_torque"]
        buf["reward"][i] = reward
        buf["mos"][i] = _leading_ankle_x(env) if strike.any() else math.nan
        done_steps = int(info["walking_steps"])
        obs = next_obs
        if progress is not None and done_steps - reported >= PROGRESS_EVERY_STEPS:
            progress(done_steps - reported)
            reported = done_steps
        if terminated or truncated:
            fell = bool(info["fall"])
            break
    if progress is not None and done_steps > reported:
        progress(done_steps - reported)
    record = summarise(rec, height)
    record.update(env_seed=int(env_seed), agent_seed=int(agent_seed), walking_steps=done_steps,
                  control_steps=rec.n, sim_time_s=rec.n / CONTROL_HZ, fell=fell,
                  complete=done_steps >= walking_steps, safety_events={k: int(v) for k, v in info["safety_events"].items()})
    return record


def _user_height(user: str) -> float:
    from olive_bench.specs import load_user

    return load_user(user).height_m


def _strides(strikes: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) control-step index pairs between successive right heel strikes."""
    at = np.flatnonzero(strikes[:, 1] > 0)
    return [(int(a), int(b)) for a, b in itertools.pairwise(at) if b - a >= MIN_STRIDE_SAMPLES]


def _detrended(values: np.ndarray) -> np.ndarray:
    t = np.arange(values.size, dtype=float)
    slope, intercept = np.polyfit(t, values, 1)
    return values - (slope * t + intercept)


def _stride_metrics(com: np.ndarray, com_velocity: np.ndarray, start: int, end: int) -> tuple[float, float, float]:
    """SPARC, LDLJ of the sagittal CoM speed and the detrended CoM variance (m^2) of one stride."""
    speed = np.hypot(com_velocity[start:end, 0], com_velocity[start:end, 2])
    window = com[start:end].copy()
    window[:, 2] = _detrended(window[:, 2])
    ldlj = metrics.log_dimensionless_jerk(speed, CONTROL_HZ)
    return metrics.sparc(speed, CONTROL_HZ), ldlj if math.isfinite(ldlj) else math.nan, metrics.com_variance(window)


def _nanmean(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def summarise(rec: _Recorder, height_m: float) -> dict[str, Any]:
    """Reduce a session's recording to its metrics (units in the field names)."""
    n = rec.n
    if n == 0:
        raise ValueError("a session recorded no control step")
    metabolic = rec.get("metabolic")
    com, vel = rec.get("com"), rec.get("com_velocity")
    intent = rec.get("intent").astype(int)
    strides = _strides(rec.get("heel_strike"))
    per_stride = [(s, e, *_stride_metrics(com, vel, s, e)) for s, e in strides]
    dt = 1.0 / CONTROL_HZ
    distance = float(np.sum(vel[:, 0]) * dt)
    windows = window_speeds(com[:, 0], dt, STALL_WINDOW_S)
    guide_positive_work = float(np.sum(np.clip(rec.get("guide_power"), 0.0, None)) * dt)
    heel = np.flatnonzero(np.isfinite(rec.get("mos")))
    omega0 = math.sqrt(metrics.STANDARD_GRAVITY / (LEG_LENGTH_PER_HEIGHT * height_m))
    mos = rec.get("mos")[heel] - (com[heel, 0] + vel[heel, 0] / omega0) if heel.size else np.array([])
    curve = metrics.learning_curve(rec.get("walking_steps"), metabolic, LEARNING_CURVE_BIN_STEPS)
    lat = metrics.latency_percentiles(rec.get("latency"))
    terrains: dict[str, dict[str, Any]] = {}
    for k, label in enumerate(INTENTS):
        mask = intent == k
        if not mask.any():
            continue
        mine = [p for p in per_stride if intent[p[0]] == k]
        terrains[TERRAIN_OF_INTENT[label]] = {
            "control_steps": int(mask.sum()),
            "metabolic_rate_w_per_kg": float(metabolic[mask].mean()),
            "sparc": _nanmean([p[2] for p in mine]),
            "ldlj": _nanmean([p[3] for p in mine]),
            "com_variance_m2": _nanmean([p[4] for p in mine]),
        }
    jerk = rec.get("com_jerk")
    return {
        "metabolic_rate_w_per_kg": float(metabolic.mean()),
        "learning_curve_w_per_kg": [None if not math.isfinite(v) else float(v) for v in curve],
        "sparc": _nanmean([p[2] for p in per_stride]),
        "ldlj": _nanmean([p[3] for p in per_stride]),
        "jerk_rms_m_per_s3": float(np.sqrt(np.mean(jerk[:, 0] ** 2 + jerk[:, 2] ** 2))),
        "com_variance_m2": _nanmean([p[4] for p in per_stride]),
        "margin_of_stability_m": float(np.mean(mos)) if mos.size else None,
        "strides": len(per_stride),
        "terrain": terrains,
        "guide_force_rms_n": float(np.sqrt(np.mean(np.sum(rec.get("guide_force") ** 2, axis=1)))),
        "guide_work_j_per_m": guide_positive_work / distance if distance > 0 else None,
        "exo_torque_rms_nm": float(np.sqrt(np.mean(rec.get("exo_torque") ** 2))),
        "reward_mean": float(rec.get("reward").mean()),
        "distance_m": distance,
        "stalled_windows": int(np.count_nonzero(windows < MIN_WINDOW_SPEED_MPS)),
        "slowest_window_speed_mps": float(windows.min()) if windows.size else None,
        "latency_ms": {"p50": lat["p50_ms"], "p99": lat["p99_ms"], "mean": lat["mean_ms"]},
    }
