"""benchmarks/trait_spread.py: section 4's sweep on users whose gait traits are spread about P1's."""

import argparse
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import trait_spread as ts

from olive_bench.specs import load_user


def test_spreads_and_traits_parse_and_bad_ones_say_what_is_valid() -> None:
    assert ts.parse_spreads("2") == [2.0] and ts.parse_spreads("1.5, 3") == [1.5, 3.0]
    for bad, msg in (("0", "positive and finite"), ("-1", "positive and finite"), ("inf", "positive and finite"),
                     ("two", "'two' is not a number"), (",", "no spread factors")):
        with pytest.raises(argparse.ArgumentTypeError, match=msg):
            ts.parse_spreads(bad)
    assert ts.parse_traits("cadence_spm") == ("cadence_spm",)
    with pytest.raises(argparse.ArgumentTypeError, match="valid: stance_fraction, cadence_spm, swing_timing"):
        ts.parse_traits("cadence_spm,speed_mps")


def test_a_spread_scales_each_users_difference_from_the_reference_user() -> None:
    ref = load_user(ts.REFERENCE_USER).gait
    assert all(not g for g in ts.spread_gaits(1.0, ts.DEFAULT_TRAITS).values())  # s = 1: the suite as specified
    gaits = ts.spread_gaits(2.0, ts.DEFAULT_TRAITS)
    assert gaits[ts.REFERENCE_USER] == {}
    for user, changed in gaits.items():
        own = load_user(user).gait
        for trait in ts.DEFAULT_TRAITS:
            want = getattr(ref, trait) + 2.0 * (getattr(own, trait) - getattr(ref, trait))
            assert changed.get(trait, getattr(own, trait)) == pytest.approx(want, abs=1e-9)
        assert set(changed) <= set(ts.DEFAULT_TRAITS)
    assert gaits["P2"] == {"stance_fraction": 0.62, "cadence_spm": 100.0}  # P2: 0.61 and 108 against P1's 0.60, 116


def test_plan_shares_the_reference_users_runs_across_spreads_with_section4_seeds() -> None:
    grid = [{"name": "a", "onset": 0.1, "peak": 0.2, "end": 0.3, "peak_fraction": 0.5}]
    tasks = ts.plan(3, [1.5, 2.0], ts.DEFAULT_TRAITS, grid)
    keys = [t["key"] for t in tasks]
    assert keys[:2] == ["seed3/sweep/flat/P1/zero", "seed3/sweep/flat/P1/a"]
    assert len(tasks) == 2 + 2 * 5 * 2 and len(set(keys)) == len(keys)
    p2 = [t for t in tasks if t["key"].startswith("spread2/seed3/sweep/flat/P2/")]
    assert [t["gait"] for t in p2] == [{"stance_fraction": 0.62, "cadence_spm": 100.0}] * 2
    assert "gait" not in tasks[0]
    seeds = {t["user"]: t["seed"] for t in tasks}
    assert len(set(seeds.values())) == 6  # one seed per user, the same in every spread
    assert all(t["seed"] == seeds[t["user"]] for t in tasks)
    done = {k: {"ok": True} for k in keys}
    assert set(ts.spread_results(done, 3, 2.0)) == {f"sweep/flat/{u}/{p}" for u in
                                                     ("P1", "P2", "P3", "P4", "P5", "P6") for p in ("zero", "a")}


def test_a_reference_run_that_does_not_reproduce_stops_the_script() -> None:
    rec = {"sweep/flat/P1/zero": {"ok": True, "net_metabolic_w_per_kg": 2.2755016418768363}}
    ts.check_reference(Path("f.json"), rec, dict(rec))
    with pytest.raises(SystemExit, match="does not reproduce"):
        ts.check_reference(Path("f.json"), rec, {"sweep/flat/P1/zero": {"ok": True, "net_metabolic_w_per_kg": 2.28}})
    with pytest.raises(SystemExit, match="does not reproduce"):
        ts.check_reference(Path("f.json"), rec, {"sweep/flat/P1/zero": {"ok": False}})


def test_user_lines_flag_a_user_who_walks_another_gait() -> None:
    gaits = {u: ({"cadence_spm": 100.0} if u == "P2" else {}) for u in ("P1", "P2", "P3", "P4", "P5", "P6")}
    rec = {f"sweep/flat/{u}/zero": {"ok": True, "net_metabolic_w_per_kg": 2.0} for u in gaits}
    new = {**rec, "sweep/flat/P2/zero": {"ok": True, "net_metabolic_w_per_kg": 2.8, "falls": 1}}
    lines = ts.user_lines(gaits, rec, new)
    assert lines[1].startswith("P2: cadence_spm 100;") and "x1.40" in lines[1] and lines[1].endswith("another gait")
    assert "falls 1" in lines[1] and lines[0].startswith("P1: as specified;") and "another gait" not in lines[0]
    assert math.isnan(ts.zero_rate({}, "P3"))
