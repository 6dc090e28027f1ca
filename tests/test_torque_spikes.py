"""benchmarks/torque_spikes.py: the hip torque's chatter figure."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from torque_spikes import chatter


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
