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

from olive_bench.sim import memory_store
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
WARMUP_STRIDES = 24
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
        return {"action_clipped": self.action_clipped, "rate_limited": self.rate_limited, "rom_stop": self.rom_stop}


@dataclasses.dataclass
class StepOutput:
    """Everything one control period produces. Sensor fields are what the device measures; the rest
    is ground truth for scoring and must not reach an agent."""

    # --- sensors
    imu: np.ndarray
    """(SUBSTEPS, 12) thigh IMUs at 1 kHz: left accelerometer xyz (m/s^2), left gyroscope xyz (rad/s),
    then the right IMU in the same order."""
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


def _sensor_index(sl: dict[str, slice]) -> dict[str, slice | list[int]]:
    """Column indices into ``sensordata`` of each quantity the step reads, in (side, joint) order."""

    def run(first: str, last: str) -> slice:
        return slice(sl[first].start, sl[last].stop)

    return {
        "imu": run("acc_left", "gyro_right"),
        "servo": run("servo_hip_left", "servo_ankle_right"),
        "dq": run("dq_hip_left", "dq_ankle_right"),
        "exo": run("exo_left", "exo_right"),
        "guide": run("guide_x", "guide_pitch"),
        "root_v": run("dq_root_x", "dq_root_pitch"),
        "strut": run("strut_left", "strut_right"),
        "com": sl["com"],
        "com_vel": sl["com_vel"],
        "q_hip": [sl["q_hip_left"].start, sl["q_hip_right"].start],
        "dq_hip": [sl["dq_hip_left"].start, sl["dq_hip_right"].start],
    }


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
        self._ix = _sensor_index(self.h.sensor_slices)
        self._is_body_geom = np.zeros(self.model.ngeom, dtype=bool)
        self._is_body_geom[list(self.h.body_geoms)] = True
        self._span_intent = [self.terrain.intent_index_at(0.5 * (sp.x0 + sp.x1)) for sp in self.terrain.spans]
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
        self._u_prev = [0.0, 0.0]
        self._strut_prev = np.zeros((2, 3))
        self._x_ref = float(tg.pelvis[0])

    def step(self, command: np.ndarray) -> StepOutput:
        """Advance one control period with the hip torque ``command`` (2,), fraction of the limit.

        The command passes the safety layer (range clamp, slew-rate clamp, range-of-motion stop)
        before it reaches the actuators; interventions are counted in ``self.safety``.
        """
        m, d, h = self.model, self.data, self.h
        u = [float(command[0]), float(command[1])]
        clipped = [min(max(x, -1.0), 1.0) for x in u]
        if clipped != u:
            self.safety.action_clipped += 1
        prev = self._u_prev
        limited = [min(max(c, p - self._max_du), p + self._max_du) for c, p in zip(clipped, prev)]
        if limited != clipped:
            self.safety.rate_limited += 1
        lo, hi = self._rom
        hip = d.qpos[h.qpos_leg[:, 0]]
        stopped = [0.0 if (q > hi and x > 0.0) or (q < lo and x < 0.0) else x for q, x in zip(hip.tolist(), limited)]
        if stopped != limited:
            self.safety.rom_stop += 1
        self._u_prev = stopped
        u_arr = np.array(stopped)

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
        ctrl[h.act_exo] = u_arr
        self._schedule_guide(GUIDE_SCALE_STAIRS if tg.mode.max() in _STAIR_MODES else (1.0, 1.0, 1.0))
        ctrl[h.act_guide] = tg.pelvis + self._guide_kv_over_kp * tg.pelvis_vel

        buf = self._buf
        for i in range(SUBSTEPS):
            mujoco.mj_step(m, d)
            buf[i] = d.sensordata
        self.time += CONTROL_PERIOD_S

        n = SUBSTEPS
        ix = self._ix
        tau_servo = buf[:, ix["servo"]].reshape(n, 2, 3)
        omega = buf[:, ix["dq"]].reshape(n, 2, 3)
        tau = tau_servo + ff
        mean = buf.mean(axis=0)
        rate, a_net, a_cc = self.effort.step(tau, tau_servo, omega, CONTROL_PERIOD_S)
        exo_mean = mean[ix["exo"]]
        self.memory.adapt(tg.mode, tg.phase, exo_mean)
        tau_servo_mean = mean[ix["servo"]].reshape(2, 3)
        tau_mean = tau_servo_mean + ff

        # sensors
        imu = self.sensors.imu(buf[:, ix["imu"]], self.rng)
        last = buf[-1]
        enc_q, enc_dq = self.sensors.encoders(last[ix["q_hip"]], last[ix["dq_hip"]], self.rng)
        emg = self.emg.step(self.emg.excitation(a_net, a_cc, tau_mean), self.effort.fatigue, CONTROL_PERIOD_S, self.rng)
        strut = buf[:, ix["strut"]].reshape(n, 2, 3)
        vib = self.sensors.vibration(strut, self._strut_prev, self.rng)
        self._strut_prev = strut[-1].copy()  # buf is overwritten next step

        # ground truth
        guide = mean[ix["guide"]]
        if self.practice_rate > 0.0 and np.abs(self.joint_angles() - tg.q).max() < PRACTICE_MAX_ERROR_RAD:
            self.memory.practise(tg.mode, tg.phase, tau_servo_mean, float(guide[0]), float(guide[1]), float(guide[2]),
                                 tg.weight_share, self.practice_rate)
        guide_power = float(np.einsum("ij,ij->", buf[:, ix["guide"]], buf[:, ix["root_v"]])) / n
        com = last[ix["com"]].copy()
        com[0] += self.lap_offset
        v_samples = buf[:, ix["com_vel"]]
        acc_com = (v_samples[-1] - v_samples[-2]) / TIMESTEP_S
        jerk = (v_samples[-1] - v_samples[-2] - v_samples[1] + v_samples[0]) / ((n - 2) * TIMESTEP_S**2)
        pel = d.qpos[h.qpos_root]
        fall = (
            tg.pelvis[1] - pel[1] > FALL_HEIGHT_ERROR_M
            or abs(pel[2] - tg.pelvis[2]) > FALL_PITCH_ERROR_RAD
            or self._body_touches_ground()
        )
        span_i = self.terrain.span_index_at(float(pel[0]))
        out = StepOutput(
            imu=imu, hip_angle=enc_q, hip_velocity=enc_dq, emg=emg, vibration=vib,
            metabolic_rate=rate,
            human_hip_torque=tau_mean[:, 0].copy(),
            human_joint_torque=tau_mean,
            exo_torque=exo_mean,
            com=com, com_velocity=last[ix["com_vel"]].copy(), com_acceleration=acc_com, com_jerk=jerk,
            guide_force=guide, guide_power=guide_power,
            gait_phase=tg.phase.copy(), heel_strike=tg.heel_strike.copy(),
            terrain=self.terrain.spans[span_i].label, intent=INTENTS[self._span_intent[span_i]],
            intent_index=self._span_intent[span_i], fall=bool(fall),
            joint_angle=d.qpos[h.qpos_leg], joint_angle_ref=tg.q.copy(), fatigue=self.effort.fatigue.copy(),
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
        """Whether the trunk or a thigh touches the terrain.

        A shank grazing a stair nose is a stumble the walker recovers from, not a fall; a real fall
        also drops or pitches the pelvis, which the height and pitch criteria catch."""
        n = self.data.ncon
        return bool(n) and bool(self._is_body_geom[self.data.contact.geom[:n]].any())


@functools.cache
def _warm_memory(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> MotorMemory:
    """The user's practised motor memory: from the shipped file when it is current, else practised now."""
    stored = memory_store.load(user, device, terrain_spec)
    if stored is None:
        return practise_memory(user, device, terrain_spec)
    mem = MotorMemory(user.physiology.adaptation_rate)
    mem.base[:], mem.push[:], mem.lift[:] = stored["base"], stored["push"], stored["lift"]
    mem.warmup_falls = int(stored["warmup_falls"])
    return mem


def practise_memory(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> MotorMemory:
    """The user's habitual torque pattern, practised over one lap (at least WARMUP_STRIDES strides).

    The user walks unassisted while the learning rate falls from ``BASE_LEARNING_RATE`` to zero, so
    the pattern settles; after a fall the walk starts again from the lap's start, keeping what was
    learned. Deterministic: learning uses no sensor noise, so every process gets the same memory.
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
        if sim.step(zero).fall:
            falls += 1
            sim._begin()
    sim.memory.warmup_falls = falls
    return sim.memory
