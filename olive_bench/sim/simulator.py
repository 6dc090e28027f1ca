"""One person walking with the exoskeleton: physics, gait, physiology and sensors stepped together.

``ExoSimulator.step`` advances one control period (10 ms = 10 physics steps of 1 ms). Control runs
at 100 Hz, like the paper's controller (<10 ms round trip); the physics and the IMU run at 1 kHz.
The user's and the guide's set-points change once per control period; everything within the period
(servos, the stance hips' trunk balance, actuator bandwidth, contacts) runs inside MuJoCo. The trunk
balance is a PD loop on the pelvis pitch that no MuJoCo actuator can express (its torque acts on the
hips, its error is the pelvis's): it runs in MuJoCo's ``mjcb_control`` callback, compiled in
``_kernels.c`` (``trunk_balance.py``), and where the kernels are not built a Python loop does the same
arithmetic before each physics step.

No Gymnasium here: the environments in ``olive_bench.envs`` wrap this class.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import Final, NamedTuple

import mujoco
import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim import memory_store
from olive_bench.sim.gait_events import FootLoads
from olive_bench.sim.human import BASE_LEARNING_RATE, GaitPlanner, GaitTargets, MotorMemory
from olive_bench.sim.kernels import contact_force_function, kernels, mujoco_functions
from olive_bench.sim.model import (
    GRAVITY_MPS2,
    TIMESTEP_S,
    BodyDims,
    Gains,
    ModelHandles,
    body_dims,
    build_model,
    default_gains,
)
from olive_bench.sim.physiology import EffortModel
from olive_bench.sim.sensors import EMG_DRAWS, VIBRATION_DRAWS, DeviceSensors, EmgSynthesizer, device_draws
from olive_bench.sim.terrain import INTENTS, Terrain
from olive_bench.sim.trunk_balance import TrunkBalance
from olive_bench.specs import DeviceSpec, TerrainSpec, UserSpec, load_device, load_terrain, load_user

CONTROL_PERIOD_S: Final = 0.01
SUBSTEPS: Final = int(round(CONTROL_PERIOD_S / TIMESTEP_S))
START_X_M: Final = 1.0
"""Pelvis forward position at reset (m), on the first flat segment of every lap."""
FALL_HEIGHT_ERROR_M: Final = 0.25
"""The pelvis this far below its reference counts as a fall."""
FALL_PITCH_ERROR_RAD: Final = 0.6
GUIDE_SCALE_STAIRS = (2.0, 3.0, 1.5)
"""The guide is stiffer on stairs (forward, vertical, pitch), where its help is reported, not bounded."""
_STAIR_MODES: Final = (1, 2)
GUIDE_SCALE_LEVEL = (1.0, 1.0, 0.1)
"""Guide gain scale on level ground (forward, vertical, pitch): the stance hips balance the trunk
(``Gains.trunk_kp``) and the guide's pitch servo keeps a tenth of its stiffness. Until 2026-12-18 the
guide's full pitch servo balanced the trunk everywhere; P1's late-stance hip flexor moment then peaked
at 0.42 Nm/kg (normative 0.5-1.2, DOMAIN.md section 2) while the guide's pitch moment reached 20 Nm
before each heel strike. On slopes and stairs the guide keeps its full pitch servo: there the planner's
steps often end early and both feet leave the ground for a few control periods, and with a tenth of it
the trunk tipped forward at the top of the slope (``benchmarks/guide_catch.py --terrains slope,course``,
zero torque: the guide caught a stumble in 6 of 54 runs, against 0 of 54 before the trunk balance)."""
LEVEL_SETTLE_S: Final = 1.0
"""The level-ground guide scale starts this long after the last leg left a slope or stairs (s)."""
TRUNK_BALANCE_MIN_LOAD_N: Final = 50.0
"""Below this total ground contact force (both feet, N) no leg balances the trunk: a hip torque against
a leg in the air swings the leg. The legs' shares of the balance torque are measured once per control
period; the torque itself follows the pelvis pitch at every physics step (``TrunkBalance``). Until
2026-12-18 it was computed once per period from the pitch rate sampled at the period's start and held for
the period; that delayed loop made the hip torque alternate from period to period (P1 on flat ground:
mean |second difference| 0.60 Nm/kg at 0.49 Nm/kg RMS, ``benchmarks/torque_spikes.py``)."""
CATCH_SINK_M: Final = 0.08
"""The pelvis this far below its reference starts a catch: the guide stiffens as a harness would (off
stairs, where the guide is already stiffer)."""
CATCH_HOLD_S: Final = 1.0
"""A catch lasts this long after the pelvis was last that far down (s)."""
GUIDE_SCALE_CATCH = (2.0, 4.0, 3.0)
"""Guide gain scale (forward, vertical, pitch) during a catch; its help is reported like all guide help."""
CLOCK_WARP_PER_M: Final = 3.0
"""Relative gait-clock rate change per metre of pelvis lead over the plan."""
MAX_CLOCK_SLOWDOWN: Final = 0.15
MAX_CLOCK_SPEEDUP: Final = 0.03
PACE_FILTER_S: Final = 1.0
"""Time constant (s) of the low-pass filter on the pelvis's forward speed that the pace regulator reads
(about one stride, so it sees the mean speed, not the within-stride swing)."""
PACE_STEP_GAIN_PER_S = 0.1
"""Pace regulator, for a walker faster than their preferred speed: the level-ground step length, as a
multiple of the planned one (``MotorMemory.pace_step``, at most 1), shrinks at this rate per unit of
relative excess speed (filtered speed above the preferred speed, as a fraction of it): 10 % too fast
shortens the steps by 1 % per second. People keep close to their preferred walking speed on level ground
(self-selected speed, near the least energy per distance: Ralston 1958). A foot that lands past its
foothold moves the plan on (``LATE_LANDING_UNTIL``): without the regulator (flat,
zero torque, seed 0, 40 s after 10 s, ``benchmarks/landing_shift.py``) Older walked 1.129 m/s against 1.00,
HeavyTall 1.285 and P4 1.287 against 1.20, P1 1.198 against 1.25 and P5 1.312 against 1.35."""
PACE_CLEAR_M: Final = 3.0
"""The pace regulator adapts only this far (m) or further from any slope or stairs, ahead and behind. On
the 2 and 3 m landings of the stairs, slope and course laps the walk is slowing for or recovering from a
flight or a ramp: adapting there (while both legs were on level ground) wound the push up to its bound
(P1 59 N, P5 65 N), and P1 then had 17 and P5 27 of their 27-30 descending footfalls a minute
re-anchored one tread up (``torque_spikes.py``, 60 s from a reset; none without the regulator)."""
PACE_STEP_MIN: Final = 0.8
"""Shortest step-length multiple of the pace regulator."""
PACE_PUSH_GAIN = 50.0
"""Pace regulator, for a walker slower than their preferred speed: the level-ground push
(``MotorMemory.pace_push``, N, at least 0) grows by this many newtons per second per m/s of shortfall. A
walker behind its plan is slowed by the gait clock (``CLOCK_WARP_PER_M``); lengthening its steps instead
widened the hip's range (P1, with a step-length regulator both ways and the heel rise of lead 0.26 and
exponent 2.5: a 3 % longer step, the hip's range 53 deg, peak flexion 40.7 deg against 34-37)."""
PACE_PUSH_MAX_WEIGHT: Final = 0.1
"""Largest pace push as a fraction of body weight."""
WARMUP_STRIDES: Final = 24
"""Fewest unassisted strides in one lap of practice (the user's own torque pattern, once per user and terrain)."""
PRACTICE_LAPS: Final = 3.0
"""Laps of practice. At the full learning rate and with forgetting, the pattern settles in about 8 strides,
so three laps (at least 72 strides) reach its fixed point; 1.5 times as long changes the hip pattern's RMS by
0-8 % for 17 of 18 users and terrains (``benchmarks/practice_convergence.py``, figures in the README)."""
PRACTICE_SETTLE_SHARE: Final = 1.0 / 3.0
"""Share of the practice over which the learning rate falls to zero."""
PRACTICE_MAX_ERROR_RAD: Final = np.radians(8.0)
"""No practice while a joint is this far off its set-point: a stumble is not practice."""
FATIGUE_REFERENCE_TERRAIN: Final = "flat"
"""Fatigue accrues at each user's ``fatigue_rate_per_hour`` when their muscles work as hard as in their own
unassisted walking on this terrain (the mean activation of its practice walk), on every terrain; and the
net-work term charges the net joint power above its practice walk's (``EffortModel.reference_net_power_w``)."""


@mypyc_attr(serializable=True)
@dataclasses.dataclass
class SafetyCounts:
    """Interventions of the device's safety layer, cumulative over an episode."""

    action_clipped: int = 0
    rate_limited: int = 0
    rom_stop: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"action_clipped": self.action_clipped, "rate_limited": self.rate_limited, "rom_stop": self.rom_stop}


@mypyc_attr(serializable=True)
@dataclasses.dataclass(init=False)
class StepOutput:
    """Everything one control period produces. Sensor fields are what the device measures; the rest
    is ground truth for scoring and must not reach an agent.

    The initialiser (keyword arguments only) is written out so that mypyc compiles it, as for
    ``GaitTargets``."""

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

    def __init__(self, *, imu: np.ndarray, hip_angle: np.ndarray, hip_velocity: np.ndarray, emg: np.ndarray,
                 vibration: np.ndarray, metabolic_rate: float, human_hip_torque: np.ndarray,
                 human_joint_torque: np.ndarray, exo_torque: np.ndarray, com: np.ndarray, com_velocity: np.ndarray,
                 com_acceleration: np.ndarray, com_jerk: np.ndarray, guide_force: np.ndarray, guide_power: float,
                 gait_phase: np.ndarray, heel_strike: np.ndarray, terrain: str, intent: str, intent_index: int,
                 fall: bool, joint_angle: np.ndarray, joint_angle_ref: np.ndarray, fatigue: np.ndarray) -> None:
        self.imu = imu
        self.hip_angle = hip_angle
        self.hip_velocity = hip_velocity
        self.emg = emg
        self.vibration = vibration
        self.metabolic_rate = metabolic_rate
        self.human_hip_torque = human_hip_torque
        self.human_joint_torque = human_joint_torque
        self.exo_torque = exo_torque
        self.com = com
        self.com_velocity = com_velocity
        self.com_acceleration = com_acceleration
        self.com_jerk = com_jerk
        self.guide_force = guide_force
        self.guide_power = guide_power
        self.gait_phase = gait_phase
        self.heel_strike = heel_strike
        self.terrain = terrain
        self.intent = intent
        self.intent_index = intent_index
        self.fall = fall
        self.joint_angle = joint_angle
        self.joint_angle_ref = joint_angle_ref
        self.fatigue = fatigue


class SensorColumns(NamedTuple):
    """Column slices into ``sensordata`` of each quantity the step reads, in (side, joint) order."""

    imu: slice
    servo: slice
    ff: slice
    """The feedforward motors' torques (the learned pattern, and at the hips the trunk balance)."""
    dq: slice
    exo: slice
    guide: slice
    root_v: slice
    strut: slice
    com: slice
    com_vel: slice
    q_hip: slice
    """Left and right hip angle (a slice with a step: the two columns are not adjacent)."""
    dq_hip: slice


def _sensor_columns(sl: dict[str, slice]) -> SensorColumns:
    def run(first: str, last: str) -> slice:
        return slice(sl[first].start, sl[last].stop)

    def pair(left: str, right: str) -> slice:
        a, b = sl[left].start, sl[right].start
        return slice(a, b + 1, b - a)

    return SensorColumns(
        imu=run("acc_left", "gyro_right"),
        servo=run("servo_hip_left", "servo_ankle_right"),
        ff=run("ff_hip_left", "ff_ankle_right"),
        dq=run("dq_hip_left", "dq_ankle_right"),
        exo=run("exo_left", "exo_right"),
        guide=run("guide_x", "guide_pitch"),
        root_v=run("dq_root_x", "dq_root_pitch"),
        strut=run("strut_left", "strut_right"),
        com=sl["com"],
        com_vel=sl["com_vel"],
        q_hip=pair("q_hip_left", "q_hip_right"),
        dq_hip=pair("dq_hip_left", "dq_hip_right"),
    )


_JERK_SCALE: Final = (SUBSTEPS - 2) * TIMESTEP_S**2
"""(s^2) The mean jerk's denominator over one period of SUBSTEPS samples."""
_IMU_DRAWS: Final = device_draws(SUBSTEPS)
_SENSOR_DRAWS: Final = _IMU_DRAWS + EMG_DRAWS + VIBRATION_DRAWS
"""Standard normal draws of the device's sensors per control period: IMU and encoders, EMG, vibration."""


def _period_summary_reference(buf: np.ndarray, col: SensorColumns
                              ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
    """``ExoSimulator._period_summary`` in NumPy: the reference that the compiled kernel reproduces."""
    n = buf.shape[0]
    tau = buf[:, col.servo].reshape(n, 2, 3) + buf[:, col.ff].reshape(n, 2, 3)
    mean = np.add.reduce(buf, axis=0) / n  # (nsensordata,) period means, as buf.mean(axis=0)
    power = float(np.einsum("ij,ij->", buf[:, col.guide], buf[:, col.root_v])) / n
    acc, jerk = _com_derivatives(buf[:, col.com_vel])
    return tau, mean, power, acc, jerk


def _com_derivatives(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-mass acceleration (3,) (m/s^2) at the end of a period and mean jerk (3,) (m/s^3) over
    it, by finite differences of the period's 1 kHz CoM velocity samples ``v`` (n, 3) (m/s)."""
    n = v.shape[0]
    v0, v1, v_2, v_1 = v[0].tolist(), v[1].tolist(), v[-2].tolist(), v[-1].tolist()
    jerk_scale = (n - 2) * TIMESTEP_S**2
    acc = [(a - b) / TIMESTEP_S for a, b in zip(v_1, v_2)]
    jerk = [(a - b - c + d) / jerk_scale for a, b, c, d in zip(v_1, v_2, v1, v0)]
    return np.array(acc), np.array(jerk)


@functools.cache
def _compiled(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> tuple[
        mujoco.MjModel, ModelHandles, Terrain, BodyDims, Gains]:
    dims = body_dims(user)
    terrain = Terrain(terrain_spec, 0.5 * dims.hip_width_m)
    gains = default_gains(user)
    model, handles = build_model(user, device, terrain, gains, (-3.0, terrain.lap_m + 6.0))
    return model, handles, terrain, dims, gains


@mypyc_attr(serializable=True)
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
        self.effort = EffortModel(self.user.mass_kg, (phys.strength_left, phys.strength_right),
                                  phys.fatigue_rate_per_hour, self.user.sex)
        sens = self.user.sensors
        self.emg = EmgSynthesizer(sens.emg_noise, sens.emg_gain_sd, sens.emg_drift_per_min)
        self.sensors = DeviceSensors(sens.imu_noise)
        self.safety = SafetyCounts()
        self._col = _sensor_columns(self.h.sensor_slices)
        # Python ints and lists of the handles the step reads every period
        self._qpos_root: list[int] = self.h.qpos_root.tolist()
        self._qpos_x = self._qpos_root[0]
        self._qpos_leg: list[list[int]] = self.h.qpos_leg.tolist()
        self._qpos_hip = [row[0] for row in self._qpos_leg]
        self._foot_bodies: list[int] = self.h.foot_bodies.tolist()
        self._foot_loads = FootLoads(self.model, self._foot_bodies)
        self._dof_pitch = int(self.h.dof_root[2])
        self._dof_x = int(self.h.dof_root[0])
        self._pace_push_max = PACE_PUSH_MAX_WEIGHT * self.total_mass_kg * GRAVITY_MPS2
        self._pace_ground: list[bool] = self.terrain.clear_of_inclines(PACE_CLEAR_M).tolist()
        """Per terrain sample: whether the pace regulator adapts there (``PACE_CLEAR_M``)."""
        self._balance = TrunkBalance(self.data, self._qpos_root[2], self._dof_pitch,
                                     (int(self.h.act_ff[0, 0]), int(self.h.act_ff[1, 0])),
                                     float(self.gains.trunk_kp), float(self.gains.trunk_kv))
        self._body_geom_ids = frozenset(int(g) for g in self.h.body_geoms)
        self._body_geom_codes = bytes(1 if g in self._body_geom_ids else 0 for g in range(self.model.ngeom))
        """Per geom: 1 for the trunk's and the thighs' (``_body_touches_ground``, ``kernels.any_contact``)."""
        self._span_intent = [self.terrain.intent_index_at(0.5 * (sp.x0 + sp.x1)) for sp in self.terrain.spans]
        self._buf = np.zeros((SUBSTEPS, self.model.nsensordata))
        self._kv_over_kp: list[float] = (self.gains.kv / self.gains.kp).tolist()
        self._guide_kv_over_kp: list[float] = (self.gains.guide_kv / self.gains.guide_kp).tolist()
        self._ctrl_order = np.concatenate([self.h.act_servo.ravel(), self.h.act_ff.ravel(), self.h.act_exo,
                                           self.h.act_guide])
        """Actuator indices of the controls ``step`` writes, in its order: servos and feedforward (side, joint),
        the device's two motors, the guide's three servos (forward, vertical, pitch)."""
        self._ctrl_bytes = bytes(self._ctrl_order.tolist())  # the same for the physics kernel (< 256 actuators)
        self._limit = self.device.torque_limit_nm
        self._max_du = self.device.rate_limit_nm_per_s * CONTROL_PERIOD_S / self._limit
        self._rom = (math.radians(self.device.rom_extension_limit_deg), math.radians(self.device.rom_flexion_limit_deg))
        self.rng = np.random.default_rng(0)
        self.time = self.clock = self.lap_offset = 0.0
        self.practice_rate = 0.0
        """Learning rate of the user's habitual torque pattern: zero except while warming up."""
        self.last_targets: GaitTargets | None = None
        """The gait planner's set-points for the last control period (None before the first step)."""
        self.physics_in_c = mujoco_functions() is not None
        """Whether the period's physics steps run in the compiled kernel (``kernels.physics_period``, where
        the kernels are built, MuJoCo's C functions were found and the trunk balance runs in its compiled
        callback), else through ``mujoco.mj_step``, as code that wraps ``mujoco.mj_step`` to time it needs
        (set it to False there). The same results."""

    # ------------------------------------------------------------------ helpers (named access)
    def pelvis_state(self) -> np.ndarray:
        """(3,) pelvis x (m), z (m), pitch (rad)."""
        return self.data.qpos[self.h.qpos_root]

    def joint_angles(self) -> np.ndarray:
        """(2, 3) leg joint angles [side][hip, knee, ankle] (rad)."""
        return self.data.qpos[self.h.qpos_leg]

    def _set_pose(self, q: Sequence[Sequence[float]], dq: Sequence[Sequence[float]], pelvis: Sequence[float],
                  pelvis_vel: Sequence[float]) -> None:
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
        level = _warm_memory(self.user, self.device, load_terrain(FATIGUE_REFERENCE_TERRAIN))
        self.effort.reference_activation = level.reference_activation
        self.effort.reference_net_power_w = level.reference_net_power_w
        self._begin(rng.spawn(1)[0])
        return self.step(np.zeros(2))

    def _begin(self, gait_rng: np.random.Generator | None = None) -> None:
        """Put the walker at the start of the lap in the pose of a right heel strike.

        ``gait_rng``: the session's stream of stride-to-stride variation (None: continue the current one).
        """
        mujoco.mj_resetData(self.model, self.data)
        self._balance.set_period((0.0, 0.0), (0.0, 0.0), 0.0, 0.0)  # the pose's mj_forward leaves ctrl at zero
        self.time = self.clock = self.lap_offset = 0.0
        self.planner.pace = self.memory.pace_step
        tg = self.planner.reset(START_X_M, gait_rng)
        self._set_pose(tg.q, tg.dq, tg.pelvis, tg.pelvis_vel)
        self._u_prev = [0.0, 0.0]
        self._strut_mag_prev = np.zeros(2)
        """Strut force magnitudes (N) at the last sample of the previous period."""
        self._x_ref = tg.pelvis[0]
        self._speed_lp = self.user.gait.speed_mps
        """The pelvis's forward speed (m/s), low-passed over ``PACE_FILTER_S``."""
        self._catch_until = -1.0
        self._level_s = LEVEL_SETTLE_S
        """Time since a leg last walked a slope or stairs (s); a session starts as if settled on level ground."""

    def step(self, command: np.ndarray | Sequence[float]) -> StepOutput:
        """Advance one control period with the hip torque ``command`` (2,), fraction of the limit.

        The command passes the safety layer (range clamp, slew-rate clamp, range-of-motion stop)
        before it reaches the actuators; interventions are counted in ``self.safety``.
        """
        d, h = self.data, self.h
        qpos = d.qpos.tolist()  # the state at the start of the period, as Python floats
        stopped = self._safe_command(command, [qpos[i] for i in self._qpos_hip])

        # the gait clock waits for a body behind its plan and hurries for one ahead of it
        lag = qpos[self._qpos_x] - self._x_ref
        warp = 1.0 + min(max(CLOCK_WARP_PER_M * lag, -MAX_CLOCK_SLOWDOWN), MAX_CLOCK_SPEEDUP)
        xpos = d.xpos
        ankles_x = [float(xpos[b, 0]) for b in self._foot_bodies]
        loads, contact_z = self._foot_loads.loads_and_heights(d)
        pelvis = [qpos[i] for i in self._qpos_root]
        tg = self.planner.targets(self.clock, CONTROL_PERIOD_S * warp, CONTROL_PERIOD_S, ankles_x, loads, contact_z,
                                  pelvis)
        self.last_targets = tg
        self.clock += CONTROL_PERIOD_S * warp
        clear = self._pace_ground[self.terrain.sample_at(float(qpos[self._qpos_x]))]
        self._keep_pace(float(d.qvel[self._dof_x]), level=max(tg.mode) == 0 and clear)
        self._x_ref = tg.pelvis[0]
        modes, phases = tg.mode, tg.phase
        stance_modes = [mode for mode, st in zip(modes, tg.stance) if st]
        m_now = max(stance_modes) if stance_modes else 0
        joints = [[qpos[i] for i in row] for row in self._qpos_leg]
        push = float(self.memory.push[m_now]) + (self.memory.pace_push if m_now == 0 else 0.0)
        support = self.planner.support_torques(tg, joints, pelvis, push, float(self.memory.lift[m_now]))
        learned = self.memory.feedforward(modes, phases)
        ff = [[s_row[0] + l_row[0], s_row[1] + l_row[1], s_row[2] + l_row[2]]
              for s_row, l_row in zip(support, learned)]  # Nm
        # trunk balance: the loaded legs' hips hold the pelvis pitch to its reference, each in proportion
        # to its share of the measured ground contact force (a flexion torque tilts the pelvis forward);
        # the torque is added to the hips' feedforward at every physics step (set with the physics)
        total_load = loads[0] + loads[1]
        shares = (loads[0] / total_load, loads[1] / total_load) if total_load > TRUNK_BALANCE_MIN_LOAD_N else (0.0, 0.0)
        top_mode = max(modes)
        on_stairs, level = top_mode in _STAIR_MODES, top_mode == 0
        if not on_stairs and tg.pelvis[1] - pelvis[1] > CATCH_SINK_M:  # a stumble: the harness catches it
            self._catch_until = self.time + CATCH_HOLD_S
        if on_stairs:
            self._schedule_guide(GUIDE_SCALE_STAIRS)
        elif self.time < self._catch_until:
            self._schedule_guide(GUIDE_SCALE_CATCH)
        elif level and self._level_s >= LEVEL_SETTLE_S:
            self._schedule_guide(GUIDE_SCALE_LEVEL)
        else:
            self._schedule_guide((1.0, 1.0, 1.0))
        self._level_s = self._level_s + CONTROL_PERIOD_S if level else 0.0
        # every control at once (written with the physics), in the order of self._ctrl_order: the servo
        # set-points q + (kv / kp) dq (the affine servo then applies kp (q_ref - q) + kv (dq_ref - dq)), the
        # feedforward, the device's command and the guide's set-points, likewise
        ratio = self._kv_over_kp
        (q_l, q_r), (v_l, v_r), ff_l, ff_r = tg.q, tg.dq, ff[0], ff[1]
        g_ratio, g_q, g_v = self._guide_kv_over_kp, tg.pelvis, tg.pelvis_vel
        controls = [
            q_l[0] + ratio[0] * v_l[0], q_l[1] + ratio[1] * v_l[1], q_l[2] + ratio[2] * v_l[2],
            q_r[0] + ratio[0] * v_r[0], q_r[1] + ratio[1] * v_r[1], q_r[2] + ratio[2] * v_r[2],
            ff_l[0], ff_l[1], ff_l[2], ff_r[0], ff_r[1], ff_r[2], stopped[0], stopped[1],
            g_q[0] + g_ratio[0] * g_v[0], g_q[1] + g_ratio[1] * g_v[1], g_q[2] + g_ratio[2] * g_v[2]]

        buf = self._physics_period(controls, (ff[0][0], ff[1][0]), shares, tg.pelvis[2], tg.pelvis_vel[2])
        self.time += CONTROL_PERIOD_S

        n = SUBSTEPS
        col = self._col
        tau_servo = buf[:, col.servo].reshape(n, 2, 3)
        omega = buf[:, col.dq].reshape(n, 2, 3)
        tau, mean, guide_power, acc_com, jerk = self._period_summary(buf)
        rate, a_net, a_cc = self.effort.step(tau, tau_servo, omega, CONTROL_PERIOD_S)
        exo_mean = mean[col.exo]
        self.memory.adapt(modes, phases, exo_mean)
        tau_servo_mean = mean[col.servo].reshape(2, 3)
        tau_mean = tau_servo_mean + mean[col.ff].reshape(2, 3)

        # sensors: where the kernels run, the noise of the three comes from one call of the generator (the
        # same values as three calls, in the same order; the references draw their own)
        rng = self.rng
        z_imu = z_emg = z_vib = None
        if kernels is not None:
            z = rng.standard_normal(_SENSOR_DRAWS)
            z_imu, z_emg, z_vib = z[:_IMU_DRAWS], z[_IMU_DRAWS:_IMU_DRAWS + EMG_DRAWS], z[_IMU_DRAWS + EMG_DRAWS:]
        imu, enc_q, enc_dq = self.sensors.read(buf, col.imu, col.q_hip, col.dq_hip, rng, z_imu)
        last = buf[-1]
        emg = self.emg.step(self.emg.excitation(a_net, a_cc, tau_mean), self.effort.fatigue, CONTROL_PERIOD_S, rng,
                            z_emg)
        strut = buf[:, col.strut].reshape(n, 2, 3)
        vib, self._strut_mag_prev = self.sensors.vibration(strut, self._strut_mag_prev, rng, z_vib)

        # ground truth
        guide = mean[col.guide]
        if self.practice_rate > 0.0 and np.abs(self.joint_angles() - tg.q).max() < PRACTICE_MAX_ERROR_RAD:
            self.memory.practise(tg.mode, tg.phase, tau_servo_mean, float(guide[0]), float(guide[1]), float(guide[2]),
                                 tg.weight_share, self.practice_rate)
        com = last[col.com].tolist()
        com[0] += self.lap_offset
        qpos_now = d.qpos
        pel = [float(qpos_now[i]) for i in self._qpos_root]
        fall = (
            tg.pelvis[1] - pel[1] > FALL_HEIGHT_ERROR_M
            or abs(pel[2] - tg.pelvis[2]) > FALL_PITCH_ERROR_RAD
            or self._body_touches_ground()
        )
        span_i = self.terrain.span_index_at(pel[0])
        out = StepOutput(
            imu=imu, hip_angle=enc_q, hip_velocity=enc_dq, emg=emg, vibration=vib,
            metabolic_rate=rate,
            human_hip_torque=tau_mean[:, 0].copy(),
            human_joint_torque=tau_mean,
            exo_torque=exo_mean,
            com=np.array(com), com_velocity=last[col.com_vel].copy(), com_acceleration=acc_com, com_jerk=jerk,
            guide_force=guide, guide_power=guide_power,
            gait_phase=np.array(tg.phase), heel_strike=np.array(tg.heel_strike),
            terrain=self.terrain.spans[span_i].label, intent=INTENTS[self._span_intent[span_i]],
            intent_index=self._span_intent[span_i], fall=bool(fall),
            joint_angle=qpos_now[h.qpos_leg], joint_angle_ref=np.array(tg.q),
            fatigue=self.effort.fatigue.copy(),
        )
        if pel[0] > self.terrain.lap_m + START_X_M:
            self._wrap()
        return out

    def _period_summary(self, buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
        """From the period's samples ``buf`` (SUBSTEPS, nsensordata): the user's joint torques (SUBSTEPS,
        2, 3) (Nm, servo plus feedforward), the period means (nsensordata,), the mean guide power (W), and
        the CoM's acceleration (3,) (m/s^2) and jerk (3,) (m/s^3)."""
        n, col = SUBSTEPS, self._col
        if kernels is not None:
            tau, mean, acc, jerk = np.empty((n, 2, 3)), np.empty(buf.shape[1]), np.empty(3), np.empty(3)
            power = kernels.period_summary(buf, col.servo.start, col.ff.start, col.guide.start, col.root_v.start,
                                           col.com_vel.start, TIMESTEP_S, _JERK_SCALE, tau, mean, acc, jerk)
            return tau, mean, power, acc, jerk
        return _period_summary_reference(buf, col)

    def _safe_command(self, command: np.ndarray | Sequence[float], hip: list[float]) -> list[float]:
        """The device's safety layer: the command (2,) (fraction of the limit) clamped to [-1, 1], then
        to the slew-rate limit, then zeroed where it would push a hip (angles ``hip`` (2,), rad) past
        its range of motion. Counts each kind of intervention in ``self.safety``."""
        u = [float(command[0]), float(command[1])]
        clipped = [min(max(x, -1.0), 1.0) for x in u]
        if clipped != u:
            self.safety.action_clipped += 1
        max_du = self._max_du
        limited = [min(max(c, p - max_du), p + max_du) for c, p in zip(clipped, self._u_prev)]
        if limited != clipped:
            self.safety.rate_limited += 1
        lo, hi = self._rom
        stopped = [0.0 if (q > hi and x > 0.0) or (q < lo and x < 0.0) else x for q, x in zip(hip, limited)]
        if stopped != limited:
            self.safety.rom_stop += 1
        self._u_prev = stopped
        return stopped

    def _physics_period(self, controls: list[float], base: tuple[float, float], share: tuple[float, float],
                        pitch_ref: float, rate_ref: float) -> np.ndarray:
        """Run the SUBSTEPS physics steps of one control period, with its ``controls`` (in the order of
        ``_ctrl_order``) and the trunk balance's inputs (``TrunkBalance.set_period``); returns the
        (SUBSTEPS, nsensordata) sensor samples (a buffer reused every period: copy what must outlive the
        step)."""
        m, d, buf = self.model, self.data, self._buf
        # a view of MjData's buffer, fetched once per period (not kept: a pickled copy of the simulator
        # would keep a detached copy of the view instead of its own MjData's buffer)
        sensordata = d.sensordata
        mj_step = mujoco.mj_step
        balance = self._balance
        if self.physics_in_c and balance.compiled:  # the balance runs inside mj_step, and the loop in C
            functions = mujoco_functions()
            assert functions is not None and kernels is not None
            calls = kernels.physics_period(functions, m._address, d._address, sensordata, buf, base[0], base[1],
                                           share[0], share[1], pitch_ref, rate_ref, controls, self._ctrl_bytes)
            if calls != SUBSTEPS:
                balance.check_calls(SUBSTEPS)  # raises, naming the count
            return buf
        d.ctrl[self._ctrl_order] = controls
        balance.set_period(base, share, pitch_ref, rate_ref)
        if balance.compiled:  # the balance runs inside mj_step
            for i in range(SUBSTEPS):
                mj_step(m, d)
                buf[i] = sensordata
        else:
            reference_step = balance.reference_step
            for i in range(SUBSTEPS):
                reference_step()
                mj_step(m, d)
                buf[i] = sensordata
        balance.check_calls(SUBSTEPS)
        return buf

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
        """Move the walker back by one lap (an exact symmetry of the periodic terrain).

        ``mj_forward`` runs the compiled trunk balance (MuJoCo's control callback), which writes the hip
        controls from the shifted state; without the callback its Python reference does the same first.
        The forward pass's contact forces give the next period's foot loads, by which the balance shares
        its torque between the legs in double support, so until 2026-12-23, when only the compiled
        balance ran here, the two backends parted at any wrap in double support: P1's flat motor memory
        practised with the NumPy references differed from the shipped one by up to 2 Nm."""
        lap = self.terrain.lap_m
        self.data.qpos[self.h.qpos_root[0]] -= lap
        self.data.ctrl[self.h.act_guide[0]] -= lap
        self.planner.shift(-lap)
        self.lap_offset += lap
        self._x_ref -= lap
        if not self._balance.compiled:  # the compiled balance runs inside mj_forward too (mjcb_control)
            self._balance.reference_step()
        mujoco.mj_forward(self.model, self.data)

    def _keep_pace(self, speed: float, level: bool) -> None:
        """Keep the user's preferred speed on level ground: shorter steps when faster, a harder push when
        slower (two integrators of the pelvis's filtered forward ``speed``, m/s, each within its range).
        They adapt only while ``level``: both legs on level ground, ``PACE_CLEAR_M`` from slopes and stairs."""
        self._speed_lp += (speed - self._speed_lp) * (CONTROL_PERIOD_S / PACE_FILTER_S)
        mem = self.memory
        if level:
            preferred = self.user.gait.speed_mps
            shortfall = (preferred - self._speed_lp) * CONTROL_PERIOD_S  # m/s x s
            mem.pace_step = min(max(mem.pace_step + PACE_STEP_GAIN_PER_S * shortfall / preferred, PACE_STEP_MIN), 1.0)
            mem.pace_push = min(max(mem.pace_push + PACE_PUSH_GAIN * shortfall, 0.0), self._pace_push_max)
        self.planner.pace = mem.pace_step

    def _body_touches_ground(self) -> bool:
        """Whether the trunk or a thigh touches the terrain.

        A shank grazing a stair nose is a stumble the walker recovers from, not a fall; a real fall
        also drops or pitches the pelvis, which the height and pitch criteria catch."""
        if contact_force_function() is not None:  # the same loop in C, reading MuJoCo's structs
            assert kernels is not None
            return bool(kernels.any_contact(self.data._address, self._body_geom_codes))
        return self._body_touches_ground_reference()

    def _body_touches_ground_reference(self) -> bool:
        """``_body_touches_ground`` in Python: the reference that the compiled scan reproduces."""
        n = self.data.ncon
        if not n:
            return False
        body = self._body_geom_ids
        # a Python loop over the pairs: NumPy's fancy indexing of the geom flags cost about 12 us here
        return any(geom1 in body or geom2 in body for geom1, geom2 in self.data.contact.geom[:n].tolist())


@functools.cache
def _warm_memory(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec) -> MotorMemory:
    """The user's practised motor memory: from the shipped file when it is current, else practised now."""
    stored = memory_store.load(user, device, terrain_spec)
    if stored is None:
        return practise_memory(user, device, terrain_spec)
    mem = MotorMemory(user.physiology.adaptation_rate)
    mem.base[:], mem.push[:], mem.lift[:] = stored["base"], stored["push"], stored["lift"]
    mem.warmup_falls = int(stored["warmup_falls"])
    mem.reference_activation = float(stored["reference_activation"])
    mem.reference_net_power_w = float(stored["reference_net_power_w"])
    mem.pace_step, mem.pace_push = float(stored["pace_step"]), float(stored["pace_push"])
    return mem


def practise_memory(user: UserSpec, device: DeviceSpec, terrain_spec: TerrainSpec,
                    length_scale: float = 1.0) -> MotorMemory:
    """The user's habitual torque pattern, practised over ``PRACTICE_LAPS`` laps (each at least
    WARMUP_STRIDES strides), times ``length_scale``.

    The user walks unassisted at the learning rate ``BASE_LEARNING_RATE``, which falls linearly to zero
    over the last ``PRACTICE_SETTLE_SHARE`` of the walk, so the pattern settles on the fixed point that
    the memory's forgetting gives it (``RETENTION_LOSS``); after a fall the walk starts again from the
    lap's start, keeping what was learned. Deterministic: learning uses no sensor noise and the planner's
    fixed stream of step-length variation, so every process gets the same memory.
    """
    sim = ExoSimulator(user, terrain_spec, device)
    sim.memory = MotorMemory(user.physiology.adaptation_rate)
    sim._begin()
    stride_s = 2.0 * 60.0 / user.gait.cadence_spm
    lap_s = sim.terrain.lap_m / user.gait.speed_mps * 1.3
    steps = int(length_scale * PRACTICE_LAPS * max(WARMUP_STRIDES * stride_s, lap_s) / CONTROL_PERIOD_S)
    settle_from = int(steps * (1.0 - PRACTICE_SETTLE_SHARE))
    zero = np.zeros(2)
    falls = 0
    settled_activation = []  # mean activation per control step of the settled part, falls excluded
    settled_net_power = []  # and the low-passed net joint power (W)
    for k in range(steps):
        sim.practice_rate = BASE_LEARNING_RATE * min(1.0, (steps - k) / max(steps - settle_from, 1))
        if sim.step(zero).fall:
            falls += 1
            sim._begin()
        elif k >= settle_from:
            settled_activation.append(sim.effort.mean_activation)
            settled_net_power.append(sim.effort.net_power_w)
    if not settled_activation:
        raise RuntimeError(
            f"user {user.name!r} cannot practise walking on terrain {terrain_spec.name!r}: none of the last "
            f"{steps - settle_from} of its {steps} practice control steps was walked without a fall ({falls} "
            "falls), so it has no reference activation or net power to measure effort against; check the "
            "user's traits or the terrain spec")
    sim.memory.warmup_falls = falls
    sim.memory.reference_activation = float(np.mean(settled_activation))
    sim.memory.reference_net_power_w = float(np.mean(settled_net_power))
    return sim.memory
