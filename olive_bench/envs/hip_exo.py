"""The single-agent Gymnasium environment: a simulated person walking with a bilateral hip exoskeleton."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from olive_bench.envs.reward import (  # noqa: F401  (the reward's names, as this module has always had them)
    DEFAULT_REWARD_WEIGHTS,
    EMG_DELTA_SCALE,
    HIP_RANGE_MEMORY_S,
    IMU_VARIANCE_REF,
    REWARD_TERMS,
    SMOOTHING_S,
    SWAY_REF,
    ShapedReward,
    _acceleration_variance,
    _forward_acceleration,
    _imu_statistics,
)
from olive_bench.envs.step_core import OBS_HIGH, OBS_LOW, StepCore, observation, observation_reference
from olive_bench.sim.progress import StallMonitor
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator, StepOutput
from olive_bench.sim.terrain import INTENTS
from olive_bench.specs import terrain_names, user_names

# ---------------------------------------------------------------------------- observation layout
OBSERVATION_LAYOUT: tuple[tuple[str, str, str], ...] = tuple(
    [(f"imu_{side}_{kind}_{axis}", "imu", "m/s^2" if kind == "acc" else "rad/s")
     for side in ("left", "right") for kind in ("acc", "gyro") for axis in "xyz"]
    + [("hip_angle_left", "hip", "rad"), ("hip_angle_right", "hip", "rad"),
       ("hip_velocity_left", "hip", "rad/s"), ("hip_velocity_right", "hip", "rad/s")]
    + [(f"emg_{side}_{m}", "emg", "MVC") for side in ("left", "right")
       for m in ("gluteus_maximus", "rectus_femoris", "biceps_femoris", "vastus_lateralis")]
    + [("vibration_left", "vibration", "N"), ("vibration_right", "vibration", "N")]
    + [(f"context_{intent}", "context", "1") for intent in INTENTS]
)
"""(name, group, unit) of every observation element, in order."""
OBSERVATION_NAMES: tuple[str, ...] = tuple(n for n, _, _ in OBSERVATION_LAYOUT)
OBSERVATION_SLICES: dict[str, slice] = {
    "imu": slice(0, 12), "hip": slice(12, 16), "emg": slice(16, 24), "vibration": slice(24, 26), "context": slice(26, 30),
}
"""Observation groups of the paper's state vector (eq:state) and their slices."""

CONTEXT_MODES = ("none", "oracle")


class HipExoEnv(gym.Env[np.ndarray, np.ndarray]):
    """A simulated person walks with a bilateral hip exoskeleton; the agent commands the hip torques.

    ## Description
    A sagittal-plane person (trunk, pelvis, hip, knee and ankle each side, scaled to the user) walks
    on a terrain lap that repeats without end, wearing a 2.4 kg hip exoskeleton with two 15 Nm
    actuators. The person's gait, foot placement, motor memory, fatigue and adaptation to assistance
    are simulated (``olive_bench.sim``). The agent sees only what the device senses and is scored on
    ground truth the simulator knows (effort, centre of mass, safety), reported in ``info``.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: left and right hip torque as a fraction of the device limit
    (positive flexes the hip). Values outside the box are clipped by the device's safety layer and
    counted; NaN or infinite values raise ``ValueError``; a wrong shape raises ``ValueError``. The
    safety layer also clamps the torque slew rate and stops torque that pushes past the hip's range
    of motion; ``info["safety_events"]`` counts every intervention.

    ## Observation Space
    ``Box((30,), float32)``, the paper's state grouping (``OBSERVATION_SLICES``):

    | index | group | content | unit |
    |---|---|---|---|
    | 0-5 | imu | left thigh IMU: accelerometer x, y, z, gyroscope x, y, z (mean of the 10 samples at 1 kHz) | m/s^2, rad/s |
    | 6-11 | imu | right thigh IMU, same order | m/s^2, rad/s |
    | 12-13 | hip | hip encoder flexion angle left, right | rad |
    | 14-15 | hip | hip encoder flexion velocity left, right | rad/s |
    | 16-19 | emg | left gluteus maximus, rectus femoris, biceps femoris, vastus lateralis envelope | fraction of MVC |
    | 20-23 | emg | right leg, same order | fraction of MVC |
    | 24-25 | vibration | actuator strut force vibration RMS left, right (1 kHz first difference) | N |
    | 26-29 | context | one-hot intent walk, climb, slope, uneven; zeros unless ``context="oracle"`` | 1 |

    ``OBSERVATION_NAMES`` names every element. Observations are clipped to the space's bounds and are
    never NaN.

    ## Rewards
    The paper's shaped reward (eq:reward), every term on [0, 1] and in ``info["reward_terms"]``:
    ``r = w1 * emg_decrease + w2 * (1 - effort_proxy) + w3 * (1 - stability)``, default weights
    0.4 / 0.3 / 0.3. ``emg_decrease = 0.5 + 0.5 tanh(dEMG / EMG_DELTA_SCALE)`` with dEMG the step-to-step
    decrease of the smoothed mean EMG; ``effort_proxy`` mixes thigh IMU acceleration variance and left-right
    EMG asymmetry; ``stability`` is the RMS of a CoM-sway proxy (forward thigh acceleration deviation)
    and hip-range step asymmetry. All three come from the device's sensors only.

    ## Starting State
    The walker starts at the beginning of the lap at a right heel strike, in the user's own gait,
    with the user's practised (unassisted) motor memory and no expectation of assistance. Each reset
    draws a new session: EMG electrode gains, IMU biases, all sensor noise and the user's step-to-step
    variation of step length (``step_length_cv``) come from the seed, so no two sessions walk alike.

    ## Episode End
    ``terminated`` on a fall (pelvis far below or pitched far from the gait's reference, or the trunk
    or a thigh touching the ground; ``info["fall"]``). A shank grazing a stair nose is a stumble, not
    a fall. ``truncated`` by the registered time limit.

    A user who stops walking without falling is not terminated: ``info["stalled"]`` is True while the
    CoM advanced less than ``MIN_WINDOW_SPEED_MPS`` (0.2 m/s) over the last ``STALL_WINDOW_S`` (30 s).
    A stall is a result to score (the harness counts stalled windows per session, and the leaderboard
    reports them beside falls), not an end: a user can start walking again, and ending the episode
    would let a controller that slows its user down escape the rest of the session.

    ## Arguments
    ``user`` (a name in ``envs/users``), ``terrain`` (a name in ``envs/terrains``), ``population`` (a
    tuple of users drawn uniformly at each reset instead of ``user``), ``context`` ("none" or
    "oracle"), ``reward_weights`` (three non-negative floats), ``render_mode`` (None or "rgb_array").

    ## Version History
    * v0: first release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        user: str = "P1",
        terrain: str = "flat",
        *,
        population: tuple[str, ...] | None = None,
        context: str = "none",
        reward_weights: tuple[float, float, float] = DEFAULT_REWARD_WEIGHTS,
        render_mode: str | None = None,
    ) -> None:
        if terrain not in terrain_names():
            raise ValueError(f"unknown terrain {terrain!r}; valid choices: {', '.join(terrain_names())}")
        users = tuple(population) if population is not None else (user,)
        for u in users:
            if u not in user_names():
                raise ValueError(f"unknown user {u!r}; valid choices: {', '.join(user_names())}")
        if not users:
            raise ValueError("population must name at least one user")
        if context not in CONTEXT_MODES:
            raise ValueError(f"context must be one of {', '.join(CONTEXT_MODES)}; got {context!r}")
        w = tuple(float(x) for x in reward_weights)
        if len(w) != 3 or any(not math.isfinite(x) or x < 0 for x in w) or sum(w) <= 0:
            raise ValueError(f"reward_weights must be three non-negative finite numbers, not all zero; got {reward_weights!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}; got {render_mode!r}")
        self.users = users
        self.terrain = terrain
        self.context = context
        self.reward_weights = w
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self._sims: dict[str, ExoSimulator] = {}
        self.sim: ExoSimulator | None = None
        self._renderer: Any = None
        self._renderer_model: Any = None
        self._core = StepCore(w, context == "oracle",  # type: ignore[arg-type]
                              StallMonitor(CONTROL_PERIOD_S))  # STALL_WINDOW_S and MIN_WINDOW_SPEED_MPS

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        name = self.users[int(self.np_random.integers(len(self.users)))] if len(self.users) > 1 else self.users[0]
        if name not in self._sims:
            self._sims[name] = ExoSimulator(name, self.terrain)
        self.sim = self._sims[name]
        session_rng = np.random.default_rng(self.np_random.integers(2**63))
        return self._core.reset(self.sim, self.sim.reset(session_rng))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        return self._core.step(self.sim, action)  # olive_bench.envs.step_core, compiled

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        import mujoco

        if self._renderer is None or self._renderer_model is not self.sim.model:
            self._renderer = mujoco.Renderer(self.sim.model, 360, 480)
            self._renderer_model = self.sim.model
        self._renderer.update_scene(self.sim.data, camera="side")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ the per-step parts, by name
    @property
    def _stall(self) -> StallMonitor:
        """The session's stall monitor (``info["stalled"]``); a test may replace it before a reset."""
        return self._core.stall

    @_stall.setter
    def _stall(self, monitor: StallMonitor) -> None:
        self._core.stall = monitor

    def _observation(self, out: StepOutput) -> np.ndarray:
        return observation(out, self.context == "oracle")

    def _observation_reference(self, out: StepOutput) -> np.ndarray:
        """``_observation`` in NumPy: the reference that the compiled kernel reproduces."""
        return observation_reference(out, self.context == "oracle")


__all__ = ["OBSERVATION_LAYOUT", "OBSERVATION_NAMES", "OBSERVATION_SLICES", "REWARD_TERMS", "HipExoEnv"]
