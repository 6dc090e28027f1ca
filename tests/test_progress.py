"""Forward progress: the window speeds, the stall flag of the environment, and the session's stall count."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import olive_bench  # noqa: F401  (registers the environments)
from olive_bench.harness import session
from olive_bench.sim.progress import MIN_WINDOW_SPEED_MPS, STALL_WINDOW_S, StallMonitor, window_speeds
from olive_bench.sim.simulator import CONTROL_PERIOD_S


def test_window_speeds_reads_complete_non_overlapping_windows() -> None:
    dt = 0.01
    v = np.r_[np.full(1000, 1.2), np.full(1000, 0.1), np.full(500, 2.0)]  # m/s per sample interval
    x = np.r_[5.0, 5.0 + np.cumsum(v * dt)]  # 2501 samples, 25 s
    speeds = window_speeds(x, dt, 10.0)
    assert speeds.shape == (2,)  # the last 5 s are no complete window
    np.testing.assert_allclose(speeds, [1.2, 0.1], rtol=1e-12)
    assert window_speeds(x[:2001], dt, 10.0).shape == (2,)
    assert window_speeds(x[:2000], dt, 10.0).shape == (1,)  # window 2 needs the sample that ends it
    assert window_speeds(x[:1000], dt, 10.0).shape == (0,)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"dt": 0.0}, "dt must be positive"),
    ({"window_s": 0.001}, "window_s must be finite and at least dt"),
    ({"com_x": np.zeros((3, 2))}, "one-dimensional"),
    ({"com_x": np.array([0.0, 1.0, np.nan, 2.0])}, "first bad sample at index 2"),
])
def test_window_speeds_rejects_bad_input(kwargs: dict, message: str) -> None:
    args = {"com_x": np.zeros(10), "dt": 0.01, "window_s": 0.05} | kwargs
    with pytest.raises(ValueError, match=message):
        window_speeds(**args)


def test_the_monitor_flags_a_slow_window_and_clears_when_walking_resumes() -> None:
    dt, window = 0.01, 1.0
    mon = StallMonitor(dt, window, min_speed_mps=0.2)
    mon.reset(0.0)
    x, flags = 0.0, []
    for speed in [1.0] * 150 + [0.1] * 150 + [1.0] * 150:
        x += speed * dt
        flags.append(mon.update(x))
    flags = np.array(flags)
    assert not flags[:150].any()  # walking
    assert not flags[150:238].any() and flags[238:300].all()  # stalled from the 89th slow step: 0.199 m in 1 s
    assert not flags[-50:].any()  # walking again


def test_the_monitor_needs_a_full_window_before_it_flags() -> None:
    mon = StallMonitor(0.01, 0.5)
    mon.reset(0.0)
    assert not any(mon.update(0.0) for _ in range(49))
    assert mon.update(0.0)  # 50 steps = 0.5 s without moving


def test_the_env_flags_a_stall_in_info_without_ending_the_episode() -> None:
    env = gym.make("olive_bench/HipExo-Flat-v0")
    obs, info = env.reset(seed=0)
    assert info["stalled"] is False
    # A threshold far above walking speed (5 m/s over 0.5 s) makes ordinary walking a "stall": the flag
    # must follow the CoM, rise once a full window has passed and leave terminated alone.
    env.unwrapped._stall = StallMonitor(CONTROL_PERIOD_S, 0.5, min_speed_mps=5.0)
    env.reset(seed=0)
    flags, ended = [], False
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        flags.append(info["stalled"])
        ended = ended or terminated or truncated
    assert flags[:49] == [False] * 49 and all(flags[49:]) and not ended
    env.unwrapped._stall = StallMonitor(CONTROL_PERIOD_S, 0.5, min_speed_mps=MIN_WINDOW_SPEED_MPS)
    env.reset(seed=0)
    assert not any(env.step(np.zeros(2, dtype=np.float32))[4]["stalled"] for _ in range(60))
    env.close()


def test_a_session_record_counts_its_stalled_windows() -> None:
    hz = session.CONTROL_HZ
    n = int(2.5 * STALL_WINDOW_S * hz)  # walk, stall, then half a window of walking
    speed = np.where((np.arange(n) >= STALL_WINDOW_S * hz) & (np.arange(n) < 2 * STALL_WINDOW_S * hz), 0.05, 1.2)
    rec = session._Recorder()
    x = 0.0
    for i in range(n):
        row = rec.row()
        x += speed[i] / hz
        rec.buf["com"][row] = (x, 0.95, 0.0)
        rec.buf["com_velocity"][row] = (speed[i], 0.0, 0.0)
        rec.buf["metabolic"][row] = 3.0
        rec.buf["heel_strike"][row] = (i % 110 == 55, i % 110 == 0)
        rec.buf["walking_steps"][row] = 2 * (i // 110)
        rec.buf["mos"][row] = np.nan
    record = session.summarise(rec, height_m=1.75)
    assert record["stalled_windows"] == 1
    # the slow window starts one step late (windows are read from the first recorded step)
    assert record["slowest_window_speed_mps"] == pytest.approx(0.05 + (1.2 - 0.05) / (STALL_WINDOW_S * hz), rel=1e-9)
    assert MIN_WINDOW_SPEED_MPS > record["slowest_window_speed_mps"]
