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
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim.kernels import kernels

EMG_CHANNELS: Final = ("gluteus_maximus", "rectus_femoris", "biceps_femoris", "vastus_lateralis")
EMG_DELAY_STEPS: Final = 2
"""Electromechanical delay in control periods (20 ms)."""
EMG_TAU_ACT_S: Final = 0.010
EMG_TAU_DEACT_S: Final = 0.040
EMG_ENVELOPE_NOISE: Final = 0.12
"""Relative standard deviation of the envelope (band-limited noise after a 3-10 Hz low-pass)."""
EMG_FLOOR_MVC: Final = 0.01
"""Additive noise floor (fraction of MVC)."""
EMG_FATIGUE_GAIN: Final = 1.5
"""Relative amplitude rise per unit of fatigue for the same force."""
# Excitation of each muscle from [hip extension, hip flexion, knee extension, knee flexion] agonist
# activations and the co-contraction of [hip, knee]: rows are muscles.
_MIX_AGONIST: Final = np.array([
    [1.0, 0.0, 0.0, 0.0],   # gluteus maximus: hip extensor
    [0.0, 0.6, 0.4, 0.0],   # rectus femoris: hip flexor, knee extensor
    [0.5, 0.0, 0.0, 0.5],   # biceps femoris: hip extensor, knee flexor
    [0.0, 0.0, 1.0, 0.0],   # vastus lateralis: knee extensor
])
_MIX_COCONTRACTION: Final = np.array([[0.5, 0.0], [0.3, 0.3], [0.3, 0.3], [0.0, 0.5]])
_MIX_AGONIST_T: Final = _MIX_AGONIST.T
_MIX_COCONTRACTION_T: Final = _MIX_COCONTRACTION.T

IMU_ACC_NOISE: Final = 0.08
"""Accelerometer white noise per 1 kHz sample (m/s^2)."""
IMU_GYRO_NOISE: Final = 0.01
"""Gyroscope white noise per 1 kHz sample (rad/s)."""
IMU_ACC_BIAS: Final = 0.05
IMU_GYRO_BIAS: Final = 0.005
ENCODER_RESOLUTION_RAD: Final = 2.0 * math.pi / 16384
"""14-bit absolute encoder."""
ENCODER_VEL_NOISE: Final = 0.01
VIBRATION_NOISE_N: Final = 0.2
EMG_DRAWS: Final = 24
"""Standard normal draws per control period of ``EmgSynthesizer.step``: drift, envelope noise, noise floor."""
VIBRATION_DRAWS: Final = 2
"""Standard normal draws per control period of ``DeviceSensors.vibration``: one per side."""


def device_draws(samples: int) -> int:
    """Standard normal draws per control period of ``DeviceSensors.read`` with ``samples`` IMU samples:
    12 per sample, then one per encoder velocity."""
    return samples * 12 + 2


def _quantise(x: float, step: float) -> float:
    """``x`` rounded to a multiple of ``step`` (ties to even, as ``np.round``); non-finite ``x`` unchanged."""
    return round(x / step) * step if math.isfinite(x) else x


@mypyc_attr(serializable=True)
class EmgSynthesizer:
    """Eight-channel surface EMG envelope from joint-level activations.

    The per-channel state is kept in (8,) arrays that the compiled kernel (``_kernels.emg_step``) updates
    in place. The reference ``_step_reference`` does the same arithmetic in Python floats (with eight
    channels scalar arithmetic is cheaper than NumPy calls on (8,) arrays; only the exponential is taken
    from NumPy, whose vectorised ``exp`` may differ from ``math.exp`` in the last bit).
    """

    def __init__(self, noise_scale: float, gain_sd: float, drift_per_min: float) -> None:
        self.noise_scale = noise_scale
        self.gain_sd = gain_sd
        self.drift_per_min = drift_per_min
        self.activation = np.zeros(8)
        """(8,) muscle activations (fraction of MVC)."""
        self._delay = np.zeros((EMG_DELAY_STEPS, 8))
        """Excitations (8,) of the last EMG_DELAY_STEPS periods, oldest first."""
        self.gain = np.ones(8)
        """(8,) electrode gains of the session."""
        self.drift = np.zeros(8)
        """(8,) relative amplitude drift."""
        self._noise = np.zeros(8)
        self._constants_cache: tuple[float, np.ndarray] | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """New session: fresh electrode placement (gain) and no drift."""
        self.gain = np.exp(rng.normal(0.0, self.gain_sd, 8))
        self.drift = np.zeros(8)
        self.activation = np.zeros(8)
        self._delay = np.zeros((EMG_DELAY_STEPS, 8))
        self._noise = np.zeros(8)

    @staticmethod
    def excitation(a_net: np.ndarray, a_cc: np.ndarray, tau_mean: np.ndarray) -> np.ndarray:
        """(8,) muscle excitations from joint activations (2, 3) and the user's mean torque (2, 3), whose
        sign says which muscle group (flexors or extensors) is the agonist."""
        if kernels is not None:
            out = np.empty(8)
            kernels.emg_excitation(a_net, a_cc, tau_mean, _MIX_AGONIST_T, _MIX_COCONTRACTION_T, out)
            return out
        return np.array(EmgSynthesizer._excitation_reference(a_net, a_cc, tau_mean))

    @staticmethod
    def _excitation_reference(a_net: np.ndarray, a_cc: np.ndarray, tau_mean: np.ndarray) -> list[float]:
        """``excitation`` in NumPy: the reference that the compiled kernel reproduces."""
        # [hip extension, hip flexion, knee extension, knee flexion] agonist activations, (2, 4): a column
        # is active (factor 1.0, else 0.0) when its joint's torque direction (flexing: positive) matches
        agonist = []
        for (a_hip, a_knee, _), (tau_hip, tau_knee, _) in zip(a_net.tolist(), tau_mean.tolist()):
            hip_flexing, knee_flexing = float(tau_hip > 0), float(tau_knee > 0)
            agonist.append([a_hip * (1.0 - hip_flexing), a_hip * hip_flexing,
                            a_knee * (1.0 - knee_flexing), a_knee * knee_flexing])
        u = np.array(agonist) @ _MIX_AGONIST_T + a_cc[:, :2] @ _MIX_COCONTRACTION_T  # (2, 4)
        return [min(max(x, 0.0), 1.0) for x in u.ravel().tolist()]

    def step(self, excitation: np.ndarray, fatigue: np.ndarray, dt: float, rng: np.random.Generator,
             z: np.ndarray | None = None) -> np.ndarray:
        """Advance one control period; returns the (8,) envelope in units of MVC.

        ``excitation`` (8,) enters a delay line of EMG_DELAY_STEPS periods. ``z``: the period's
        ``EMG_DRAWS`` standard normal draws, already taken from ``rng`` (where the kernels run; the
        reference always draws from ``rng`` itself), else they are drawn here.
        """
        if kernels is None:
            return self._step_reference(excitation, fatigue, dt, rng)
        if z is None:
            z = rng.standard_normal(EMG_DRAWS)  # drift, envelope noise, noise floor
        out = np.empty(8)
        kernels.emg_step(excitation, self._delay, self.activation, self.drift, self._noise, self.gain, fatigue, z,
                         self._constants(dt), out)
        return out

    def _constants(self, dt: float) -> np.ndarray:
        """The kernel's (9,) constants for a period of ``dt`` (s), in the order ``_kernels.emg_step`` reads."""
        cached = self._constants_cache
        if cached is not None and cached[0] == dt:
            return cached[1]
        k = 1.0 - math.exp(-dt * 2 * math.pi * 5.0)
        values = np.array([dt, EMG_TAU_ACT_S, EMG_TAU_DEACT_S, self.drift_per_min * math.sqrt(dt / 60.0), k,
                           math.sqrt(2.0 / k), EMG_ENVELOPE_NOISE * self.noise_scale,
                           EMG_FLOOR_MVC * self.noise_scale, EMG_FATIGUE_GAIN])
        self._constants_cache = (dt, values)
        return values

    def _step_reference(self, excitation: np.ndarray, fatigue: np.ndarray, dt: float, rng: np.random.Generator
                        ) -> np.ndarray:
        """``step`` in Python floats: the reference that the compiled kernel reproduces."""
        delayed = self._delay[0].tolist()
        self._delay[:-1] = self._delay[1:]
        self._delay[-1] = excitation
        # first-order activation dynamics, faster rising than falling, both slower at high activation
        a = self.activation.tolist()
        rates = []
        for d, ai in zip(delayed, a):
            scale = 0.5 + 1.5 * ai
            tau = EMG_TAU_ACT_S * scale if d > ai else EMG_TAU_DEACT_S / scale
            rates.append(-dt / tau)
        decay = np.exp(np.array(rates)).tolist()
        a = [ai + (d - ai) * (1.0 - e) for ai, d, e in zip(a, delayed, decay)]
        self.activation[:] = a
        z = rng.standard_normal(24).tolist()  # drift, envelope noise, noise floor
        # slow drift: a random walk of the relative amplitude
        drift_step = self.drift_per_min * math.sqrt(dt / 60.0)
        drift = [x + zi * drift_step for x, zi in zip(self.drift.tolist(), z[:8])]
        self.drift[:] = drift
        # envelope noise: first-order band-limited (about 5 Hz) multiplicative noise
        k = 1.0 - math.exp(-dt * 2 * math.pi * 5.0)
        kick = math.sqrt(2.0 / k)
        noise = [x + k * (zi * kick - x) for x, zi in zip(self._noise.tolist(), z[8:16])]
        self._noise[:] = noise
        fat0, fat1 = fatigue.tolist()
        fat_gain = [1.0 + EMG_FATIGUE_GAIN * fat0] * 4 + [1.0 + EMG_FATIGUE_GAIN * fat1] * 4  # per channel
        noise_gain = EMG_ENVELOPE_NOISE * self.noise_scale
        floor = EMG_FLOOR_MVC * self.noise_scale
        gain = self.gain.tolist()
        out = []
        for i in range(8):
            amp = a[i] * gain[i] * (1.0 + drift[i]) * fat_gain[i]
            noisy = amp * (1.0 + noise_gain * noise[i])
            out.append(max(noisy, 0.0) + floor * abs(z[16 + i]))
        return np.array(out)


@mypyc_attr(serializable=True)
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

    def read(self, buf: np.ndarray, imu: slice, q_hip: slice, dq_hip: slice, rng: np.random.Generator,
             z: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The IMU samples (n, 12) and the last sample's encoder angles (2,) and velocities (2,) of one
        period, from its physics samples ``buf`` (n, nsensordata) and the columns of the true IMU values
        and of the left and right hip angles and velocities (``q_hip``, ``dq_hip``: two-column slices).
        ``z``: the ``device_draws(n)`` standard normal draws, as for ``EmgSynthesizer.step``."""
        if kernels is None:
            return self._read_reference(buf, imu, q_hip, dq_hip, rng)
        n = buf.shape[0]
        if z is None:
            z = rng.standard_normal(device_draws(n))  # the IMU's draws, then the encoders': the references' order
        samples, angles, velocities = np.empty((n, 12)), np.empty(2), np.empty(2)
        kernels.device_samples(buf, imu.start, q_hip.start, q_hip.start + q_hip.step, dq_hip.start,
                               dq_hip.start + dq_hip.step, self.bias, self._noise_sd, z, ENCODER_RESOLUTION_RAD,
                               ENCODER_VEL_NOISE, samples, angles, velocities)
        return samples, angles, velocities

    def _read_reference(self, buf: np.ndarray, imu: slice, q_hip: slice, dq_hip: slice, rng: np.random.Generator
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``read`` in NumPy: the reference that the compiled kernel reproduces."""
        last = buf[-1]
        samples = self.imu(buf[:, imu], rng)
        return (samples, *self.encoders(last[q_hip].tolist(), last[dq_hip].tolist(), rng))

    def imu(self, true: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy 1 kHz samples (n, 12) from the true ones: left accelerometer xyz, left gyroscope xyz,
        right accelerometer, right gyroscope (m/s^2, rad/s)."""
        return true + self.bias + rng.standard_normal(true.shape) * self._noise_sd

    @staticmethod
    def encoders(q: list[float], dq: list[float], rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Quantised hip angles (2,) (rad) and noisy velocities (2,) (rad/s) from the true ones (2,)."""
        noise = rng.normal(0.0, ENCODER_VEL_NOISE, 2).tolist()
        angles = [_quantise(x, ENCODER_RESOLUTION_RAD) for x in q]
        return np.array(angles), np.array([v + e for v, e in zip(dq, noise)])

    @staticmethod
    def vibration(strut_force: np.ndarray, prev_magnitude: np.ndarray, rng: np.random.Generator,
                  z: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """RMS (N) of the 1 kHz first difference of the strut force magnitude, per side.

        Args:
            strut_force: (n, 2, 3) strut forces over one control period (N).
            prev_magnitude: (2,) force magnitudes (N) at the last sample of the previous period.
            rng, z: the noise's source, or its ``VIBRATION_DRAWS`` draws already taken (as for
                ``EmgSynthesizer.step``).

        Returns:
            the (2,) vibration RMS (N), and the (2,) magnitudes at this period's last sample (N), the
            ``prev_magnitude`` of the next period.
        """
        if kernels is not None:
            if z is None:
                z = rng.standard_normal(VIBRATION_DRAWS)
            rms, last = np.empty(2), np.empty(2)
            kernels.vibration(strut_force, prev_magnitude, z, VIBRATION_NOISE_N, rms, last)
            return rms, last
        return DeviceSensors._vibration_reference(strut_force, prev_magnitude, rng)

    @staticmethod
    def _vibration_reference(strut_force: np.ndarray, prev_magnitude: np.ndarray, rng: np.random.Generator
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``vibration`` in NumPy: the reference that the compiled kernel reproduces."""
        mag = np.empty((strut_force.shape[0] + 1, 2))
        mag[0] = prev_magnitude
        mag[1:] = np.sqrt(np.einsum("nsk,nsk->ns", strut_force, strut_force))
        d = mag[1:] - mag[:-1]
        n = d.shape[0]
        sum_sq = np.einsum("ns,ns->s", d, d).tolist()
        z = rng.standard_normal(2).tolist()
        rms = [math.sqrt(sum_sq[s] / n) + abs(z[s]) * VIBRATION_NOISE_N for s in (0, 1)]
        return np.array(rms), mag[-1].copy()
