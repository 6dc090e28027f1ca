"""benchmarks/validate_sim.py: the task plan (``--sections`` runs what the chosen sections need) and section 2's checks."""

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import validate_sim

from olive_bench.specs import terrain_names, user_names


UNUSED_JSON = ["--json", str(Path(tempfile.gettempdir()) / f"olive_bench_plan_test_{os.getpid()}.json")]
"""A --json target no run has written: parse_args refuses to mix sections into the figures of another run,
so the default target, benchmarks/results/validate_sim.json, would make these tests depend on what a
developer ran last."""


def plan(*argv: str) -> list[str]:
    args = validate_sim.parse_args([*argv, *UNUSED_JSON])
    return [t["key"] for t in validate_sim.plan_tasks(args, tuple(user_names()), tuple(terrain_names()))]


def test_default_plan_runs_every_section() -> None:
    keys = plan()
    assert {k.split("/")[0] for k in keys} == {"gait", "fatigue", "sweep", "robust"}
    assert len([k for k in keys if k.startswith("robust/")]) == len(user_names()) * len(terrain_names()) * 3
    assert validate_sim.task_total(validate_sim.plan_tasks(
        validate_sim.parse_args(UNUSED_JSON), tuple(user_names()), tuple(terrain_names()))) == len(keys) + 5


def test_effort_sections_skip_robustness_but_keep_their_references() -> None:
    keys = plan("--sections", "3,4,5")
    assert not [k for k in keys if k.startswith("robust/")]
    assert keys.count("gait/P1/flat") == 1  # the source of section 3's profile
    assert not [k for k in keys if k.startswith("gait/") and k != "gait/P1/flat"]
    assert "fatigue/P1/flat" in keys and "sweep/stairs/P1/zero" in keys and "sweep/flat/P6/zero" in keys


def test_stairs_section_alone_keeps_p1_flat_sweep_as_its_reference() -> None:
    keys = plan("--sections", "5")
    assert "sweep/flat/P1/zero" in keys and "sweep/stairs/P1/zero" in keys
    assert not [k for k in keys if k.startswith("sweep/flat/P2/")]


def test_unknown_section_is_refused_with_the_choices(capsys) -> None:
    with pytest.raises(SystemExit):
        validate_sim.parse_args(["--sections", "2,6"])
    err = capsys.readouterr().err
    assert "unknown section(s) 6" in err and "valid choices: 1, 2, 3, 4, 5" in err


def test_sweep_grid_torque_units() -> None:
    limit = validate_sim.sweep_grid("limit")
    per_kg = validate_sim.sweep_grid("per-kg")
    assert len(limit) == len(per_kg) == 24
    assert [p["name"][:2] for p in limit] == [p["name"][:2] for p in per_kg]
    assert all("peak_fraction" in p and "peak_nm_per_kg" not in p for p in limit)
    assert all(0.0 < abs(p["peak_fraction"]) <= 1.0 for p in limit)  # inside the device's limit
    assert {round(abs(p["peak_nm_per_kg"]), 2) for p in per_kg} == {0.06, 0.12, 0.16}
    with pytest.raises(ValueError, match="valid choices: limit, per-kg"):
        validate_sim.sweep_grid("Nm")


def test_timing_controller_peak_follows_its_unit() -> None:
    spec = {"kind": "timing", "onset": 0.45, "peak": 0.60, "end": 0.90}

    class Out:
        gait_phase = np.array([0.60, 0.10])  # left leg at the profile's peak, right leg outside it

    frac = validate_sim.make_controller({**spec, "peak_fraction": 0.75}, mass_kg=58.0, limit_nm=15.0)(Out)
    np.testing.assert_allclose(frac, [0.75, 0.0])
    per_kg = validate_sim.make_controller({**spec, "peak_nm_per_kg": 0.12}, mass_kg=58.0, limit_nm=15.0)(Out)
    np.testing.assert_allclose(per_kg, [0.12 * 58.0 / 15.0, 0.0])
    with pytest.raises(ValueError, match="exactly one of peak_fraction, peak_nm_per_kg"):
        validate_sim.make_controller(spec, mass_kg=58.0, limit_nm=15.0)


def test_sweep_tasks_carry_the_chosen_unit(capsys) -> None:
    args = validate_sim.parse_args(["--sections", "4", "--sweep-torque", "per-kg", *UNUSED_JSON])
    tasks = validate_sim.plan_tasks(args, (), ())
    specs = [t["controller"] for t in tasks if t["controller"]["kind"] == "timing"]
    assert specs and all("peak_nm_per_kg" in c for c in specs)
    with pytest.raises(SystemExit):
        validate_sim.parse_args(["--sweep-torque", "Nm"])
    assert "invalid choice: 'Nm'" in capsys.readouterr().err


def _robust_cell(slowest: float, stalled: int) -> dict:
    return {"ok": True, "falls": 0, "nans": 0, "warnings": 0, "warning_kinds": {}, "sessions": 1,
            "sim_s": 600.0, "safety": {}, "windows": 20, "slowest_window_mps": slowest,
            "stalled_windows": stalled}


def test_a_walker_that_stops_fails_robustness_without_falling():
    users, terrains = ("P1", "P5"), ("flat", "slope")
    results = {f"robust/{u}/{t}/{c}": _robust_cell(0.9, 0)
               for u in users for t in terrains for c in validate_sim.CONDITIONS}
    fig, checks = validate_sim.section_robust(results, users, terrains)
    assert [c.passed for c in checks] == [True, True]
    results["robust/P5/slope/zero"] = _robust_cell(0.08, 18)
    fig, checks = validate_sim.section_robust(results, users, terrains)
    falls, stalls = checks
    assert falls.passed is True and stalls.passed is False
    assert fig["stalled_cells"] == ["P5/slope/zero"]
    assert "18 of 240 windows in 1 cells" in stalls.value and "0.08 m/s (P5/slope/zero)" in stalls.value


def test_the_json_records_the_checkout_commit(monkeypatch) -> None:
    import re
    import subprocess

    assert re.fullmatch(r"[0-9a-f]{7,40}(-dirty)?|unknown", validate_sim.git_commit())
    assert validate_sim.versions()["commit"] == validate_sim.git_commit()

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert validate_sim.git_commit() == "unknown"
