"""MuJoCo model of a sagittal-plane person wearing a bilateral hip exoskeleton, built with dm_control.mjcf.

Body: a head-arms-trunk segment rigid with the pelvis on a planar root (slide x, slide z, hinge
pitch), and hip, knee and ankle hinges on each side. Segment lengths, masses and inertias scale
with the user's height and mass (Winter's fractions; de Leva's sex-specific leg masses, DOMAIN.md
section 3). Feet touch the ground through two spheres each (heel and ball), which SIM_NOTES.md found
1.5x faster than capsules on heightfields with the same stability.

Sign conventions (all joints): hip and knee flexion positive, ankle dorsiflexion positive, pelvis
pitch positive when tilted forward. A positive hip torque flexes the hip.

Actuators, all inside MuJoCo so that no Python runs per physics step:
  * human servos (one per leg joint): PD on a set-point sent at the control rate,
    force = kp (q_ref - q) + kv (dq_ref - dq), sent as ``ctrl = q_ref + kv/kp dq_ref``;
  * human feedforward motors (one per leg joint): the user's learned torque pattern, and at the hips the
    trunk balance;
  * exoskeleton motors (one per hip): first-order torque bandwidth, ``ctrl`` in [-1, 1] of the limit;
  * pelvis guide: PD servos on the three root joints (forward, vertical, pitch), reported separately.
    The trunk is balanced by the stance hips (``Gains.trunk_kp``), through the hip feedforward motors
    at every physics step (``trunk_balance.py``); on level ground the guide's pitch servo is weakened.
"""

from __future__ import annotations

import dataclasses

from olive_bench.gl_backend import choose_gl_backend

choose_gl_backend()  # dm_control picks an OpenGL backend when it is imported: choose before it does

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mjcf  # noqa: E402

from olive_bench.sim.terrain import Terrain
from olive_bench.specs import DeviceSpec, UserSpec

TIMESTEP_S = 0.001
"""Physics step (s): 1 kHz, the IMU's sampling rate."""
GRAVITY_MPS2 = 9.81
SIDES = ("left", "right")
LEG_JOINTS = ("hip", "knee", "ankle")
PELVIS_TILT_RAD = np.radians(10.0)
"""Nominal anterior pelvic tilt while walking (DOMAIN.md section 1: 8-12 deg)."""
FOOT_SPHERE_RADIUS_M = 0.02

# Winter (after Dempster): mass fraction, COM from proximal end, radius of gyration about the COM.
_THIGH_COM, _THIGH_RG = 0.433, 0.323
_SHANK_COM, _SHANK_RG = 0.433, 0.302
_FOOT_RG = 0.475
_HAT_COM, _HAT_RG = 0.626, 0.496
# de Leva 1996 leg segment mass fractions (female, male).
_LEG_MASS = {"female": (0.1478, 0.0481, 0.0129), "male": (0.1416, 0.0433, 0.0137)}
_HAT_LENGTH_FRACTION = 0.288  # greater trochanter to glenohumeral joint, fraction of height (Winter)


@dataclasses.dataclass(frozen=True)
class BodyDims:
    """Segment dimensions (m) and masses (kg) of one user, exoskeleton excluded."""

    height_m: float
    mass_kg: float
    thigh_m: float
    shank_m: float
    foot_m: float
    ankle_height_m: float
    hip_width_m: float
    hat_m: float
    thigh_kg: float
    shank_kg: float
    foot_kg: float
    hat_kg: float
    heel_x_m: float
    """Heel sphere centre, forward of the ankle (negative: behind it)."""
    ball_x_m: float
    """Ball-of-foot sphere centre, forward of the ankle."""

    @property
    def leg_m(self) -> float:
        """Hip to ankle, knee straight (m)."""
        return self.thigh_m + self.shank_m

    @property
    def sole_z_m(self) -> float:
        """Height of the sole below the ankle joint (m), positive down."""
        return self.ankle_height_m


def body_dims(user: UserSpec) -> BodyDims:
    """Scale the segments of ``user`` from height and mass."""
    h, m = user.height_m, user.mass_kg
    thigh_f, shank_f, foot_f = _LEG_MASS[user.sex]
    foot = 0.152 * h
    return BodyDims(
        height_m=h, mass_kg=m,
        thigh_m=0.245 * h, shank_m=0.246 * h, foot_m=foot, ankle_height_m=0.039 * h,
        hip_width_m=0.191 * h, hat_m=_HAT_LENGTH_FRACTION * h,
        thigh_kg=thigh_f * m, shank_kg=shank_f * m, foot_kg=foot_f * m,
        hat_kg=(1.0 - 2.0 * (thigh_f + shank_f + foot_f)) * m,
        heel_x_m=-0.17 * foot + FOOT_SPHERE_RADIUS_M, ball_x_m=0.62 * foot,
    )


@dataclasses.dataclass(frozen=True)
class Gains:
    """Human joint servo gains (Nm/rad, Nm s/rad) and pelvis guide gains, scaled with body mass."""

    kp: np.ndarray
    """(3,) hip, knee, ankle stiffness (Nm/rad)."""
    kv: np.ndarray
    """(3,) hip, knee, ankle damping (Nm s/rad)."""
    guide_kp: np.ndarray
    """(3,) forward (N/m), vertical (N/m), pitch (Nm/rad)."""
    guide_kv: np.ndarray
    """(3,) forward (N s/m), vertical (N s/m), pitch (Nm s/rad)."""
    trunk_kp: float
    """Trunk balance by the stance hips (Nm/rad): hip torque per radian of pelvis pitch error, shared
    between the legs by their measured ground contact force."""
    trunk_kv: float
    """Its damping (Nm s/rad) on the pelvis pitch rate error."""


def default_gains(user: UserSpec) -> Gains:
    """Gains proportional to body mass (reference: 70 kg).

    A person has no pelvis guide: the stance hips hold the trunk up, so the trunk's balance is in their
    torque. ``trunk_kp`` and ``trunk_kv`` are nine tenths of the guide's pitch gains; on level ground the
    simulator scales the guide's pitch servo to a tenth (``GUIDE_SCALE_LEVEL`` in ``simulator.py``).
    """
    s = user.mass_kg / 70.0
    return Gains(
        kp=np.array([350.0, 350.0, 250.0]) * s,
        kv=np.array([30.0, 16.0, 8.0]) * s,
        guide_kp=np.array([1500.0, 1500.0, 3000.0]) * s,
        guide_kv=np.array([400.0, 250.0, 300.0]) * s,
        trunk_kp=2700.0 * s,
        trunk_kv=270.0 * s,
    )


@dataclasses.dataclass(frozen=True)
class ModelHandles:
    """Indices into the compiled model, so that the rest of the code uses names, not numbers."""

    qpos_root: np.ndarray
    """(3,) qpos addresses of root x, z, pitch."""
    qpos_leg: np.ndarray
    """(2, 3) qpos addresses of [side][hip, knee, ankle]."""
    dof_root: np.ndarray
    dof_leg: np.ndarray
    act_servo: np.ndarray
    """(2, 3) actuator ids of the human servos."""
    act_ff: np.ndarray
    """(2, 3) actuator ids of the human feedforward motors."""
    act_exo: np.ndarray
    """(2,) actuator ids of the exoskeleton motors."""
    act_guide: np.ndarray
    """(3,) actuator ids of the guide servos (x, z, pitch)."""
    pelvis_body: int
    foot_bodies: np.ndarray
    """(2,) body ids of the feet."""
    foot_geoms: frozenset[int]
    body_geoms: frozenset[int]
    """Geoms whose contact with the ground counts as a fall (trunk, thighs, shanks)."""
    sensor_slices: dict[str, slice]
    """Name -> slice into ``data.sensordata``."""


def _inertial(body: mjcf.Element, mass: float, com_z: float, length: float, rg: float, com_x: float = 0.0) -> None:
    i = mass * (rg * length) ** 2
    body.add("inertial", pos=[com_x, 0.0, com_z], mass=mass, diaginertia=[i, i, max(i * 0.1, 1e-5)])


def build_model(
    user: UserSpec, device: DeviceSpec, terrain: Terrain, gains: Gains, x_extent: tuple[float, float]
) -> tuple[mujoco.MjModel, ModelHandles]:
    """Compile the person, the exoskeleton and the terrain covering ``x_extent`` (m)."""
    d = body_dims(user)
    root = mjcf.RootElement(model="hip_exo")
    root.compiler.angle = "radian"
    root.option.timestep = TIMESTEP_S
    root.option.gravity = [0.0, 0.0, -GRAVITY_MPS2]
    root.option.integrator = "implicitfast"
    root.option.solver = "Newton"
    root.option.iterations = 10
    root.option.ls_iterations = 5
    root.option.cone = "pyramidal"
    # One kinematic tree, so at most one constraint island: MuJoCo's island decomposition (on by default)
    # only costs time here. Without it every trajectory and motor memory is the same to the bit, and a
    # flat-ground control step takes 47,000 fewer instructions (1.318 to 1.271 million, callgrind).
    root.option.flag.island = "disable"
    root.visual.headlight.ambient = [0.5, 0.5, 0.5]
    root.asset.add("texture", name="grid", type="2d", builtin="checker", width=64, height=64,
                   rgb1=[0.55, 0.6, 0.55], rgb2=[0.45, 0.5, 0.45])
    root.asset.add("material", name="ground", texture="grid", texrepeat=[4, 4], texuniform=True)
    root.asset.add("material", name="skin", rgba=[0.85, 0.7, 0.6, 1])
    root.asset.add("material", name="exo", rgba=[0.15, 0.25, 0.6, 1])
    root.default.geom.contype = 0
    root.default.geom.conaffinity = 0
    root.default.geom.friction = [1.0, 0.005, 0.0001]
    root.default.joint.damping = 0.5
    root.default.joint.armature = 0.01

    terrain.add_to_mjcf(root, *x_extent)
    for g in root.worldbody.find_all("geom"):
        g.contype, g.conaffinity = 1, 0
    root.worldbody.add("light", pos=[0, -3, 4], dir=[0, 1, -1], directional=True)
    root.worldbody.add("camera", name="side", mode="trackcom", pos=[0.5, -3.5, 1.0], xyaxes=[1, 0, 0, 0, 0.3, 1])

    # the root joints' qpos are the pelvis's world x, z and pitch: the body frame starts at the origin
    pelvis = root.worldbody.add("body", name="pelvis", pos=[0.0, 0.0, 0.0])
    pelvis.add("joint", name="root_x", type="slide", axis=[1, 0, 0], damping=0.0, armature=0.0)
    pelvis.add("joint", name="root_z", type="slide", axis=[0, 0, 1], damping=0.0, armature=0.0)
    pelvis.add("joint", name="root_pitch", type="hinge", axis=[0, 1, 0], damping=0.0, armature=0.0)
    # HAT centre of mass above the hips, leaning back by the nominal tilt so the trunk is upright
    # when the pelvis is tilted forward by PELVIS_TILT_RAD.
    hat_com = _HAT_COM * d.hat_m
    tilt = PELVIS_TILT_RAD
    exo_pelvis = device.pelvis_mass_kg
    com_x, com_z = -hat_com * np.sin(tilt), hat_com * np.cos(tilt)
    total = d.hat_kg + exo_pelvis
    i_hat = d.hat_kg * (_HAT_RG * d.hat_m) ** 2
    pelvis.add("inertial", pos=[com_x * d.hat_kg / total, 0.0, com_z * d.hat_kg / total], mass=total,
               diaginertia=[i_hat, i_hat, i_hat * 0.3])
    trunk_top = [-d.hat_m * np.sin(tilt), 0.0, d.hat_m * np.cos(tilt)]
    pelvis.add("geom", name="trunk", type="capsule", fromto=[0, 0, 0.05, *trunk_top], size=[0.12 * d.height_m / 1.75],
               material="skin", conaffinity=1, mass=0)
    pelvis.add("geom", name="head", type="sphere", pos=[trunk_top[0], 0, trunk_top[2] + 0.15 * d.height_m / 1.75],
               size=[0.1 * d.height_m / 1.75], material="skin", mass=0)
    pelvis.add("geom", name="exo_belt", type="box", size=[0.08, 0.5 * d.hip_width_m + 0.03, 0.05], pos=[-0.05, 0, 0.02],
               material="exo", mass=0)

    r = FOOT_SPHERE_RADIUS_M
    for k, side in enumerate(SIDES):
        y = 0.5 * d.hip_width_m * (1 if k == 0 else -1)
        thigh = pelvis.add("body", name=f"thigh_{side}", pos=[0, y, 0])
        thigh.add("joint", name=f"hip_{side}", type="hinge", axis=[0, -1, 0], range=[-0.6, 2.0], limited=True)
        cuff = device.thigh_cuff_mass_kg
        tm = d.thigh_kg + cuff
        tcom = (d.thigh_kg * _THIGH_COM + cuff * 0.6) / tm * d.thigh_m
        _inertial(thigh, tm, -tcom, d.thigh_m, _THIGH_RG)
        thigh.add("geom", name=f"thigh_{side}", type="capsule", fromto=[0, 0, 0, 0, 0, -d.thigh_m],
                  size=[0.06 * d.height_m / 1.75], material="skin", conaffinity=1, mass=0)
        thigh.add("geom", name=f"cuff_{side}", type="cylinder", fromto=[0, 0, -0.5 * d.thigh_m, 0, 0, -0.65 * d.thigh_m],
                  size=[0.07 * d.height_m / 1.75], material="exo", mass=0)
        thigh.add("site", name=f"imu_{side}", pos=[0.07, 0, -0.55 * d.thigh_m], size=[0.01])
        thigh.add("site", name=f"strut_{side}", pos=[0, 0, -0.1], size=[0.01])
        shank = thigh.add("body", name=f"shank_{side}", pos=[0, 0, -d.thigh_m])
        shank.add("joint", name=f"knee_{side}", type="hinge", axis=[0, 1, 0], range=[-0.05, 2.4], limited=True)
        _inertial(shank, d.shank_kg, -_SHANK_COM * d.shank_m, d.shank_m, _SHANK_RG)
        # the collision capsule stops short of the ankle: the foot's spheres are the foot's contact, and a
        # shank touching the ground (a trip) should mean the shin, not the malleoli
        shank.add("geom", name=f"shank_{side}", type="capsule", fromto=[0, 0, 0, 0, 0, -(d.shank_m - 0.08)],
                  size=[0.045 * d.height_m / 1.75], material="skin", conaffinity=1, mass=0)
        foot = shank.add("body", name=f"foot_{side}", pos=[0, 0, -d.shank_m])
        foot.add("joint", name=f"ankle_{side}", type="hinge", axis=[0, -1, 0], range=[-0.75, 0.75], limited=True)
        _inertial(foot, d.foot_kg, -0.5 * d.ankle_height_m, d.foot_m, _FOOT_RG,
                  com_x=0.5 * (d.heel_x_m + d.ball_x_m))
        sole = -d.ankle_height_m + r
        for part, x in (("heel", d.heel_x_m), ("ball", d.ball_x_m)):
            foot.add("geom", name=f"{part}_{side}", type="sphere", pos=[x, 0, sole], size=[r], conaffinity=1,
                     condim=3, solref=[0.015, 1.0], material="skin", mass=0)
        foot.add("geom", name=f"foot_vis_{side}", type="capsule", fromto=[d.heel_x_m, 0, sole, d.ball_x_m + 0.04, 0, sole],
                 size=[r * 0.9], material="skin", mass=0, contype=0, conaffinity=0)

    limit = device.torque_limit_nm
    for k, side in enumerate(SIDES):
        strength = user.physiology.strength_left if k == 0 else user.physiology.strength_right
        for j, joint in enumerate(LEG_JOINTS):
            kp, kv = gains.kp[j] * strength, gains.kv[j] * strength
            root.actuator.add("general", name=f"servo_{joint}_{side}", joint=f"{joint}_{side}",
                              gainprm=[kp], biasprm=[0, -kp, -kv], biastype="affine", ctrllimited=False)
        for joint in LEG_JOINTS:
            root.actuator.add("motor", name=f"ff_{joint}_{side}", joint=f"{joint}_{side}", ctrllimited=False)
    for side in SIDES:
        root.actuator.add("general", name=f"exo_{side}", joint=f"hip_{side}", dyntype="filter",
                          dynprm=[1.0 / (2.0 * np.pi * device.bandwidth_hz)], gainprm=[limit],
                          ctrllimited=True, ctrlrange=[-1, 1])
    for i, joint in enumerate(("root_x", "root_z", "root_pitch")):
        kp, kv = gains.guide_kp[i], gains.guide_kv[i]
        root.actuator.add("general", name=f"guide_{joint[5:]}", joint=joint, gainprm=[kp], biasprm=[0, -kp, -kv],
                          biastype="affine", ctrllimited=False)

    sensors: list[tuple[str, int]] = []

    def sensor(kind: str, name: str, dim: int, **kw: object) -> None:
        root.sensor.add(kind, name=name, **kw)
        sensors.append((name, dim))

    for side in SIDES:
        sensor("accelerometer", f"acc_{side}", 3, site=f"imu_{side}")
        sensor("gyro", f"gyro_{side}", 3, site=f"imu_{side}")
    for side in SIDES:
        for joint in LEG_JOINTS:
            sensor("jointpos", f"q_{joint}_{side}", 1, joint=f"{joint}_{side}")
    for side in SIDES:
        for joint in LEG_JOINTS:
            sensor("jointvel", f"dq_{joint}_{side}", 1, joint=f"{joint}_{side}")
    for side in SIDES:
        for joint in LEG_JOINTS:
            sensor("actuatorfrc", f"servo_{joint}_{side}", 1, actuator=f"servo_{joint}_{side}")
    for side in SIDES:
        for joint in LEG_JOINTS:
            sensor("actuatorfrc", f"ff_{joint}_{side}", 1, actuator=f"ff_{joint}_{side}")
    for side in SIDES:
        sensor("actuatorfrc", f"exo_{side}", 1, actuator=f"exo_{side}")
    for name in ("x", "z", "pitch"):
        sensor("actuatorfrc", f"guide_{name}", 1, actuator=f"guide_{name}")
    for name in ("x", "z", "pitch"):
        sensor("jointvel", f"dq_root_{name}", 1, joint=f"root_{name}")
    for side in SIDES:
        sensor("force", f"strut_{side}", 3, site=f"strut_{side}")
    sensor("subtreecom", "com", 3, body="pelvis")
    sensor("subtreelinvel", "com_vel", 3, body="pelvis")

    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    slices: dict[str, slice] = {}
    start = 0
    for name, dim in sensors:
        slices[name] = slice(start, start + dim)
        start += dim
    assert start == model.nsensordata

    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def aid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    def gid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    root_j = [jid(n) for n in ("root_x", "root_z", "root_pitch")]
    leg_j = [[jid(f"{j}_{s}") for j in LEG_JOINTS] for s in SIDES]
    handles = ModelHandles(
        qpos_root=np.array([model.jnt_qposadr[j] for j in root_j]),
        qpos_leg=np.array([[model.jnt_qposadr[j] for j in row] for row in leg_j]),
        dof_root=np.array([model.jnt_dofadr[j] for j in root_j]),
        dof_leg=np.array([[model.jnt_dofadr[j] for j in row] for row in leg_j]),
        act_servo=np.array([[aid(f"servo_{j}_{s}") for j in LEG_JOINTS] for s in SIDES]),
        act_ff=np.array([[aid(f"ff_{j}_{s}") for j in LEG_JOINTS] for s in SIDES]),
        act_exo=np.array([aid(f"exo_{s}") for s in SIDES]),
        act_guide=np.array([aid(f"guide_{n}") for n in ("x", "z", "pitch")]),
        pelvis_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pelvis"),
        foot_bodies=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"foot_{s}") for s in SIDES]),
        foot_geoms=frozenset(gid(f"{p}_{s}") for p in ("heel", "ball") for s in SIDES),
        body_geoms=frozenset([gid("trunk")] + [gid(f"thigh_{s}") for s in SIDES]),
        sensor_slices=slices,
    )
    return model, handles
