"""benchmarks/trait_sensitivity.py: section 4's sweep on variants of one user's gait traits."""

import argparse
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import trait_sensitivity as ts
import validate_sim

from olive_bench.specs import load_user


def test_variants_parse_and_bad_ones_name_the_valid_traits() -> None:
    assert ts.parse_variants("swing_timing=-0.06, cadence_spm=128") == [("swing_timing", -0.06), ("cadence_spm", 128.0)]
    with pytest.raises(argparse.ArgumentTypeError, match="trait one of swing_timing, stance_fraction, cadence_spm"):
        ts.parse_variants("speed=1.3")
    with pytest.raises(argparse.ArgumentTypeError, match="'fast' is not a number"):
        ts.parse_variants("swing_timing=fast")


def test_a_variant_changes_one_trait_only() -> None:
    base = load_user("P1")
    v = validate_sim.user_with_gait("P1", {"stance_fraction": 0.63})
    assert v.gait.stance_fraction == 0.63 and base.gait.stance_fraction != 0.63
    assert v.gait.cadence_spm == base.gait.cadence_spm and v.mass_kg == base.mass_kg and v.name == "P1"
    assert validate_sim.user_with_gait("P1", None) == "P1"  # the suite user itself


def test_plan_runs_every_profile_and_the_zero_run_once_per_variant_from_one_seed() -> None:
    grid = [{"name": "a", "onset": 0.1, "peak": 0.2, "end": 0.3, "peak_fraction": 0.5}]
    tasks = ts.plan("P1", [None, ("swing_timing", 0.06)], grid)
    assert [t["key"] for t in tasks] == ["as specified/sweep/flat/P1/zero", "as specified/sweep/flat/P1/a",
                                         "swing_timing=0.06/sweep/flat/P1/zero", "swing_timing=0.06/sweep/flat/P1/a"]
    assert len({t["seed"] for t in tasks}) == 1 and {t["kind"] for t in tasks} == {"controlled"}
    assert [t.get("gait") for t in tasks] == [None, None, {"swing_timing": 0.06}, {"swing_timing": 0.06}]
    done = {t["key"]: {"ok": True} for t in tasks}
    assert set(ts.variant_results(done, "swing_timing=0.06")) == {"sweep/flat/P1/zero", "sweep/flat/P1/a"}


def test_summary_reports_what_the_base_best_and_the_universal_profile_lose() -> None:
    tables = {ts.BASE: {"early": 5.0, ts.UNIVERSAL: 4.5, "late": 2.0},
              "swing_timing=0.06": {"early": 1.0, ts.UNIVERSAL: 2.0, "late": 4.0},
              "cadence_spm=128": {"early": math.nan, ts.UNIVERSAL: 2.0, "late": 4.0}}
    lines = ts.summary_lines(tables, {ts.BASE: 2.3, "swing_timing=0.06": 5.6})
    row = next(line for line in lines if line.startswith("swing_timing=0.06"))
    assert row.split()[1:3] == ["5.600", "late"] and [float(x) for x in row.split()[-3:]] == [4.0, 3.0, 2.0]
    assert any(line.startswith("cadence_spm=128") and "a run failed" in line for line in lines)
    assert lines[-1] == "base best: early"
