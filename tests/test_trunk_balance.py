"""The trunk balance runs at every physics step: compiled callback and Python reference agree to the bit, the
callback leaves other models alone, a replaced callback is an error, and the hip torque no longer chatters."""

from __future__ import annotations

import copy
import gc
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from olive_bench.sim.kernels import kernels
from olive_bench.sim.simulator import SUBSTEPS, ExoSimulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from torque_spikes import chatter

needs_kernels = pytest.mark.skipif(kernels is None, reason="olive_bench.sim._kernels is not built here")

_TWO_LINKS = """<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size="0.1" mass="1"/>
<body pos="0 0 -0.3"><joint name="b" type="hinge"/><geom size="0.1" mass="1"/></body></body></worldbody>
<actuator><motor joint="a"/><motor joint="b"/></actuator></mujoco>"""


def _rollout(sim: ExoSimulator, periods: int) -> np.ndarray:
    rows = []
    for i in range(periods):
        out = sim.step(np.array([0.4 * np.sin(0.1 * i), -0.3 * np.cos(0.07 * i)]))
        rows.append(np.concatenate([sim.data.qpos, out.human_joint_torque.ravel(), [out.metabolic_rate]]))
    return np.array(rows)


def _reference_simulator(user: str, terrain: str) -> ExoSimulator:
    sim = ExoSimulator(user, terrain)
    sim._balance.detach()
    sim._balance.compiled = False  # the Python loop before each physics step instead of the callback
    return sim


@needs_kernels
def test_the_compiled_callback_and_the_python_reference_give_the_same_bits() -> None:
    fast, slow = ExoSimulator("P1", "flat"), _reference_simulator("P1", "flat")
    assert fast._balance.compiled and not slow._balance.compiled
    fast.reset(np.random.default_rng(5))
    slow.reset(np.random.default_rng(5))
    a, b = _rollout(fast, 250), _rollout(slow, 250)
    assert np.array_equal(a, b)


@needs_kernels
def test_the_callback_leaves_another_models_data_alone() -> None:
    sim = ExoSimulator("P2", "flat")
    sim.reset(np.random.default_rng(0))
    other_model = mujoco.MjModel.from_xml_string(_TWO_LINKS)

    def swing(with_callback: bool) -> np.ndarray:
        d = mujoco.MjData(other_model)
        d.qpos[:] = (0.3, -0.2)
        d.ctrl[:] = (0.05, -0.02)
        installed = mujoco.get_mjcb_control()
        if not with_callback:
            mujoco.set_mjcb_control(None)
        try:
            mujoco.mj_step(other_model, d, nstep=200)
        finally:
            mujoco.set_mjcb_control(installed)
        assert list(d.ctrl) == [0.05, -0.02]
        return d.qpos.copy()

    assert np.array_equal(swing(True), swing(False))
    sim.step(np.zeros(2))  # and the simulator's own balance still runs (check_calls would raise)


@needs_kernels
def test_a_replaced_callback_stops_the_step_with_an_error_that_says_why() -> None:
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    installed = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        with pytest.raises(RuntimeError, match=f"ran 0 times in a control period of {SUBSTEPS} physics steps"):
            sim.step(np.zeros(2))
    finally:
        mujoco.set_mjcb_control(installed)


@needs_kernels
def test_a_foreign_callback_is_not_overwritten() -> None:
    installed = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(lambda m, d: None)
    try:
        with pytest.raises(RuntimeError, match=r"mjcb_control callback is already set.*OLIVE_BENCH_KERNELS=numpy"):
            ExoSimulator("P1", "flat")
    finally:
        mujoco.set_mjcb_control(installed)


@needs_kernels
def test_a_copy_balances_its_own_data_and_a_dropped_simulator_is_forgotten() -> None:
    sim = ExoSimulator("P3", "flat")
    sim.reset(np.random.default_rng(2))
    _rollout(sim, 30)
    twin = copy.deepcopy(sim)
    assert twin.data._address != sim.data._address
    assert np.array_equal(_rollout(sim, 60), _rollout(twin, 60))
    address = twin.data._address
    del twin
    gc.collect()
    assert kernels.balance_unregister(address) is False  # the registry let go of the dropped copy's MjData


@needs_kernels
def test_registration_checks_its_arguments() -> None:
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    d = sim.data
    with pytest.raises(ValueError, match="params must be a contiguous float64 vector of 9 values"):
        kernels.balance_register(d, d._address, d.qpos, d.qvel, d.ctrl, np.zeros(18)[::2], 2, 2, 3, 9)
    with pytest.raises(ValueError, match="ctrl must be a contiguous float64 vector of at least"):
        kernels.balance_register(d, d._address, d.qpos, d.qvel, d.ctrl, np.zeros(9), 2, 2, 3, d.ctrl.size)
    with pytest.raises(ValueError, match="index 1 must be >= 0"):
        kernels.balance_register(d, d._address, d.qpos, d.qvel, d.ctrl, np.zeros(9), 2, -1, 3, 9)
    sim.step(np.zeros(2))  # the failed calls left the simulator's own registration in place


def test_the_hip_torque_follows_the_pelvis_within_a_period_and_does_not_chatter() -> None:
    """P1 on flat ground, zero torque: before the balance ran at every physics step, its held rate term made
    the hip torque alternate from period to period (mean |second difference| 0.60 Nm/kg at 0.49 Nm/kg RMS,
    ``benchmarks/records/torque_spikes_141622f.json``); with it, 0.32 at 0.40 over 60 s."""
    sim = ExoSimulator("P1", "flat")
    sim.reset(np.random.default_rng(0))
    hip, varies = [], 0
    for i in range(800):
        out = sim.step(np.zeros(2))
        if i >= 200:
            hip.append(out.human_hip_torque.copy())
            ff_hips = sim._buf[:, sim._col.ff][:, [0, 3]]
            varies += int(np.ptp(ff_hips, axis=0).max() > 0.0)
    hip = np.array(hip) / sim.user.mass_kg
    rms = float(np.sqrt(np.mean(hip**2)))
    assert varies > 300  # the balance torque changes within most control periods
    assert chatter(hip, np.zeros(len(hip), dtype=bool)) < 0.45
    assert rms < 0.6
