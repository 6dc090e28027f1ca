"""benchmarks/torque_magnitude.py: timing profiles at several peak torques."""

import argparse
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sweep_bracket
import torque_magnitude as tm
import validate_sim


def test_bad_peaks_and_profiles_are_refused_with_the_valid_choices() -> None:
    assert tm.parse_peaks("0.5, 1") == [0.5, 1.0]
    with pytest.raises(argparse.ArgumentTypeError, match=r"in \(0, 1\]"):
        tm.parse_peaks("0.5,1.2")
    with pytest.raises(argparse.ArgumentTypeError, match="expected comma-separated numbers"):
        tm.parse_peaks("half")
    with pytest.raises(argparse.ArgumentTypeError, match="valid: B1, B2, B3, B4, B5, B6, B7, B8"):
        tm.parse_profiles("B2,F2")


def test_at_the_bracket_peak_the_runs_are_the_bracket_runs() -> None:
    """At 0.75 of the limit a profile is named and specified as sweep_bracket's, so the two runs are the same."""
    mine = {p["name"]: p for p in tm.grid(["B2", "B7"], [0.5, 0.75])}
    theirs = {p["name"]: p for p in sweep_bracket.extra_grid()}
    for name in ("B2 +0.75 40-55-90", "B7 +0.75 25-50-75"):
        spec = {k: v for k, v in mine[name].items() if k != "label"}
        assert spec == theirs[name]
    tasks = tm.plan(0, list(mine.values()))
    assert len(tasks) == len(validate_sim.SWEEP_USERS) * 5
    assert {t["seed"] for t in tasks if "/P3/" in t["key"]} == {validate_sim.task_seed(0, "sweep/flat/P3")}


def test_report_names_the_peak_of_each_users_largest_reduction() -> None:
    profiles = tm.grid(["B2"], [0.5, 1.0])
    table = {profiles[0]["name"]: {u: 3.0 for u in validate_sim.SWEEP_USERS},
             profiles[1]["name"]: {u: (2.0 if u == "P6" else 6.0) for u in validate_sim.SWEEP_USERS}}
    lines = tm.report(table, profiles, ["B2"], [0.5, 1.0])
    assert lines[0].startswith("40-55-90 (B2)")
    rows = {line.split()[0]: line.split() for line in lines[2:]}
    assert rows["P1"][-1] == "1.00" and rows["P6"][-1] == "0.50"
