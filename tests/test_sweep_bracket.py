"""benchmarks/sweep_bracket.py: section 4's sweep with extra profiles, merged with a recorded file."""

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sweep_bracket
import validate_sim

USERS = validate_sim.SWEEP_USERS


def result(net: float) -> dict:
    return {"ok": True, "net_metabolic_w_per_kg": net}


def recorded_sweep() -> dict:
    """A recorded grid of two profiles: A suits the first three users, B the last three (by 3 pp)."""
    runs = {}
    for i, user in enumerate(USERS):
        runs[f"sweep/flat/{user}/zero"] = result(2.0)
        runs[f"sweep/flat/{user}/dither"] = result(2.0)
        runs[f"sweep/flat/{user}/A"] = result(1.8 if i < 3 else 1.86)  # 10 % or 7 %
        runs[f"sweep/flat/{user}/B"] = result(1.86 if i < 3 else 1.8)
    return runs


def new_runs(extra: list, zero: float = 2.0) -> dict:
    """New runs: the zero run again, and every extra profile at 9 % for every user (a compromise)."""
    runs = {f"sweep/flat/{u}/zero": result(zero) for u in USERS}
    runs.update({f"sweep/flat/{u}/{p['name']}": result(1.82) for u in USERS for p in extra})
    return runs


def test_extra_profiles_are_new_valid_timing_profiles() -> None:
    extra = sweep_bracket.extra_grid()
    recorded_names = {p["name"] for p in validate_sim.sweep_grid("limit")}
    assert len({p["name"] for p in extra}) == len(extra) == len(sweep_bracket.EXTRA_PROFILES)
    assert not recorded_names & {p["name"] for p in extra}
    for p in extra:
        assert 0.0 < p["onset"] < p["peak"] < p["end"] < 1.0
        # section 4's controller runs it: 0.75 of the limit at the peak, nothing before the onset
        ctrl = validate_sim.make_controller({"kind": "timing", **p}, 60.0, 15.0)
        command = ctrl(SimpleNamespace(gait_phase=np.array([p["peak"], p["onset"] - 0.01])))
        assert command == pytest.approx([0.75, 0.0])


def test_merge_adds_the_extra_profiles_and_a_compromise_shrinks_the_shortfall() -> None:
    extra = sweep_bracket.extra_grid()[:1]
    rec, union = sweep_bracket.merge(Path("x.json"), recorded_sweep(), new_runs(extra), extra)
    assert set(rec) == {"A", "B"}  # the zero and dither runs are not profiles
    assert rec["A"]["P1"] == pytest.approx(10.0) and rec["A"]["P6"] == pytest.approx(7.0)
    name, _, shortfall = validate_sim.closest_to_universal(rec, USERS)
    assert shortfall[name] == pytest.approx(3.0)
    name, _, shortfall = validate_sim.closest_to_universal(union, USERS)
    assert name == extra[0]["name"] and shortfall[name] == pytest.approx(1.0)
    assert "largest shortfall 1.00 pp (not above" in sweep_bracket.describe("union", union)


def test_merge_refuses_a_file_from_another_simulator() -> None:
    extra = sweep_bracket.extra_grid()[:1]
    with pytest.raises(SystemExit, match=r"sweep/flat/P1/zero does not reproduce \(recorded 2.0, now 2.0000001\)"):
        sweep_bracket.merge(Path("x.json"), recorded_sweep(), new_runs(extra, zero=2.0000001), extra)


def test_cli_merges_each_seed_and_pools(tmp_path, monkeypatch, capsys) -> None:
    files = []
    for seed in (0, 1):
        path = tmp_path / f"s{seed}.json"
        path.write_text(json.dumps({"arguments": {"seed": seed}, "tasks": recorded_sweep(),
                                    "figures": {"4_personalisation": {"torque_unit": "limit"}}}))
        files.append(str(path))
    ran = []

    def fake_run_all(tasks, workers, seed, checkpoint, reused):  # the simulations, replaced
        ran.append((seed, len(tasks)))
        return {t["key"]: result(2.0 if t["profile"] == "zero" else 1.82) for t in tasks}

    monkeypatch.setattr(sweep_bracket, "run_all", fake_run_all)
    assert sweep_bracket.main([*files, "--checkpoint", str(tmp_path / "ck.jsonl")]) == 0
    n = len(USERS) * (1 + len(sweep_bracket.EXTRA_PROFILES))
    assert ran == [(0, n), (1, n)]
    out = capsys.readouterr().out
    assert "recorded grid: most universal A, largest shortfall 3.00 pp (above the 2 pp of section 4)" in out
    assert out.count("zero runs reproduce the file's to the bit") == 2
    assert "pooled over seeds 0, 1 (mean table):" in out
    assert "union grid   : most universal B1 +0.75 40-60-90, largest shortfall 1.00 pp" in out


def test_cli_refuses_two_files_of_one_seed(tmp_path, capsys) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"arguments": {"seed": 3}, "tasks": {},
                                "figures": {"4_personalisation": {"torque_unit": "limit"}}}))
    with pytest.raises(SystemExit):
        sweep_bracket.main([str(path), str(path)])
    assert "different --seed values; got seeds [3, 3]" in capsys.readouterr().err
