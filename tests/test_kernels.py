"""The compiled per-period kernels agree with their NumPy references, check their inputs, and are built in CI."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from olive_bench.envs import hip_exo
from olive_bench.envs.hip_exo import HipExoEnv
from olive_bench.sim import kernels as kernel_choice
from olive_bench.sim.physiology import EffortModel
from olive_bench.sim.sensors import DeviceSensors, EmgSynthesizer
from olive_bench.sim.simulator import _JERK_SCALE, SUBSTEPS, TIMESTEP_S, SensorColumns, _period_summary_reference

K = kernel_choice.kernels
needs_kernels = pytest.mark.skipif(K is None, reason="olive_bench.sim._kernels is not built here")
RTOL = 1e-12


def _close(a, b) -> None:
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=RTOL, atol=1e-15)


@pytest.mark.skipif(not os.environ.get("CI"), reason="only CI must have a C compiler")
def test_kernels_are_built_in_ci() -> None:
    assert kernel_choice.KERNEL_BACKEND == "compiled"
    assert kernel_choice.contact_force_function() is not None  # built with MuJoCo's headers, of this version
    assert K.NUMPY_FAST_PATH == 1  # built with NumPy's headers: arrays are read without the buffer protocol


def test_a_bad_backend_choice_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="valid: auto, compiled, numpy"):
        kernel_choice._load("fast")
    assert kernel_choice._load("numpy") is None


def _torques(rng: np.random.Generator, n: int = 10) -> np.ndarray:
    # signed torques (Nm) spanning small to saturating values, and some exact zeros
    x = rng.standard_normal((n, 2, 3)) * 10 ** rng.uniform(-1, 2.5, (n, 2, 3))
    x[rng.random((n, 2, 3)) < 0.05] = 0.0
    return x


@needs_kernels
def test_effort_kernel_matches_the_reference() -> None:
    rng = np.random.default_rng(0)
    for trial in range(200):
        models = [EffortModel(60.0 + trial % 30, (1.0, 0.8), 12.0, ("female", "male")[trial % 2]) for _ in range(2)]
        for m in models:
            m.fatigue[:] = rng.uniform(0.0, 0.5, 2) if trial % 3 else 0.0
            m.reference_activation = 0.1 if trial % 2 else None
        fatigue_before = models[0].fatigue.copy()
        models[1].fatigue[:] = fatigue_before
        # the simulator passes strided views of its sensor buffer: test those, not only contiguous arrays
        buf = rng.standard_normal((10, 20)) * 30
        tau_servo = buf[:, 2:8].reshape(10, 2, 3)
        omega = buf[:, 11:17].reshape(10, 2, 3) / 10
        tau = tau_servo + _torques(rng)
        fast = models[0]._joint_terms(tau, tau_servo, omega, 0.01)
        slow = models[1]._step_reference(tau, tau_servo, omega, 0.01)
        _close(fast[0], slow[0])
        _close(fast[1], slow[1])
        _close(fast[2], slow[2])
        _close(fast[3], slow[3])
        _close(fast[3], float(np.sum(tau * omega)))
        _close(models[0].fatigue, models[1].fatigue)
        _close(models[0].mean_activation, models[1].mean_activation)
    assert models[0].mean_activation > 0.0


@needs_kernels
def test_emg_kernels_match_the_reference_over_a_session() -> None:
    rng = np.random.default_rng(1)
    fast, slow = EmgSynthesizer(1.0, 0.2, 0.05), EmgSynthesizer(1.0, 0.2, 0.05)
    fast.reset(np.random.default_rng(5))
    slow.reset(np.random.default_rng(5))
    rng_fast, rng_slow = np.random.default_rng(9), np.random.default_rng(9)
    fatigue = np.array([0.1, 0.3])
    outputs = []
    for _ in range(300):
        a_net, a_cc = rng.uniform(0.0, 1.2, (2, 3)), rng.uniform(0.0, 0.3, (2, 3))
        tau_mean = rng.standard_normal((2, 3)) * 20
        exc_fast = EmgSynthesizer.excitation(a_net, a_cc, tau_mean)
        exc_slow = EmgSynthesizer._excitation_reference(a_net, a_cc, tau_mean)
        _close(exc_fast, exc_slow)
        out_fast = fast.step(exc_fast, fatigue, 0.01, rng_fast)
        out_slow = slow._step_reference(np.array(exc_slow), fatigue, 0.01, rng_slow)
        _close(out_fast, out_slow)
        outputs.append(out_fast)
    for name in ("activation", "drift", "_noise", "_delay", "gain"):
        _close(getattr(fast, name), getattr(slow, name))
    assert np.ptp(np.array(outputs), axis=0).min() > 0.0  # every channel moved


@needs_kernels
def test_vibration_and_imu_kernels_match_the_references() -> None:
    rng = np.random.default_rng(2)
    prev = np.array([3.0, 5.0])
    for _ in range(300):
        buf = rng.standard_normal((10, 40)) * 50
        strut = buf[:, 21:27].reshape(10, 2, 3)
        r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
        fast = DeviceSensors.vibration(strut, prev, r1)
        slow = DeviceSensors._vibration_reference(strut, prev, r2)
        _close(fast[0], slow[0])
        _close(fast[1], slow[1])
        prev = fast[1]
        imu = rng.standard_normal((10, 12)) * 4 + 9.81
        forward, variance = hip_exo._imu_statistics(imu)
        _close(forward, hip_exo._forward_acceleration(imu))
        _close(variance, hip_exo._acceleration_variance(imu))


@needs_kernels
@pytest.mark.parametrize("context", ["none", "oracle"])
def test_observation_kernel_matches_the_reference_with_bad_values(context: str) -> None:
    rng = np.random.default_rng(4)
    env = HipExoEnv("P1", "flat", context=context)
    env.reset(seed=0)
    assert env.sim is not None
    real = env.sim.step(np.zeros(2))
    for trial in range(200):
        out = dataclasses.replace(real, imu=rng.standard_normal((10, 12)) * 80, hip_angle=rng.standard_normal(2) * 2,
                                  hip_velocity=rng.standard_normal(2) * 30, emg=rng.standard_normal(8) * 3,
                                  vibration=rng.standard_normal(2) * 1500, intent_index=trial % 4)
        if trial % 7 == 0:
            out.emg[trial % 8] = (np.nan, np.inf, -np.inf)[trial % 3]
        fast = env._observation(out)
        slow = env._observation_reference(out)
        assert fast.dtype == slow.dtype == np.float32
        np.testing.assert_array_equal(fast, slow)  # float32 after clipping: equal, not merely close
        assert np.isfinite(fast).all()


@needs_kernels
def test_kernels_name_a_wrong_shape_or_type() -> None:
    good = np.zeros((10, 2, 3))
    caps = np.ones((2, 3))
    args = [good, good, good, caps, caps, np.zeros(2), np.ones(3), np.ones(3), 0.5, 0.3, 1.5,
            np.empty((2, 3)), np.empty((2, 3))]
    bad = list(args)
    bad[3] = np.ones((3, 2))
    with pytest.raises(ValueError, match=r"capacity_flexing must have shape \(2, 3\); got shape \(3, 2\)"):
        K.effort(*bad)
    bad = list(args)
    bad[0] = np.zeros((10, 2, 3), dtype=np.float32)
    with pytest.raises(TypeError, match="tau must be a float64 array"):
        K.effort(*bad)
    with pytest.raises(TypeError, match="takes 13 arguments"):
        K.effort(*args[:5])
    with pytest.raises(ValueError, match=r"imu must have shape \(n, 12\)"):
        K.imu_statistics(np.zeros((10, 6)))


# a sensor layout like the simulator's: (SUBSTEPS, 56) samples, hip angle columns two apart
_COLUMNS = SensorColumns(imu=slice(0, 12), servo=slice(12, 18), ff=slice(50, 56), dq=slice(18, 24),
                         exo=slice(24, 26), guide=slice(26, 29), root_v=slice(29, 32), strut=slice(32, 38),
                         com=slice(38, 41), com_vel=slice(41, 44), q_hip=slice(44, 47, 2), dq_hip=slice(47, 50, 2))
_NCOL = 56


@needs_kernels
def test_period_summary_kernel_matches_the_reference() -> None:
    rng = np.random.default_rng(6)
    col = _COLUMNS
    for _ in range(300):
        buf = rng.standard_normal((SUBSTEPS, _NCOL)) * 10 ** rng.uniform(-2, 2, _NCOL)
        tau, mean, acc, jerk = np.empty((SUBSTEPS, 2, 3)), np.empty(_NCOL), np.empty(3), np.empty(3)
        power = K.period_summary(buf, col.servo.start, col.ff.start, col.guide.start, col.root_v.start,
                                 col.com_vel.start, TIMESTEP_S, _JERK_SCALE, tau, mean, acc, jerk)
        ref = _period_summary_reference(buf, col)
        for fast, slow in zip((tau, mean, power, acc, jerk), ref):
            _close(fast, slow)


class _Subclass(np.ndarray):
    """An ndarray subclass: the kernels read it through the buffer protocol, not from its fields."""


@needs_kernels
def test_arrays_read_from_their_fields_and_through_the_buffer_protocol_agree() -> None:
    # exact ndarrays take the fast path (where built with NumPy's headers); memoryviews and subclasses
    # take the buffer protocol: the same inputs give the same bits, strided views included
    rng = np.random.default_rng(11)
    col = _COLUMNS
    wide = rng.standard_normal((SUBSTEPS, 2 * _NCOL))
    for buf in (wide[:, ::2], np.ascontiguousarray(wide[:, ::2])):
        runs = []
        for wrap in (lambda a: a, memoryview, lambda a: a.view(_Subclass)):
            outs = [np.empty((SUBSTEPS, 2, 3)), np.empty(_NCOL), np.empty(3), np.empty(3)]
            arg = buf if wrap is memoryview and not buf.flags.c_contiguous else wrap(buf)
            power = K.period_summary(arg, col.servo.start, col.ff.start, col.guide.start, col.root_v.start,
                                     col.com_vel.start, TIMESTEP_S, _JERK_SCALE, *[wrap(o) for o in outs])
            runs.append([power] + outs)
        for other in runs[1:]:
            for a, b in zip(runs[0], other):
                assert np.array_equal(np.asarray(a), np.asarray(b))


@needs_kernels
def test_the_fast_path_refuses_what_the_buffer_protocol_refuses() -> None:
    buf = np.zeros((SUBSTEPS, _NCOL))
    col = _COLUMNS

    def summary(buf, tau):
        return K.period_summary(buf, col.servo.start, col.ff.start, col.guide.start, col.root_v.start,
                                col.com_vel.start, TIMESTEP_S, _JERK_SCALE, tau, np.empty(_NCOL), np.empty(3),
                                np.empty(3))

    frozen = np.empty((SUBSTEPS, 2, 3))
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match="must be a writable float64 array"):
        summary(buf, frozen)
    with pytest.raises(TypeError, match="must be a float64 array"):
        summary(buf.astype(">f8"), np.empty((SUBSTEPS, 2, 3)))  # byte-swapped
    with pytest.raises(TypeError, match="must be a float64 array"):
        summary(buf.astype(np.float32), np.empty((SUBSTEPS, 2, 3)))
    with pytest.raises(ValueError, match=r"tau must have shape \(n, 2, 3\); got shape \(10, 3, 2\)"):
        summary(buf, np.empty((SUBSTEPS, 3, 2)))


@needs_kernels
def test_device_samples_kernel_matches_the_reference_to_the_sign_of_zero() -> None:
    rng = np.random.default_rng(7)
    col = _COLUMNS
    fast, slow = DeviceSensors(1.0), DeviceSensors(1.0)
    fast.reset(np.random.default_rng(1))
    slow.reset(np.random.default_rng(1))
    r1, r2 = np.random.default_rng(2), np.random.default_rng(2)
    for trial in range(300):
        buf = rng.standard_normal((SUBSTEPS, 50)) * 5
        # hip angles within half an encoder step of zero: Python's round() gives 0, never -0
        buf[-1, col.q_hip] = rng.uniform(-2e-4, 2e-4, 2) if trial % 2 else rng.uniform(-1.0, 1.0, 2)
        got = fast.read(buf, col.imu, col.q_hip, col.dq_hip, r1)
        want = slow._read_reference(buf, col.imu, col.q_hip, col.dq_hip, r2)
        _close(got[0], want[0])
        _close(got[2], want[2])
        np.testing.assert_array_equal(got[1], want[1])
        assert (np.signbit(got[1]) == np.signbit(want[1])).all()


_ROLLOUT = textwrap.dedent("""
    import json, sys
    import numpy as np, gymnasium as gym
    import olive_bench
    from olive_bench.sim.kernels import KERNEL_BACKEND
    env = gym.make("olive_bench/HipExo-Uneven-P2-v0")
    obs, info = env.reset(seed=11)
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(150):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        rows.append(obs.tolist() + [reward, info["metabolic_rate"]] + list(info["reward_terms"].values()))
    print(json.dumps({"backend": KERNEL_BACKEND, "rows": rows}))
""")


def _run_with_each_backend(script: str) -> dict[str, dict]:
    """The JSON that ``script`` prints last, run in a child process with each backend, by backend."""
    results = {}
    for backend in ("numpy", "compiled"):
        env = dict(os.environ, OLIVE_BENCH_KERNELS=backend)
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300,
                              check=True)
        results[backend] = json.loads(done.stdout.strip().splitlines()[-1])
        assert results[backend]["backend"] == backend
    return results


@needs_kernels
def test_a_rollout_is_the_same_with_either_backend() -> None:
    results = _run_with_each_backend(_ROLLOUT)
    _close(results["compiled"]["rows"], results["numpy"]["rows"])


_LAP_WRAP = textwrap.dedent("""
    import json
    import numpy as np
    from olive_bench.sim.kernels import KERNEL_BACKEND
    from olive_bench.sim.simulator import ExoSimulator
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(5))
    for _ in range(40):
        sim.step(np.zeros(2))
    while min(sim._foot_loads(sim.data)) < 100.0:  # double support: the balance shares its torque by load
        sim.step(np.zeros(2))
    sim._wrap()  # what a walk does at the end of each lap (every 20 m on flat ground)
    after = [sim.data.ctrl.tolist()]
    for _ in range(40):
        out = sim.step(np.full(2, 0.2))
        after.append(sim.data.qpos.tolist() + sim.data.qvel.tolist() + [out.metabolic_rate])
    print(json.dumps({"backend": KERNEL_BACKEND, "after": after}))
""")


@needs_kernels
def test_a_lap_wrap_is_the_same_with_either_backend() -> None:
    # the wrap's mj_forward runs the compiled trunk balance; the NumPy path must write the same controls
    # first, or the two part there (up to 2 Nm in a practised motor memory before the fix)
    results = _run_with_each_backend(_LAP_WRAP)
    for compiled_row, numpy_row in zip(results["compiled"]["after"], results["numpy"]["after"], strict=True):
        _close(compiled_row, numpy_row)


@needs_kernels
def test_the_motor_memory_kernels_match_the_references() -> None:
    from olive_bench.sim.human import MotorMemory, phase_bins

    rng = np.random.default_rng(6)
    fast, slow = MotorMemory(0.3), MotorMemory(0.3)
    fast.base[:] = slow.base[:] = rng.standard_normal(fast.base.shape) * 20
    for _ in range(300):
        mode = tuple(int(m) for m in rng.integers(0, fast.base.shape[0], 2))
        phase = tuple(float(p) for p in rng.uniform(0.0, 1.0, 2))
        assert fast.feedforward(mode, phase) == slow._feedforward_reference(mode, phase)
        exo = rng.standard_normal(2) * 5
        fast.adapt(mode, phase, exo)
        slow._adapt_reference(mode, phase, exo, 0.5 * slow.adaptation_rate)
        assert fast.expected_exo.tobytes() == slow.expected_exo.tobytes()
    assert np.count_nonzero(fast.expected_exo) > 200
    with pytest.raises(IndexError, match="gait mode 9 or phase bin 0 out of range"):
        K.memory_adapt(fast.expected_exo, 9, 0, 0, 0, 0.1, 1.0, 1.0)
    with pytest.raises(ValueError, match="base .* and expected .* disagree"):
        K.memory_feedforward(fast.base[:, :, :, :10], fast.expected_exo, 0, 0, *phase_bins((0.1, 0.2)))


@needs_kernels
def test_the_physics_loop_in_c_gives_the_python_loops_bits() -> None:
    """``ExoSimulator.physics_in_c`` (``kernels.physics_period``) against the same steps through
    ``mujoco.mj_step``: 3 s of random torque on the course, every sample and state equal to the bit."""
    from olive_bench.sim.simulator import ExoSimulator

    runs = []
    for in_c in (True, False):
        sim = ExoSimulator("P3", "course")
        assert sim.physics_in_c  # where the kernels are built, MuJoCo's functions are found
        sim.physics_in_c = in_c
        sim.reset(np.random.default_rng(2))
        rng = np.random.default_rng(8)
        rows = []
        for _ in range(300):
            out = sim.step(rng.uniform(-1, 1, 2))
            rows.append(np.concatenate([sim._buf.ravel(), sim.data.qpos, sim.data.qvel, out.imu.ravel(), out.emg,
                                        [out.metabolic_rate]]))
        runs.append(np.array(rows))
    assert runs[0].tobytes() == runs[1].tobytes()


@pytest.mark.skipif(kernel_choice.contact_force_function() is None,
                    reason="the kernels' contact scans are not built here (no MuJoCo headers of this version)")
def test_the_contact_scans_in_c_give_the_python_loops_values() -> None:
    """``kernels.foot_loads`` and ``kernels.any_contact`` against their Python loops at every control step
    of 4 s of random torque on the course (stairs, slope and cobbles: one and several contacts per foot),
    to the bit, and the thigh-and-trunk scan also with the feet marked, so that it sees contacts."""
    from olive_bench.sim.simulator import ExoSimulator

    sim = ExoSimulator("P3", "course")
    sim.reset(np.random.default_rng(5))
    rng = np.random.default_rng(9)
    feet = bytes(1 if code else 0 for code in sim._foot_loads._foot_side)
    loaded_steps = touching_steps = 0
    for _ in range(400):
        sim.step(rng.uniform(-1, 1, 2))
        fast = sim._foot_loads.loads_and_heights(sim.data)
        slow = sim._foot_loads._loads_and_heights_reference(sim.data)
        assert np.asarray(fast).tobytes() == np.asarray(slow).tobytes()
        loaded_steps += fast[0][0] > 0.0 and fast[0][1] > 0.0
        assert sim._body_touches_ground() == sim._body_touches_ground_reference()
        body = sim._body_geom_codes
        sim._body_geom_codes = feet  # the same scan over the foot geoms, which do touch the ground
        touching_steps += sim._body_touches_ground()
        assert sim._body_touches_ground() == any(
            feet[g1] or feet[g2] for g1, g2 in sim.data.contact.geom[:sim.data.ncon].tolist())
        sim._body_geom_codes = body
    assert loaded_steps > 20 and touching_steps == 400  # double support happened; a foot was always down


@needs_kernels
def test_the_contact_scans_are_not_used_with_another_mujoco_version(monkeypatch) -> None:
    """The scans read MuJoCo's structs as the build's headers lay them out: with a library of another
    version (here: a header version that no MuJoCo has) they are off, and the Python loops run."""
    monkeypatch.setattr(K, "MUJOCO_HEADER_VERSION", 1, raising=False)
    kernel_choice.contact_force_function.cache_clear()
    try:
        assert kernel_choice.contact_force_function() is None
    finally:
        monkeypatch.undo()
        kernel_choice.contact_force_function.cache_clear()


_MUJOCO_ERROR = textwrap.dedent("""
    import ctypes, json
    import mujoco, numpy as np
    from olive_bench.sim.kernels import kernels, mujoco_functions, mujoco_library
    library = mujoco_library()
    callback = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(
        kernels._error_callback(ctypes.cast(library.mju_error, ctypes.c_void_p).value))
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody>"
        "<sensor><framepos objtype='body' objname='world'/></sensor></mujoco>")
    data = mujoco.MjData(model)
    buf = np.zeros((10, model.nsensordata))
    mujoco.set_mjcb_control(callback)
    try:
        kernels.physics_period(mujoco_functions(), model._address, data._address, data.sensordata, buf,
                               *[0.0] * 6, [], b"")
        raised = None
    except RuntimeError as exc:
        raised = str(exc)
    mujoco.set_mjcb_control(None)
    fresh = mujoco.MjData(model)
    calls = kernels.physics_period(mujoco_functions(), model._address, fresh._address, fresh.sensordata, buf,
                                   *[0.0] * 6, [], b"")
    print(json.dumps({"raised": raised, "time_after": fresh.time, "z": buf[-1].tolist(), "calls": calls}))
""")


@needs_kernels
def test_a_mujoco_error_in_the_physics_loop_is_raised_not_fatal() -> None:
    """MuJoCo ends the process on an error that no handler catches; ``kernels.physics_period`` traps it for
    the loop, as the Python bindings do for each call, and raises it (a child process: the test sets
    MuJoCo's global control callback to one that calls ``mju_error``)."""
    done = subprocess.run([sys.executable, "-c", _MUJOCO_ERROR], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["raised"] == "MuJoCo error in mj_step: an error raised by a test callback"
    # the trap is gone afterwards and the loop runs: ten 2 ms steps of a falling sphere
    assert got["time_after"] == pytest.approx(10 * 0.002)
    assert len(got["z"]) == 3
    assert got["calls"] == -1.0  # no trunk balance is registered for this MjData
