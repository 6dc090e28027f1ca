"""benchmarks/torque_spikes.py: the hip torque's chatter figure and the set-points' kinks."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from torque_spikes import chatter, follows, kink_steps


def test_a_gait_rate_torque_has_almost_no_chatter_and_an_alternating_one_has_four_times_its_swing() -> None:
    t = np.arange(3000) * 0.01  # 30 s of 10 ms periods
    smooth = 30.0 * np.sin(2 * np.pi * t)[:, None] * np.ones((1, 2))  # 30 Nm at 1 Hz, both legs
    none = np.zeros(t.size, dtype=bool)
    assert chatter(smooth, none) == pytest.approx(30.0 * (2 * np.pi * 0.01) ** 2 * 2 / np.pi, rel=1e-3)
    alternating = smooth + 5.0 * (-1.0) ** np.arange(t.size)[:, None]
    assert chatter(alternating, none) == pytest.approx(20.0, abs=0.05)


def test_second_differences_across_a_restart_are_left_out() -> None:
    torque = np.array([[0.0], [0.0], [0.0], [100.0], [100.0], [100.0]])
    restarts = np.array([False, False, False, True, False, False])
    assert chatter(torque, restarts) == 0.0  # the two that span the restart before step 3 are left out
    assert chatter(torque, np.zeros(6, dtype=bool)) == pytest.approx(50.0)  # |0-0+0|, |100-0+0|, |100-200+0|, 0
    assert np.isnan(chatter(torque[:3], np.array([False, False, True])))


def test_a_fast_smooth_reference_has_no_kink_and_a_jump_has_two() -> None:
    t = np.arange(200) * 0.01
    fast = np.zeros((200, 2, 3))
    fast[:, 0, 1] = np.radians(60.0) * np.sin(2 * np.pi * t)  # knee: 60 deg at 1 Hz, up to 3.8 deg per step
    none = np.zeros(200, dtype=bool)
    assert not kink_steps(fast, 4.0, none).any()
    jumped = fast.copy()
    jumped[100:, 1, 0] += np.radians(7.0)  # the right hip's reference jumps by 7 deg at step 100
    assert np.flatnonzero(kink_steps(jumped, 4.0, none)).tolist() == [100, 101]
    ankle_only = fast.copy()
    ankle_only[100:, 0, 2] += np.radians(7.0)  # the ankle is not looked at
    assert not kink_steps(ankle_only, 4.0, none).any()
    restart = none.copy()
    restart[100] = True  # a reset at step 100: its jump is no kink
    assert not kink_steps(jumped, 4.0, restart).any()


def test_a_spike_follows_a_kink_within_the_window_only() -> None:
    kinks = np.zeros(10, dtype=bool)
    kinks[3] = True
    spikes = np.zeros(10, dtype=bool)
    spikes[[2, 3, 5, 6]] = True
    assert np.flatnonzero(follows(spikes, kinks, 2)).tolist() == [3, 5]
