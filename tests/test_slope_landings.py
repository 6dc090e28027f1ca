"""Up and down the 8 deg slope the feet land and stay down; ``torque_spikes.py``'s per-terrain re-lift counts."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import torque_spikes


def test_relifts_by_label_split_the_totals_by_the_landing_steps_label():
    loaded = np.zeros((12, 2), dtype=bool)
    loaded[3:9, 0] = True  # left foot: lands at step 3 and stays down
    loaded[5, 1] = loaded[7:12, 1] = True  # right foot: lands at step 5, lifts at 6 (a re-lift), lands at 7
    labels = ["flat"] * 6 + ["slope_up"] * 6
    split = torque_spikes.relifts_by_label(loaded, labels, 0, 1, 2)
    assert split == {"flat": {"landings": 2, "relifted": 1}, "slope_up": {"landings": 1, "relifted": 0}}
    total = torque_spikes.landings_and_relifts(loaded, 0, 1, 2)
    assert total == (sum(v["landings"] for v in split.values()), sum(v["relifted"] for v in split.values()))


@pytest.mark.parametrize("user", ["P1", "P2", "P4", "HeavyTall"])
def test_slope_landings_do_not_lift_off_again(user):
    """Until 34e6d5f the planner waited for a descending foot's load before re-anchoring its footfall
    (the foot touches down 4-8 % of a cycle after its planned strike), and most descent landings lifted
    off again within 0.1 s: 36 of P1's 40 in a minute, 40 of P4's 40. Going up, until the swing foot came
    down onto the incline from above (``human.SLOPE_UP_DESCENT_MPS``), it hit the slope early and
    bounced: in these 40 s 26 of P1's 40 ascent landings, 39 of P2's 41, 21 of P4's 40 and 37 of
    HeavyTall's 37. Now 0-1 of 38-43 up and 0 of 19-20 down."""
    r = torque_spikes.measure(user, "slope", 40.0, 0)
    assert r["falls"] == 0
    split = r["relifted_by_terrain"]
    assert sum(v["landings"] for v in split.values()) == r["landings"]
    assert sum(v["relifted"] for v in split.values()) == r["relifted"]
    up, down = split["slope_up"], split["slope_down"]
    assert up["landings"] >= 30 and down["landings"] >= 15  # about 40 ascent and 20 descent steps in 40 s
    assert up["relifted"] <= 0.15 * up["landings"]
    assert down["relifted"] <= 0.15 * down["landings"]
