"""benchmarks/landing_shift.py: it finds every re-anchored footfall and nothing else, and its argument errors."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import landing_shift

from olive_bench.sim import human


@dataclasses.dataclass
class _Foot:
    x: float


def test_a_lap_moves_no_footfall_and_new_footfalls_are_not_shifts():
    kept, moved, dropped = _Foot(1.0), _Foot(2.0), _Foot(3.0)
    before = [(kept, kept.x), (moved, moved.x), (dropped, dropped.x)]
    lap = 9.5
    kept.x -= lap  # the walker was moved back one lap
    moved.x += 0.04 - lap  # and this footfall re-anchored 4 cm on
    now = [kept, moved, _Foot(4.0 - lap)]  # ``dropped`` was re-planned as a new footfall
    assert landing_shift.moved_footfalls(before, now, lap) == [pytest.approx(0.04)]
    assert landing_shift.moved_footfalls(before, now, 0.0) == [pytest.approx(-lap), pytest.approx(0.04 - lap)]


def test_the_shifts_found_are_the_planners_own_re_anchorings():
    """Over a real walk (P6, 16 s), the shifts read from outside the planner are the ones the planner
    made (``GaitPlanner.reanchor_observer``) after the settling time, one for one and in order."""
    made: list[float] = []

    def recording(planned: human.Footfall, now: human.Footfall, landed_dx: float) -> None:
        if now.x != planned.x:
            made.append(now.x - planned.x)

    w = landing_shift.walk("P6", "flat", None, seconds=16.0, settle=4.0, seed=0, reanchor_observer=recording)
    assert w.falls == 0 and 18 <= w.footfalls <= 30  # about 114 steps a minute, for 12 s
    assert 5 <= len(w.shifts_m) <= w.footfalls  # many footfalls move by a centimetre or more; none twice
    assert len(made) > len(w.shifts_m)  # some re-anchored in the first 4 s, which are left out
    assert w.shifts_m == pytest.approx(made[-len(w.shifts_m):], abs=1e-12)
    steps = np.array(w.shifts_m + [0.0] * (w.footfalls - len(w.shifts_m)))
    assert w.shift_mean_m == pytest.approx(steps.mean()) and w.shift_sd_m == pytest.approx(steps.std())


def test_bad_arguments_name_the_valid_choices(capsys):
    with pytest.raises(SystemExit, match="unknown user 'Nobody'; valid choices: .*P1"):
        landing_shift.main(["--users", "P1,Nobody"])
    with pytest.raises(SystemExit, match=r"--swing-timing 0.5 is outside \[-0.1, 0.1\]"):
        landing_shift.main(["--users", "P1", "--swing-timing", "0,0.5"])
    with pytest.raises(SystemExit, match="comma-separated numbers, got 'early'"):
        landing_shift.main(["--users", "P1", "--swing-timing", "early"])
    with pytest.raises(SystemExit):
        landing_shift.main(["--seconds", "5"])
    assert "--seconds more than --settle + 10" in capsys.readouterr().err


@pytest.mark.parametrize("user", ["P1", "P2", "P3", "P4", "P5", "P6"])
def test_every_paper_user_lands_on_plan_and_walks_at_its_own_speed(user):
    """Flat ground, zero torque, 20 s after 5 s. Until ad6aa01 the feet of the users with a late swing
    (P2, P6) landed about 5 cm past their footholds and those with an early one (P3, P5) 3.5-4.6 cm short,
    and the walk drifted with them, 8-11 % faster or 7-9 % slower than the user's preferred speed. The
    later heel rise of 2026-12-24 (``HEEL_RISE_LEAD``) lands P4 2.6 cm past (40 s after 10 s), which the
    pace regulator no longer lets move the speed (``test_pace.py``); the bound on the shift is 3.5 cm."""
    w = landing_shift.walk(user, "flat", None, seconds=25.0, settle=5.0, seed=0)
    assert w.falls == 0
    assert abs(w.shift_mean_m) < 0.035
    assert 0.98 < w.speed_ratio < 1.02
    assert w.window_high - w.window_low < 0.05 * w.net_w_per_kg  # one gait, not two in spells
