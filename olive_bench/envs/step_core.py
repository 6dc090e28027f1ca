"""The per-control-step work of ``HipExoEnv``, compiled with mypyc (``olive_bench.native``).

``HipExoEnv`` stays a Python class: Gymnasium's passive checker calls ``inspect.signature`` on its
``reset`` and ``step``, which fails on compiled methods. Its ``step`` hands each control step to
``StepCore``: the action's checks, the simulator's step, the observation, the shaped reward, the
stall flag and the ``info`` dict, which as Python bytecode cost about 12,000 instructions a step more
(README, "Speed").
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.envs.reward import ShapedReward
from olive_bench.sim.kernels import kernels
from olive_bench.sim.progress import StallMonitor
from olive_bench.sim.simulator import ExoSimulator, StepOutput

OBS_HIGH = np.array([200.0] * 3 + [50.0] * 3 + [200.0] * 3 + [50.0] * 3 + [math.pi] * 2 + [40.0] * 2 + [5.0] * 8
                    + [2000.0] * 2 + [1.0] * 4, dtype=np.float32)
"""(30,) upper bounds of the observation (``HipExoEnv``'s docstring gives the layout)."""
OBS_LOW = np.concatenate([-OBS_HIGH[:16], np.zeros(14, dtype=np.float32)])
"""(30,) lower bounds: symmetric for the IMU and the hip encoders, zero for EMG, vibration and context."""
_OBS_LOW_F64, _OBS_HIGH_F64 = OBS_LOW.astype(np.float64), OBS_HIGH.astype(np.float64)  # the kernel's bounds
OBS_SIZE: Final = 30


def observation(out: StepOutput, oracle: bool) -> np.ndarray:
    """The (30,) float32 observation of the control period ``out``, clipped to the bounds and never
    NaN; the context one-hot is set only where ``oracle``."""
    if kernels is not None:
        obs32: np.ndarray = np.empty(OBS_SIZE, dtype=np.float32)
        kernels.observation(out.imu, out.hip_angle, out.hip_velocity, out.emg, out.vibration,
                            out.intent_index if oracle else -1, _OBS_LOW_F64, _OBS_HIGH_F64, obs32)
        return obs32
    return observation_reference(out, oracle)


def observation_reference(out: StepOutput, oracle: bool) -> np.ndarray:
    """``observation`` in NumPy: the reference that the compiled kernel reproduces."""
    obs: np.ndarray = np.empty(OBS_SIZE, dtype=np.float64)
    obs[0:12] = np.add.reduce(out.imu, axis=0) / out.imu.shape[0]  # the mean of the 1 kHz samples
    obs[12:14] = out.hip_angle
    obs[14:16] = out.hip_velocity
    obs[16:24] = out.emg
    obs[24:26] = out.vibration
    obs[26:30] = 0.0
    if oracle:
        obs[26 + out.intent_index] = 1.0
    # a sum is finite only if every element is (a huge finite sum would merely take the slow path,
    # which leaves finite elements unchanged)
    if not math.isfinite(float(np.add.reduce(obs))):
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
    np.maximum(obs, OBS_LOW, out=obs)  # as np.clip(obs, OBS_LOW, OBS_HIGH), without its wrapper
    np.minimum(obs, OBS_HIGH, out=obs)
    return obs.astype(np.float32)


def checked_action(action: Any) -> list[float]:
    """The action's two values (left, right) as floats (via a float64 array); ``ValueError`` for a wrong
    shape or a NaN or infinite value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (2,):
        raise ValueError(f"action must have shape (2,) (left, right hip torque fraction); got shape {a.shape}")
    values: list[float] = a.tolist()
    if not (math.isfinite(values[0]) and math.isfinite(values[1])):
        raise ValueError(f"action must be finite; got {values}")
    return values


@mypyc_attr(serializable=True)
class StepCore:
    """One environment's per-step state beside its simulator: the shaped reward's running averages,
    the walking-step count and the stall monitor.

    ``weights``: the reward terms' weights; ``oracle``: whether the observation carries the context."""

    def __init__(self, weights: tuple[float, float, float], oracle: bool, stall: StallMonitor) -> None:
        self.shaped = ShapedReward(weights)
        self.oracle = oracle
        self.stall = stall
        self.walking_steps = 0
        self.stalled = False

    def reset(self, sim: ExoSimulator, out: StepOutput) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a session from ``sim``'s first control period ``out``: its observation and info."""
        self.walking_steps = 0
        self.stall.reset(float(out.com[0]))
        self.stalled = False
        self.shaped.reset(out)
        _, terms = self.shaped.step(out)
        return observation(out, self.oracle), self.info(sim, out, terms)

    def step(self, sim: ExoSimulator, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step of ``sim`` under ``action``: Gymnasium's five-tuple (never truncated here)."""
        out = sim.step(checked_action(action))
        strikes = out.heel_strike.tolist()
        self.walking_steps += int(strikes[0]) + int(strikes[1])
        self.stalled = self.stall.update(float(out.com[0]))
        obs = observation(out, self.oracle)
        reward, terms = self.shaped.step(out)
        return obs, reward, bool(out.fall), False, self.info(sim, out, terms)

    def info(self, sim: ExoSimulator, out: StepOutput, terms: dict[str, float]) -> dict[str, Any]:
        """The ``info`` dict of the control period ``out`` (``HipExoEnv``'s docstring lists its keys)."""
        return {
            "metabolic_rate": out.metabolic_rate,
            "human_hip_torque": out.human_hip_torque,
            "human_joint_torque": out.human_joint_torque,
            "exo_torque": out.exo_torque,
            "com": out.com,
            "com_velocity": out.com_velocity,
            "com_acceleration": out.com_acceleration,
            "com_jerk": out.com_jerk,
            "guide_force": out.guide_force,
            "guide_power": out.guide_power,
            "gait_phase": out.gait_phase,
            "heel_strike": out.heel_strike,
            "walking_steps": self.walking_steps,
            "terrain": out.terrain,
            "intent": out.intent,
            "fall": out.fall,
            "stalled": self.stalled,
            "fatigue": out.fatigue,
            "safety_events": sim.safety.as_dict(),
            "reward_terms": terms,
            "user": sim.user.name,
            "time_s": sim.time,
        }
