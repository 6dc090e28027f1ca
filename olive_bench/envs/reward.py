"""The paper's shaped reward r_t (eq:reward), from the device's sensor readings only.

Three terms, each on [0, 1]: the decrease of the smoothed mean EMG, an effort proxy (thigh IMU
variance and left-right EMG asymmetry) and a stability term (forward-acceleration sway and the
asymmetry of the hip encoders' running ranges). ``ShapedReward`` keeps their running averages for one
session; ``HipExoEnv`` owns one. A module of its own so that it is compiled with the simulator's
modules (``olive_bench/native.py``); the environment class itself stays Python, as Gymnasium inspects it.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim.kernels import kernels
from olive_bench.sim.simulator import CONTROL_PERIOD_S, StepOutput

_ACC: Final = np.array([0, 1, 2, 6, 7, 8])
_FORWARD_ACC: Final = np.array([0, 6])
REWARD_TERMS: Final = ("emg_decrease", "effort_proxy", "stability")
DEFAULT_REWARD_WEIGHTS = (0.4, 0.3, 0.3)
EMG_DELTA_SCALE: Final = 0.002
"""Step-to-step change of the smoothed mean EMG (MVC) that maps to 0.5 + 0.5 tanh(1) in the EMG term."""
IMU_VARIANCE_REF: Final = 25.0
"""Thigh accelerometer-magnitude variance ((m/s^2)^2) that saturates the effort proxy's IMU part."""
SWAY_REF: Final = 4.0
"""RMS forward acceleration deviation (m/s^2) that saturates the stability term's CoM part."""
SMOOTHING_S: Final = 0.5
"""Time constant of the running sensor averages used by the reward (s)."""
_SMOOTHING_GAIN: Final = 1.0 - math.exp(-CONTROL_PERIOD_S / SMOOTHING_S)
HIP_RANGE_MEMORY_S: Final = 1.5
"""Time constant over which the running hip range forgets old extremes (s)."""
_RANGE_DECAY: Final = 1.0 - math.exp(-CONTROL_PERIOD_S / HIP_RANGE_MEMORY_S)


def _imu_statistics(imu: np.ndarray) -> tuple[float, float]:
    """The mean forward acceleration (m/s^2) and the accelerometer-magnitude variance ((m/s^2)^2) of the
    samples ``imu`` (n, 12): the compiled kernel where built, else the two NumPy references below."""
    if kernels is not None:
        return kernels.imu_statistics(imu)
    return _forward_acceleration(imu), _acceleration_variance(imu)


def _forward_acceleration(imu: np.ndarray) -> float:
    """Mean forward acceleration (m/s^2) of both thigh accelerometers over the samples ``imu`` (n, 12)."""
    forward = imu[:, _FORWARD_ACC]
    return float(np.add.reduce(forward, axis=None)) / forward.size  # as forward.mean(), without its wrapper


def _acceleration_variance(imu: np.ndarray) -> float:
    """Variance over the samples of each thigh's accelerometer magnitude, averaged over both thighs
    ((m/s^2)^2), from the samples ``imu`` (n, 12); the arithmetic of ``mag.var(axis=0).mean()``."""
    acc = imu[:, _ACC].reshape(-1, 2, 3)
    mag = np.sqrt(np.einsum("nsk,nsk->ns", acc, acc))  # (n, 2) accelerometer magnitudes
    n = mag.shape[0]
    dev = mag - np.add.reduce(mag, axis=0, keepdims=True) / n
    dev *= dev
    var_left, var_right = (np.add.reduce(dev, axis=0) / n).tolist()
    return (var_left + var_right) / 2


@mypyc_attr(serializable=True)
class ShapedReward:
    """The shaped reward of one session, with the running sensor averages its terms read.

    ``weights``: the terms' weights (emg_decrease, effort_proxy, stability), non-negative, not all zero."""

    def __init__(self, weights: tuple[float, float, float]) -> None:
        self.weights = weights
        self._emg_bar = 0.0
        self._imu_var = 0.0
        self._emg_asym = 0.0
        self._fwd_mean = 0.0
        self._sway = 0.0
        self._hip_hi = [0.0, 0.0]
        self._hip_lo = [0.0, 0.0]

    def reset(self, out: StepOutput) -> None:
        """Start the running averages from a session's first control period ``out``."""
        self._emg_bar = float(out.emg.mean())
        self._imu_var = 0.0
        self._emg_asym = 0.0
        self._fwd_mean = _imu_statistics(out.imu)[0]
        self._sway = 0.0
        self._hip_hi = out.hip_angle.tolist()
        self._hip_lo = out.hip_angle.tolist()

    def step(self, out: StepOutput) -> tuple[float, dict[str, float]]:
        """The shaped reward and its three terms, each on [0, 1], for the control period ``out``."""
        k = _SMOOTHING_GAIN
        emg = out.emg.tolist()
        left, right = sum(emg[:4]), sum(emg[4:])
        emg_prev = self._emg_bar
        self._emg_bar += k * ((left + right) / 8.0 - self._emg_bar)
        emg_term = 0.5 + 0.5 * math.tanh((emg_prev - self._emg_bar) / EMG_DELTA_SCALE)
        # effort proxy: IMU variance and contralateral load (EMG) asymmetry
        fwd, acc_var = _imu_statistics(out.imu)
        self._imu_var += k * (acc_var - self._imu_var)
        self._emg_asym += k * (abs(left - right) / max(left + right, 1e-6) - self._emg_asym)
        effort = min(1.0, 0.5 * min(self._imu_var / IMU_VARIANCE_REF, 1.0) + 0.5 * self._emg_asym)
        # stability: CoM sway proxy and bilateral step asymmetry from the hip encoders
        self._fwd_mean += k * (fwd - self._fwd_mean)
        self._sway += k * ((fwd - self._fwd_mean) ** 2 - self._sway)
        sway = min(1.0, math.sqrt(self._sway) / SWAY_REF)
        ranges = []
        for side, q in enumerate(out.hip_angle.tolist()):  # running hip range over about a stride
            hi, lo = self._hip_hi[side], self._hip_lo[side]
            shrink = _RANGE_DECAY * (hi - lo)
            hi, lo = max(q, hi - shrink), min(q, lo + shrink)
            self._hip_hi[side], self._hip_lo[side] = hi, lo
            ranges.append(hi - lo)
        step_asym = abs(ranges[0] - ranges[1]) / max(ranges[0] + ranges[1], 1e-6)
        phi = min(1.0, math.sqrt(0.5 * (sway**2 + step_asym**2)))
        terms = {"emg_decrease": emg_term, "effort_proxy": effort, "stability": phi}
        w1, w2, w3 = self.weights
        reward = (w1 * emg_term + w2 * (1.0 - effort) + w3 * (1.0 - phi)) / (w1 + w2 + w3)
        return float(reward), terms
