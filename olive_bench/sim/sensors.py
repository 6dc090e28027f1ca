"""The device's sensors: IMUs at 1 kHz, hip encoders, 8-channel surface EMG, actuator-force vibration.

Every sensor reads the physics (or the physiology), never the gait plan, and adds the nuisances a
real device has. All randomness comes from the generator passed in, so a seed fixes every sample.

EMG (DOMAIN.md section 4): four muscles per side, channel order
``gluteus_maximus, rectus_femoris, biceps_femoris, vastus_lateralis`` for the left leg then the right.
Each muscle's excitation is a mix of the agonist activation of the joints it crosses plus
co-contraction; activation follows first-order dynamics (10 ms activation, 40 ms deactivation,
activation-dependent) after a 20 ms electromechanical delay. The reported value is the envelope
(rectified, low-passed raw sEMG) in units of maximal voluntary contraction, including per-session
electrode gain, slow drift, multiplicative envelope noise, an additive noise floor, and fatigue,
which raises the amplitude for the same force.
"""

from __future__ import annotations

import math

import numpy as np

EMG_CHANNELS = ("gluteus_maximus", "rectus_femoris", "biceps_femoris", "vastus_lateralis")
EMG_DELAY_STEPS = 2
"""Electromechanical delay in control periods (20 ms)."""
EMG_TAU_ACT_S = 0.010
EMG_TAU_DEACT_S = 0.040
EMG_ENVELOPE_NOISE = 0.12
"""Relative standard deviation of the envelope (band-limited noise after a 3-10 Hz low-pass)."""
EMG_FLOOR_MVC = 0.01
"""Additive noise floor (fraction of MVC)."""
EMG_FATIGUE_GAIN = 1.5
"""Relative amplitude rise per unit of fatigue for the same force."""
# Excitation of each muscle from [hip extension, hip flexion, knee extension, knee flexion] agonist
# activations and the co-contraction of [hip, knee]: rows are muscles.
_MIX_AGONIST = np.array([
    [1.0, 0.0, 0.0, 0.0],   # gluteus maximus: hip extensor
    [0.0, 0.6, 0.4, 0.0],   # rectus femoris: hip flexor, knee extensor
    [0.5, 0.0, 0.0, 0.5],   # biceps femoris: hip extensor, knee flexor
    [0.0, 0.0, 1.0, 0.0],   # vastus lateralis: knee extensor
])
_MIX_COCONTRACTION = np.array([[0.5, 0.0], [0.3, 0.3], [0.3, 0.3], [0.0, 0.5]])
_AGONIST_JOINT = np.array([0, 0, 1, 1])
"""Joint (hip 0, knee 1) of each agonist column."""
_FLEXOR_COLUMN = np.array([False, True, False, True])
"""Whether each agonist column is a flexor (active when the joint's torque is positive)."""

IMU_ACC_NOISE = 0.08
"""Accelerometer white noise per 1 kHz sample (m/s^2)."""
IMU_GYRO_NOISE = 0.01
"""Gyroscope white noise per 1 kHz sample (rad/s)."""
IMU_ACC_BIAS = 0.05
IMU_GYRO_BIAS = 0.005
ENCODER_RESOLUTION_RAD = 2.0 * math.pi / 16384
"""14-bit absolute encoder."""
ENCODER_VEL_NOISE = 0.01
VIBRATION_NOISE_N = 0.2


class EmgSynthesizer:
    """Eight-channel surface EMG envelope from joint-level activations."""

    def __init__(self, noise_scale: float, gain_sd: float, drift_per_min: float) -> None:
        self.noise_scale = noise_scale
        self.gain_sd = gain_sd
        self.drift_per_min = drift_per_min
        self.activation = np.zeros(8)
        self._delay = np.zeros((EMG_DELAY_STEPS, 8))
        self.gain = np.ones(8)
        self.drift = np.zeros(8)
        self._noise = np.zeros(8)

    def reset(self, rng: np.random.Generator) -> None:
        """New session: fresh electrode placement (gain) and no drift."""
        self.gain = np.exp(rng.normal(0.0, self.gain_sd, 8))
        self.drift[:] = 0.0
        self.activation[:] = 0.0
        self._delay[:] = 0.0
        self._noise[:] = 0.0

    def excitation(self, a_net: np.ndarray, a_cc: np.ndarray, tau_mean: np.ndarray) -> np.ndarray:
        """(8,) muscle excitations from joint activations (2, 3) and the user's mean torque (2, 3), whose
        sign says which muscle group (flexors or extensors) is the agonist."""
        flexing = tau_mean[:, :2] > 0  # (2, 2) hip, knee
        # [hip extension, hip flexion, knee extension, knee flexion] agonist activations, (2, 4)
        ago = a_net[:, _AGONIST_JOINT] * np.where(flexing[:, _AGONIST_JOINT], _FLEXOR_COLUMN, ~_FLEXOR_COLUMN)
        u = ago @ _MIX_AGONIST.T + a_cc[:, :2] @ _MIX_COCONTRACTION.T  # (2, 4)
        return np.clip(u.ravel(), 0.0, 1.0)

    def step(self, excitation: np.ndarray, fatigue: np.ndarray, dt: float, rng: np.random.Generator) -> np.ndarray:
        """Advance one control period; returns the (8,) envelope in units of MVC."""
        delayed = self._delay[0].copy()
        self._delay[:-1] = self._delay[1:]
        self._delay[-1] = excitation
        a = self.activation
        scale = 0.5 + 1.5 * a
        tau = np.where(delayed > a, EMG_TAU_ACT_S * scale, EMG_TAU_DEACT_S / scale)
        a += (delayed - a) * (1.0 - np.exp(-dt / tau))
        z = rng.standard_normal(24)  # drift, envelope noise, noise floor
        # slow drift: a random walk of the relative amplitude
        self.drift += z[:8] * (self.drift_per_min * math.sqrt(dt / 60.0))
        # envelope noise: first-order band-limited (about 5 Hz) multiplicative noise
        k = 1.0 - math.exp(-dt * 2 * math.pi * 5.0)
        self._noise += k * (z[8:16] * math.sqrt(2.0 / k) - self._noise)
        fat = np.repeat(fatigue, 4)
        amp = a * self.gain * (1.0 + self.drift) * (1.0 + EMG_FATIGUE_GAIN * fat)
        noisy = amp * (1.0 + EMG_ENVELOPE_NOISE * self.noise_scale * self._noise)
        return np.maximum(noisy, 0.0) + (EMG_FLOOR_MVC * self.noise_scale) * np.abs(z[16:])


class DeviceSensors:
    """IMU, encoder and vibration processing of the raw 1 kHz physics samples."""

    def __init__(self, imu_noise: float) -> None:
        self.imu_noise = imu_noise
        self.bias = np.zeros(12)
        unit = np.array(([IMU_ACC_NOISE] * 3 + [IMU_GYRO_NOISE] * 3) * 2)
        self._noise_sd = unit * imu_noise

    def reset(self, rng: np.random.Generator) -> None:
        """New session: new IMU biases."""
        self.bias = rng.normal(0.0, 1.0, 12) * np.array(([IMU_ACC_BIAS] * 3 + [IMU_GYRO_BIAS] * 3) * 2)

    def imu(self, true: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy 1 kHz samples (n, 12) from the true ones: left accelerometer xyz, left gyroscope xyz,
        right accelerometer, right gyroscope (m/s^2, rad/s)."""
        return true + self.bias + rng.standard_normal(true.shape) * self._noise_sd

    @staticmethod
    def encoders(q: np.ndarray, dq: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Quantised hip angles (2,) (rad) and noisy velocities (2,) (rad/s)."""
        qm = np.round(q / ENCODER_RESOLUTION_RAD) * ENCODER_RESOLUTION_RAD
        return qm, dq + rng.normal(0.0, ENCODER_VEL_NOISE, 2)

    @staticmethod
    def vibration(strut_force: np.ndarray, prev_last: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """RMS (N) of the 1 kHz first difference of the strut force magnitude, per side.

        Args:
            strut_force: (n, 2, 3) strut forces over one control period (N).
            prev_last: (2, 3) the last sample of the previous period.
        """
        f = np.concatenate([prev_last[None], strut_force], axis=0)
        mag = np.sqrt(np.einsum("nsk,nsk->ns", f, f))  # (n+1, 2)
        d = mag[1:] - mag[:-1]
        return np.sqrt(np.einsum("ns,ns->s", d, d) / d.shape[0]) + np.abs(rng.standard_normal(2)) * VIBRATION_NOISE_N
