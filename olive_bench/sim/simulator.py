"""One person walking with the exoskeleton: physics, gait, physiology and sensors stepped together.

``ExoSimulator.step`` advances one control period (10 ms = 10 physics steps of 1 ms). Control runs
at 100 Hz, like the paper's controller (<10 ms round trip); the physics and the IMU run at 1 kHz.
The user's and the guide's set-points change once per control period; everything within the period
(servos, actuator bandwidth, contacts) runs inside MuJoCo.

No Gymnasium here: the environments in ``olive_bench.envs`` wrap this class.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math

import mujoco
import numpy as np

from olive_bench.sim.human import BASE_LEARNING_RATE, GaitPlanner, MotorMemory
from olive_bench.sim.model import (
    TIMESTEP_S,
    BodyDims,
    Gains,
    ModelHandles,
    body_dims,
    build_model,
    default_gains,
)
from olive_bench.sim.physiology import EffortModel
from olive_bench.sim.sensors import DeviceSensors, EmgSynthesizer
from olive_bench.sim.terrain import INTENTS, Terrain
from olive_bench.specs import DeviceSpec, TerrainSpec, UserSpec, load_device, load_terrain, load_user

CONTROL_PERIOD_S = 0.01
SUBSTEPS = int(round(CONTROL_PERIOD_S / TIMESTEP_S))
START_X_M = 1.0
"""Pelvis forward position at reset (m), on the first flat segment of every lap."""
FALL_HEIGHT_ERROR_M = 0.25
"""The pelvis this far below its reference counts as a fall."""
FALL_PITCH_ERROR_RAD = 0.6
GUIDE_SCALE_STAIRS = (2.0, 3.0, 1.5)
"""The guide is stiffer on stairs (forward, vertical, pitch), where its help is reported, not bounded."""
_STAIR_MODES = (1, 2)
CLOCK_WARP_PER_M = 3.0
"""Relative gait-clock rate change per metre of pelvis lead over the plan."""
MAX_CLOCK_SLOWDOWN = 0.15
MAX_CLOCK_SPEEDUP = 0.03
WARMUP_STRIDES = 16
PRACTICE_MAX_ERROR_RAD = np.radians(8.0)
"""No practice while a joint is this far off its set-point: a stumble is not practice."""
"""Unassisted strides walked once per user and terrain to learn the user's own torque pattern."""


@dataclasses.dataclass
class SafetyCounts:
    """Interventions of the device's safety layer, cumulative over an episode."""

    action_clipped: int = 0
    rate_limited: int = 0
    rom_stop: int = 0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)

    @property
    def total(self) -> int:
        return self.action_clipped + self.rate_limited + self.rom_stop


@dataclasses.dataclass
class StepOutput:
    """Everything one control period produces. Sensor fields are what the device measures; the rest
    is ground truth for scoring and must not reach an agent."""

    # --- sensors
    acc: np.ndarray
    """(SUBSTEPS, 6) thigh IMU accelerometers at 1 kHz, left xyz then right xyz (m/s^2)."""
    gyro: np.ndarray
    """(SUBSTEPS, 6) thigh IMU gyroscopes at 1 kHz (rad/s)."""
    hip_angle: np.ndarray
    """(2,) encoder hip flexion (rad)."""
    hip_velocity: np.ndarray
    """(2,) encoder hip flexion velocity (rad/s)."""
    emg: np.ndarray
    """(8,) EMG envelopes (fraction of MVC)."""
    vibration: np.ndarray
    """(2,) strut force vibration RMS (N)."""
    # --- ground truth
    metabolic_rate: float
    human_hip_torque: np.ndarray
    human_joint_torque: np.ndarray
    exo_torque: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    com_jerk: np.ndarray
    guide_force: np.ndarray
    guide_power: float
    gait_phase: np.ndarray
    heel_strike: np.ndarray
    terrain: str
    intent: str
    intent_index: int
    fall: bool
    joint_angle: np.ndarray
    joint_angle_ref: np.ndarray
    fatigue: np.ndarray


@functools.cache
def _compiled(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> tuple[
        mujoco.MjModel, ModelHandles, Terrain, BodyDims, Gains]:
    dims = body_dims(user)
    terrain = Terrain(terrain_spec, 0.5 * dims.hip_width_m)
    gains = default_gains(user)
    model, handles = build_model(user, device, terrain, gains, (-3.0, terrain.lap_m + 6.0))
    return model, handles, terrain, dims, gains


class ExoSimulator:
    """The simulated person, the device and the terrain for one environment instance."""

    def __init__(self, user: str | UserSpec, terrain: str | TerrainSpec, device: str | DeviceSpec = "hip_exo") -> None:
        self.user = load_user(user) if isinstance(user, str) else user
        self.terrain_spec = load_terrain(terrain) if isinstance(terrain, str) else terrain
        self.device = load_device(device) if isinstance(device, str) else device
        template, self.h, self.terrain, self.dims, self.gains = _compiled(self.user, self.device, self.terrain_spec)
        self.model = copy.deepcopy(template)  # own copy: the guide's gains are scheduled per gait mode
        self.data = mujoco.MjData(self.model)
        self._guide_scale_now: tuple[float, ...] = ()
        self.total_mass_kg = float(self.model.body_subtreemass[self.h.pelvis_body])
        self.planner = GaitPlanner(self.user, self.dims, self.terrain, self.total_mass_kg)
        phys = self.user.physiology
        self.memory = MotorMemory(phys.adaptation_rate)
        self.effort = EffortModel(self.user.mass_kg, (phys.strength_left, phys.strength_right), phys.fatigue_rate_per_hour)
        sens = self.user.sensors
        self.emg = EmgSynthesizer(sens.emg_noise, sens.emg_gain_sd, sens.emg_drift_per_min)
        self.sensors = DeviceSensors(sens.imu_noise)
        self.safety = SafetyCounts()
        sl = self.h.sensor_slices
        self._s_acc = [sl["acc_left"], sl["acc_right"]]
        self._s_gyro = [sl["gyro_left"], sl["gyro_right"]]
        self._buf = np.zeros((SUBSTEPS, self.model.nsensordata))
        self._kv_over_kp = self.gains.kv / self.gains.kp
        self._guide_kv_over_kp = self.gains.guide_kv / self.gains.guide_kp
        self._limit = self.device.torque_limit_nm
        self._max_du = self.device.rate_limit_nm_per_s * CONTROL_PERIOD_S / self._limit
        self._rom = (math.radians(self.device.rom_extension_limit_deg), math.radians(self.device.rom_flexion_limit_deg))
        self.rng = np.random.default_rng(0)
        self.time = self.clock = self.lap_offset = 0.0
        self.practice_rate = 0.0
        """Learning rate of the user's habitual torque pattern: zero except while warming up."""

    # ------------------------------------------------------------------ helpers (named access)
    def pelvis_state(self) -> np.ndarray:
        """(3,) pelvis x (m), z (m), pitch (rad)."""
        return self.data.qpos[self.h.qpos_root]

    def joint_angles(self) -> np.ndarray:
        """(2, 3) leg joint angles [side][hip, knee, ankle] (rad)."""
        return self.data.qpos[self.h.qpos_leg]

    def _sensor(self, name: str, buf: np.ndarray | None = None) -> np.ndarray:
        arr = self._buf if buf is None else buf
        return arr[..., self.h.sensor_slices[name]]

    def _set_pose(self, q: np.ndarray, dq: np.ndarray, pelvis: np.ndarray, pelvis_vel: np.ndarray) -> None:
        d = self.data
        d.qpos[self.h.qpos_root] = pelvis
        d.qvel[self.h.dof_root] = pelvis_vel
        d.qpos[self.h.qpos_leg] = q
        d.qvel[self.h.dof_leg] = dq
        mujoco.mj_forward(self.model, d)
        # lower the body until the lowest foot sphere touches the surface
        lowest = math.inf
        for g in self.h.foot_geoms:
            x, _, z = d.geom_xpos[g]
            side = 0 if self.model.geom_bodyid[g] == self.h.foot_bodies[0] else 1
            lowest = min(lowest, z - 0.02 - self.terrain.height(x, side))
        d.qpos[self.h.qpos_root[1]] -= lowest + 0.001
        mujoco.mj_forward(self.model, d)

    # ------------------------------------------------------------------ episode
    def reset(self, rng: np.random.Generator) -> StepOutput:
        """Start a new session walking from the start of the lap; returns the first measurements."""
        self.rng = rng
        self.safety = SafetyCounts()
        self.effort.reset()
        self.emg.reset(rng)
        self.sensors.reset(rng)
        self.memory.copy_from(_warm_memory(self.user, self.device, self.terrain_spec))
        self._begin()
        return self.step(np.zeros(2))

    def _begin(self) -> None:
        """Put the walker at the start of the lap in the pose of a right heel strike."""
        mujoco.mj_resetData(self.model, self.data)
        self.time = self.clock = self.lap_offset = 0.0
        tg = self.planner.reset(START_X_M)
        self._set_pose(tg.q, tg.dq, tg.pelvis, tg.pelvis_vel)
        self._u_prev = np.zeros(2)
        self._strut_prev = np.zeros((2, 3))
        self._x_ref = float(tg.pelvis[0])

    def step(self, command: np.ndarray) -> StepOutput:
        """Advance one control period with the hip torque ``command`` (2,), fraction of the limit.

        The command passes the safety layer (range clamp, slew-rate clamp, range-of-motion stop)
        before it reaches the actuators; interventions are counted in ``self.safety``.
        """
        m, d, h = self.model, self.data, self.h
        u = np.asarray(command, dtype=np.float64)
        clipped = np.clip(u, -1.0, 1.0)
        if np.any(clipped != u):
            self.safety.action_clipped += 1
        du = np.clip(clipped - self._u_prev, -self._max_du, self._max_du)
        if np.any(np.abs(du - (clipped - self._u_prev)) > 1e-12):
            self.safety.rate_limited += 1
        u = self._u_prev + du
        hip = d.qpos[h.qpos_leg[:, 0]]
        stop = ((hip > self._rom[1]) & (u > 0)) | ((hip < self._rom[0]) & (u < 0))
        if stop.any():
            self.safety.rom_stop += 1
            u = np.where(stop, 0.0, u)
        self._u_prev = u

        # the gait clock waits for a body behind its plan and hurries for one ahead of it
        lag = float(d.qpos[h.qpos_root[0]]) - self._x_ref
        warp = 1.0 + min(max(CLOCK_WARP_PER_M * lag, -MAX_CLOCK_SLOWDOWN), MAX_CLOCK_SPEEDUP)
        ankles_x = d.xpos[h.foot_bodies, 0]
        tg = self.planner.targets(self.clock, CONTROL_PERIOD_S * warp, CONTROL_PERIOD_S, ankles_x)
        self.clock += CONTROL_PERIOD_S * warp
        self._x_ref = float(tg.pelvis[0])
        m_now = int(tg.mode[tg.stance].max()) if tg.stance.any() else 0
        ff = self.planner.support_torques(tg, self.joint_angles(), self.pelvis_state(), float(self.memory.push[m_now]),
                                          float(self.memory.lift[m_now])) + self.memory.feedforward(tg.mode, tg.phase)
        ctrl = d.ctrl
        ctrl[h.act_servo] = tg.q + self._kv_over_kp * tg.dq
        ctrl[h.act_ff] = ff
        ctrl[h.act_exo] = u
        self._schedule_guide(GUIDE_SCALE_STAIRS if tg.mode.max() in _STAIR_MODES else (1.0, 1.0, 1.0))
        ctrl[h.act_guide] = tg.pelvis + self._guide_kv_over_kp * tg.pelvis_vel

        buf = self._buf
        for i in range(SUBSTEPS):
            mujoco.mj_step(m, d)
            buf[i] = d.sensordata
        self.time += CONTROL_PERIOD_S

        sl = h.sensor_slices
        tau_servo = np.stack([
            buf[:, sl["servo_hip_left"].start:sl["servo_ankle_left"].stop],
            buf[:, sl["servo_hip_right"].start:sl["servo_ankle_right"].stop],
        ], axis=1)  # (n, 2, 3)
        omega = np.stack([
            buf[:, sl["dq_hip_left"].start:sl["dq_ankle_left"].stop],
            buf[:, sl["dq_hip_right"].start:sl["dq_ankle_right"].stop],
        ], axis=1)
        exo = buf[:, sl["exo_left"].start:sl["exo_right"].stop]  # (n, 2)
        tau = tau_servo + ff[None]
        rate, a_net, a_cc = self.effort.step(tau, tau_servo, omega, CONTROL_PERIOD_S)
        self.memory.adapt(tg.mode, tg.phase, exo.mean(axis=0))

        # sensors
        acc = np.concatenate([buf[:, sl["acc_left"]], buf[:, sl["acc_right"]]], axis=1)
        gyro = np.concatenate([buf[:, sl["gyro_left"]], buf[:, sl["gyro_right"]]], axis=1)
        acc_m, gyro_m = self.sensors.imu(acc, gyro, self.rng)
        q_hip = buf[-1, [sl["q_hip_left"].start, sl["q_hip_right"].start]]
        dq_hip = buf[-1, [sl["dq_hip_left"].start, sl["dq_hip_right"].start]]
        enc_q, enc_dq = self.sensors.encoders(q_hip, dq_hip, self.rng)
        emg = self.emg.step(self.emg.excitation(a_net, a_cc, np.sign(tau.mean(axis=0))), self.effort.fatigue,
                            CONTROL_PERIOD_S, self.rng)
        strut = np.stack([buf[:, sl["strut_left"]], buf[:, sl["strut_right"]]], axis=1)
        vib = self.sensors.vibration(strut, self._strut_prev, self.rng)
        self._strut_prev = strut[-1]

        # ground truth
        guide = buf[:, sl["guide_x"].start:sl["guide_pitch"].stop]  # (n, 3)
        if self.practice_rate > 0.0 and np.abs(self.joint_angles() - tg.q).max() < PRACTICE_MAX_ERROR_RAD:
            self.memory.practise(tg.mode, tg.phase, tau_servo.mean(axis=0), float(guide[:, 0].mean()),
                                 float(guide[:, 1].mean()), self.practice_rate)
        root_v = buf[:, sl["dq_root_x"].start:sl["dq_root_pitch"].stop]
        guide_power = float(np.mean(np.sum(guide * root_v, axis=1)))
        com = buf[-1, sl["com"]].copy()
        com[0] += self.lap_offset
        com_vel = buf[-1, sl["com_vel"]].copy()
        v_samples = buf[:, sl["com_vel"]]
        acc_com = (v_samples[-1] - v_samples[-2]) / TIMESTEP_S
        jerk = np.diff(v_samples, n=2, axis=0).mean(axis=0) / TIMESTEP_S**2
        pel = self.pelvis_state()
        fall = (
            tg.pelvis[1] - pel[1] > FALL_HEIGHT_ERROR_M
            or abs(pel[2] - tg.pelvis[2]) > FALL_PITCH_ERROR_RAD
            or self._body_touches_ground()
        )
        x_here = float(pel[0])
        label = self.terrain.label_at(x_here)
        intent_index = self.terrain.intent_index_at(x_here)
        out = StepOutput(
            acc=acc_m, gyro=gyro_m, hip_angle=enc_q, hip_velocity=enc_dq, emg=emg, vibration=vib,
            metabolic_rate=rate,
            human_hip_torque=tau[:, :, 0].mean(axis=0),
            human_joint_torque=tau.mean(axis=0),
            exo_torque=exo.mean(axis=0),
            com=com, com_velocity=com_vel, com_acceleration=acc_com, com_jerk=jerk,
            guide_force=guide.mean(axis=0), guide_power=guide_power,
            gait_phase=tg.phase.copy(), heel_strike=tg.heel_strike.copy(),
            terrain=label, intent=INTENTS[intent_index], intent_index=intent_index, fall=bool(fall),
            joint_angle=self.joint_angles().copy(), joint_angle_ref=tg.q.copy(), fatigue=self.effort.fatigue.copy(),
        )
        if pel[0] > self.terrain.lap_m + START_X_M:
            self._wrap()
        return out

    def _schedule_guide(self, scale: tuple[float, ...]) -> None:
        """Scale the guide's stiffness and damping (forward, vertical, pitch) from the base gains."""
        if scale == self._guide_scale_now:
            return
        self._guide_scale_now = scale
        for i, a in enumerate(self.h.act_guide):
            kp, kv = self.gains.guide_kp[i] * scale[i], self.gains.guide_kv[i] * scale[i]
            self.model.actuator_gainprm[a, 0] = kp
            self.model.actuator_biasprm[a, 1:3] = (-kp, -kv)

    def _wrap(self) -> None:
        """Move the walker back by one lap (an exact symmetry of the periodic terrain)."""
        lap = self.terrain.lap_m
        self.data.qpos[self.h.qpos_root[0]] -= lap
        self.data.ctrl[self.h.act_guide[0]] -= lap
        self.planner.shift(-lap)
        self.lap_offset += lap
        self._x_ref -= lap
        mujoco.mj_forward(self.model, self.data)

    def _body_touches_ground(self) -> bool:
        d = self.data
        body = self.h.body_geoms
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 in body or c.geom2 in body:
                return True
        return False


@functools.cache
def _warm_memory(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> MotorMemory:
    """The user's habitual torque pattern, practised over one lap (at least WARMUP_STRIDES strides).

    The user walks unassisted while the learning rate falls from ``BASE_LEARNING_RATE`` to zero, so
    the pattern settles. Deterministic (learning uses no sensor noise) and cached per process, so
    every episode of a user on a terrain starts from the same motor memory, in any process.
    """
    sim = ExoSimulator(user, terrain_spec, device)
    sim.memory = MotorMemory(user.physiology.adaptation_rate)
    sim._begin()
    stride_s = 2.0 * 60.0 / user.gait.cadence_spm
    lap_s = sim.terrain.lap_m / user.gait.speed_mps * 1.3
    steps = int(max(WARMUP_STRIDES * stride_s, lap_s) / CONTROL_PERIOD_S)
    zero = np.zeros(2)
    falls = 0
    for k in range(steps):
        sim.practice_rate = BASE_LEARNING_RATE * (1.0 - k / steps)
        if sim.step(zero).fall:  # start again from the lap's start, keeping what was learned
            falls += 1
            sim._begin()
    sim.memory.warmup_falls = falls
    return sim.memory
