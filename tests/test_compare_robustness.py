"""benchmarks/compare_robustness.py: section 2 of two validate_sim.py figures files, cell by cell."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import compare_robustness


def cell(slowest: float, falls: int = 0, stalled: int = 0) -> dict:
    return {"falls": falls, "nans": 0, "warnings": 0, "stalled_windows": stalled,
            "slowest_window_mps": slowest}


def write(path: Path, table: dict) -> Path:
    figures = {"2_robustness": {"table": table}}
    path.write_text(json.dumps({"arguments": {"sections": "('2',)"}, "figures": figures}))
    return path


OLD = {"P1": {"flat": {"zero": cell(1.20), "adversarial": cell(0.50)}, "stairs": {"zero": cell(0.40)}},
       "P2": {"flat": {"zero": cell(1.10)}}}
NEW = {"P1": {"flat": {"zero": cell(1.22), "adversarial": cell(1.30)},
              "stairs": {"zero": cell(0.30, stalled=1)}},
       "P3": {"flat": {"zero": cell(0.90, falls=2)}}}


def test_cells_summaries_and_condition_means(tmp_path: Path) -> None:
    old = compare_robustness.load_cells(write(tmp_path / "old.json", OLD))
    new = compare_robustness.load_cells(write(tmp_path / "new.json", NEW))
    assert set(old) == {("P1", "flat", "zero"), ("P1", "flat", "adversarial"), ("P1", "stairs", "zero"),
                        ("P2", "flat", "zero")}
    keys = sorted(set(old) & set(new))  # P2 and P3 are each in one file only
    assert len(keys) == 3
    failures, stalls, slowest, speed = compare_robustness.summary({k: new[k] for k in keys})
    assert (failures, stalls, slowest, speed) == (0, 1, ("P1", "stairs", "zero"), 0.30)
    assert compare_robustness.summary(new)[0] == 2  # over all of NEW's cells: P3's two falls
    assert compare_robustness.condition_means(old, keys) == pytest.approx({"zero": 0.80, "adversarial": 0.50})
    assert compare_robustness.condition_means(new, keys) == pytest.approx({"zero": 0.76, "adversarial": 1.30})


def test_moved_cells_are_listed_largest_loss_first(tmp_path: Path) -> None:
    old = compare_robustness.load_cells(write(tmp_path / "old.json", OLD))
    new = compare_robustness.load_cells(write(tmp_path / "new.json", NEW))
    keys = sorted(set(old) & set(new))
    changes = compare_robustness.moved(old, new, keys, 0.05)
    assert [c for c, _, _ in changes] == [("P1", "stairs", "zero"), ("P1", "flat", "adversarial")]
    assert changes[0][1:] == (0.40, 0.30)
    assert len(compare_robustness.moved(old, new, keys, 0.0)) == 3  # the 0.02 m/s change too


def test_the_report_and_its_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    old, new = write(tmp_path / "old.json", OLD), write(tmp_path / "new.json", NEW)
    compare_robustness.main([str(old), str(new)])
    out = capsys.readouterr().out
    assert "robustness cells: 3 in both files (1 only in old.json, 1 only in new.json)" in out
    assert ("new.json: falls + NaN + warnings 0, stalled 30 s windows 1, slowest window 0.30 m/s "
            "(P1/stairs/zero)") in out
    assert "zero 0.800 -> 0.760, adversarial 0.500 -> 1.300" in out
    assert "P1/stairs/zero" in out.split("moved by more than 0.05 m/s: 2")[1]
    sweep_only = tmp_path / "sweep.json"
    sweep_only.write_text(json.dumps({"figures": {"4_personalisation": {}}}))
    with pytest.raises(SystemExit, match="sweep.json: not a validate_sim.py --json file with section 2"):
        compare_robustness.main([str(old), str(sweep_only)])
    with pytest.raises(SystemExit, match="missing.json: not a validate_sim.py --json file"):
        compare_robustness.main([str(old), str(tmp_path / "missing.json")])
    with pytest.raises(SystemExit):
        compare_robustness.main([str(old), str(new), "--threshold", "-1"])
    assert "--threshold must be >= 0 m/s; got -1.0" in capsys.readouterr().err
