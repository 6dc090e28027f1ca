"""The stance hips' trunk balance, run at every physics step.

The simulated person holds the trunk upright with the loaded legs' hips: a PD loop on the pelvis pitch
whose torque is shared between the legs by their measured ground contact force. Its error is the
pelvis's pitch and its torque acts on the hips, which no MuJoCo actuator can express (an actuator's
force depends on its own transmission's length and velocity). So it runs in MuJoCo's ``mjcb_control``
callback, which ``mj_step`` calls before computing the actuator forces; the callback is compiled in
``_kernels.c`` (``trunk_balance``) and installed through ``ctypes``, so no Python runs per physics step.
Where the kernels are not built, ``ExoSimulator`` calls ``reference_step`` before each physics step
instead: the same arithmetic in Python.

Each physics step, from the current pelvis pitch q (rad) and pitch rate v (rad/s)::

    torque = kp (pitch_ref - q) + kv (rate_ref - v)                     (Nm)
    ctrl[hip ff left]  = base_left  + share_left  * torque
    ctrl[hip ff right] = base_right + share_right * torque

``base`` (the rest of each hip's feedforward torque), ``share``, ``pitch_ref`` and ``rate_ref`` are set
once per control period (``TrunkBalance.set_period``); ``kp`` and ``kv`` are the user's
``Gains.trunk_kp`` and ``trunk_kv``.

``mjcb_control`` is global to the process: the callback drives only the MjData registered with it and
leaves every other model (Gymnasium's Walker2d in ``benchmarks/env_speed.py``, say) untouched. Installing
it fails with a clear error where another ``mjcb_control`` is already installed, and every control period
checks that the callback ran once per physics step (it counts its calls), so a callback replaced later
cannot silently turn the balance off.
"""

from __future__ import annotations

import ctypes
import threading
import weakref

import mujoco
import numpy as np

from olive_bench.sim.kernels import kernels

PARAMS = ("base_left", "base_right", "share_left", "share_right", "pitch_ref", "rate_ref", "kp", "kv", "calls")
"""Layout of the parameter vector (9,) float64 that the compiled callback reads (``_kernels.c``)."""
_CALLS = PARAMS.index("calls")

_CALLBACK_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
_callback: object | None = None
"""The installed ctypes handle of the compiled callback (kept: MuJoCo's bindings hold only its address)."""
_install_lock = threading.Lock()


def _install_callback() -> None:
    """Install the compiled callback as MuJoCo's ``mjcb_control`` (once per process)."""
    global _callback
    with _install_lock:
        current = mujoco.get_mjcb_control()
        if _callback is not None and current is _callback:
            return
        if current is not None:
            raise RuntimeError(
                "MuJoCo's mjcb_control callback is already set (to "
                f"{current!r}); olive-bench's simulated user balances the trunk in that callback. Unset it "
                "(mujoco.set_mjcb_control(None)) before creating an olive-bench environment, or run with "
                "OLIVE_BENCH_KERNELS=numpy, where the balance runs in Python and needs no callback")
        handle = _CALLBACK_TYPE(kernels.balance_callback())
        mujoco.set_mjcb_control(handle)
        _callback = handle


class TrunkBalance:
    """The trunk balance of one simulator's ``data`` (an ``mujoco.MjData``).

    ``qpos_pitch`` and ``dof_pitch``: the pelvis pitch's index in ``qpos`` and ``qvel``; ``act_hips``: the
    left and right hip feedforward motors' actuator indices; ``kp`` (Nm/rad), ``kv`` (Nm s/rad): the gains.
    ``compiled``: run in the compiled callback (default: where the kernels are built).
    """

    def __init__(self, data: mujoco.MjData, qpos_pitch: int, dof_pitch: int, act_hips: tuple[int, int],
                 kp: float, kv: float, compiled: bool | None = None) -> None:
        self.compiled = kernels is not None if compiled is None else compiled
        if self.compiled and kernels is None:
            raise ValueError("compiled=True, but olive_bench.sim._kernels is not built")
        self.params = np.zeros(len(PARAMS))
        """(9,) float64, laid out as ``PARAMS``."""
        self.params[PARAMS.index("kp")] = kp
        self.params[PARAMS.index("kv")] = kv
        self._index = (qpos_pitch, dof_pitch, act_hips[0], act_hips[1])
        self._finalizer: weakref.finalize | None = None
        self.attach(data)

    def attach(self, data: mujoco.MjData) -> None:
        """Drive ``data`` (after a copy of the simulator made a new MjData); forgets any earlier one."""
        self.detach()
        self._data = data
        if self.compiled:
            _install_callback()
            address = data._address
            kernels.balance_register(data, address, data.qpos, data.qvel, data.ctrl, self.params, *self._index)
            self._finalizer = weakref.finalize(self, kernels.balance_unregister, address)

    def detach(self) -> None:
        """Stop driving the current MjData (a no-op where none is driven)."""
        if self._finalizer is not None:
            self._finalizer()
            self._finalizer = None

    def set_period(self, base: tuple[float, float], share: tuple[float, float], pitch_ref: float,
                   rate_ref: float) -> None:
        """Set the period's hip feedforward ``base`` (Nm, left and right), the legs' ``share`` of the
        balance torque, and the pelvis pitch reference (rad) and its rate (rad/s); resets the call count."""
        p = self.params
        p[0], p[1], p[2], p[3], p[4], p[5] = base[0], base[1], share[0], share[1], pitch_ref, rate_ref
        p[_CALLS] = 0.0

    def reference_step(self) -> None:
        """The callback's arithmetic in Python, for one physics step (where the callback is not compiled)."""
        d, p = self._data, self.params
        qpos_pitch, dof_pitch, act_left, act_right = self._index
        torque = p[6] * (p[4] - d.qpos[qpos_pitch]) + p[7] * (p[5] - d.qvel[dof_pitch])
        d.ctrl[act_left] = p[0] + p[2] * torque
        d.ctrl[act_right] = p[1] + p[3] * torque
        p[_CALLS] += 1.0

    def check_calls(self, steps: int) -> None:
        """Raise RuntimeError unless the balance ran ``steps`` times since ``set_period``."""
        calls = self.params[_CALLS]
        if calls != steps:
            raise RuntimeError(
                f"the trunk balance ran {calls:.0f} times in a control period of {steps} physics steps: MuJoCo's "
                "mjcb_control callback was replaced or unset after the environment was created "
                "(olive-bench's simulated user balances the trunk in it). Leave mjcb_control alone while "
                "olive-bench environments run, or set OLIVE_BENCH_KERNELS=numpy")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_finalizer"] = None  # the copy registers its own MjData (ExoSimulator.__setstate__)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.attach(self._data)
