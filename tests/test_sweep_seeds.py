"""benchmarks/sweep_seeds.py: pooling the personalisation sweeps of several seeds."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sweep_seeds


def write(path: Path, seed: int, table: dict, unit: str = "limit", slowed: list | None = None,
          cot: dict | None = None) -> Path:
    sweep = {"torque_unit": unit, "reduction_pct": table}
    if slowed is not None:
        sweep["slowed_runs"] = slowed
    if cot is not None:
        sweep["cost_of_transport_reduction_pct"] = cot
    path.write_text(json.dumps({"arguments": {"seed": seed}, "figures": {"4_personalisation": sweep}}))
    return path


# two users who want opposite profiles; "mid" is a compromise
SEED0 = {"flex": {"A": 6.0, "B": 1.0}, "ext": {"A": 1.0, "B": 6.0}, "mid": {"A": 4.0, "B": 3.0}}
SEED1 = {"flex": {"A": 5.0, "B": 2.0}, "ext": {"A": 2.0, "B": 7.0}, "mid": {"A": 3.0, "B": 4.0}}


def test_pooled_and_held_out_shortfalls() -> None:
    pooled = sweep_seeds.mean_table([SEED0, SEED1])
    assert pooled["mid"] == {"A": 3.5, "B": 3.5}
    name, best, gap = sweep_seeds.universal(pooled, ("A", "B"))
    assert (name, best["A"][0], best["B"][0]) == ("mid", "flex", "ext")
    assert gap == pytest.approx(3.0)  # B: 6.5 (ext) - 3.5 (mid)
    name, gaps = sweep_seeds.held_out_shortfall(SEED0, SEED1, ("A", "B"))
    assert name == "mid" and gaps == pytest.approx({"A": 2.0, "B": 3.0})


def test_seed_spread_is_the_sample_sd_of_each_cell() -> None:
    third = {p: {u: v + 2.0 for u, v in row.items()} for p, row in SEED0.items()}
    third["flex"]["A"] = 6.0  # this cell: 6, 5, 6 -> sd 0.577; the others x, x +/- 1, x + 2: sd 1.0 or 1.53
    sd_mean, sd_max = sweep_seeds.seed_spread([SEED0, SEED1, third])
    sds = [np.std([SEED0[p][u], SEED1[p][u], third[p][u]], ddof=1) for p in SEED0 for u in SEED0[p]]
    assert sd_mean == pytest.approx(np.mean(sds)) and sd_max == pytest.approx(max(sds))
    assert min(sds) == pytest.approx(np.std([6, 5, 6], ddof=1))


def test_cli_prints_pooled_figure(tmp_path, capsys) -> None:
    files = [str(write(tmp_path / "a.json", 0, SEED0)), str(write(tmp_path / "b.json", 1, SEED1))]
    assert sweep_seeds.main(files) == 0
    out = capsys.readouterr().out
    assert "pooled (mean of 2): closest to universal mid, largest shortfall 3.00 pp (> 2 pp)" in out


def test_cli_refuses_files_that_cannot_be_pooled(tmp_path, capsys) -> None:
    a = str(write(tmp_path / "a.json", 0, SEED0))
    with pytest.raises(SystemExit):
        sweep_seeds.main([a, str(write(tmp_path / "b.json", 0, SEED1))])
    assert "different seeds; got seeds [0, 0]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep_seeds.main([a, str(write(tmp_path / "c.json", 1, SEED1, unit="per-kg"))])
    assert "different sweep torque units" in capsys.readouterr().err
    (tmp_path / "d.json").write_text("{}")
    with pytest.raises(SystemExit, match="not a validate_sim.py --json file"):
        sweep_seeds.main([a, str(tmp_path / "d.json")])


def run_result(slowest_mps: float, ok: bool = True) -> dict:
    return {"ok": ok, "slowest_window_mps": slowest_mps, "net_metabolic_w_per_kg": 2.0, "falls": 0}


def test_a_run_much_slower_than_its_zero_run_is_flagged_as_slowed() -> None:
    """Below SLOWED_RUN_FRACTION of the zero run's slowest window: flagged; at or above, or failed: not."""
    from validate_sim import SLOWED_RUN_FRACTION, slowed_runs

    grid = [{"name": "slow"}, {"name": "edge"}, {"name": "fine"}, {"name": "failed"}]
    results = {"sweep/flat/A/zero": run_result(1.25),
               "sweep/flat/A/slow": run_result(0.40),
               "sweep/flat/A/edge": run_result(SLOWED_RUN_FRACTION * 1.25),
               "sweep/flat/A/fine": run_result(1.24),
               "sweep/flat/A/failed": run_result(0.1, ok=False)}
    slowed = slowed_runs(results, "flat", ("A", "B"), grid)  # B has no runs at all
    assert [(r["user"], r["profile"]) for r in slowed] == [("A", "slow")]
    assert slowed[0]["ratio"] == pytest.approx(0.32)


def test_speed_change_and_cost_of_transport_are_read_against_the_zero_run() -> None:
    """A run 10 % faster at the same effort per second: +10 % speed, flagged, and a cost of transport
    1/1.1 of the zero run's (9.09 % lower); a run without a recorded speed gives NaN, not a flag."""
    from validate_sim import SPEED_CHANGE_FLAG_PCT, speed_changed_runs, speed_tables

    def res(speed: float | None, met: float) -> dict:
        out = {"ok": True, "net_metabolic_w_per_kg": met}
        if speed is not None:
            out["speed_mps"] = speed
        return out

    grid = [{"name": "fast"}, {"name": "same"}, {"name": "old"}]
    results = {"sweep/flat/A/zero": res(1.0, 2.0), "sweep/flat/A/fast": res(1.1, 2.0),
               "sweep/flat/A/same": res(1.0 + SPEED_CHANGE_FLAG_PCT / 200.0, 1.5),
               "sweep/flat/A/old": res(None, 1.0)}
    change, cot = speed_tables(results, "flat", ("A",), grid)
    assert change["fast"]["A"] == pytest.approx(10.0)
    assert cot["fast"]["A"] == pytest.approx(100.0 * (1.0 - 1.0 / 1.1))
    assert cot["same"]["A"] == pytest.approx(100.0 * (1.0 - 0.75 / (1.0 + SPEED_CHANGE_FLAG_PCT / 200.0)))
    assert np.isnan(change["old"]["A"]) and np.isnan(cot["old"]["A"])
    assert [(r["profile"], r["user"]) for r in speed_changed_runs(change)] == [("fast", "A")]


def test_cli_names_the_pooled_cells_that_hold_a_slowed_run(tmp_path, capsys) -> None:
    slowed = [{"profile": "ext", "user": "B", "slowest_window_mps": 0.4, "zero_slowest_window_mps": 1.3,
               "ratio": 0.31}]
    files = [str(write(tmp_path / "a.json", 0, SEED0, slowed=[])),
             str(write(tmp_path / "b.json", 1, SEED1, slowed=slowed))]
    assert sweep_seeds.main(files) == 0
    out = capsys.readouterr().out
    assert "seed 0: closest to universal mid, largest shortfall 3.00 pp; slowed runs: none" in out
    assert "slowed runs: B ext 0.40 of 1.30 m/s (+7.0 %)" in out
    assert "pooled cells holding a slowed run (validate_sim.SLOWED_RUN_FRACTION): B ext" in out
    files[0] = str(write(tmp_path / "c.json", 0, SEED0))  # written before slowed runs were recorded
    assert sweep_seeds.main(files) == 0
    assert "pooled cells holding a slowed run: not known" in capsys.readouterr().out


def test_cli_pools_the_cost_of_transport_only_where_every_file_records_it(tmp_path, capsys) -> None:
    """Read as cost of transport, A's and B's bests swap sides with "mid" a 1 pp compromise (pooled over
    the two files): the CLI names it; with one file lacking speeds it says so."""
    cot = {"flex": {"A": 2.0, "B": 5.0}, "ext": {"A": 5.0, "B": 2.0}, "mid": {"A": 4.0, "B": 4.0}}
    files = [str(write(tmp_path / "a.json", 0, SEED0, cot=cot)), str(write(tmp_path / "b.json", 1, SEED1, cot=cot))]
    assert sweep_seeds.main(files) == 0
    out = capsys.readouterr().out
    assert ("pooled as net cost of transport (reported, not checked): closest to universal mid, largest "
            "shortfall 1.00 pp; bests A ext (+5.00 %), B flex (+5.00 %)") in out
    files[1] = str(write(tmp_path / "c.json", 1, SEED1))
    assert sweep_seeds.main(files) == 0
    assert "pooled as net cost of transport: not known" in capsys.readouterr().out


def write_with_stairs(path: Path, seed: int, flat_p1: dict, stairs_p1: dict) -> Path:
    """A file with P1's flat column (section 4, beside a second user) and its stairs table (section 5b)."""
    table = {p: {"P1": v, "P2": 1.0} for p, v in flat_p1.items()}
    path.write_text(json.dumps({"arguments": {"seed": seed}, "figures": {
        "4_personalisation": {"torque_unit": "limit", "reduction_pct": table},
        "5b_stairs": {"reduction_pct": stairs_p1}}}))
    return path


def test_stairs_gap_is_what_the_flat_best_loses_on_stairs() -> None:
    assert sweep_seeds.stairs_gap({"flex": 5.0, "ext": 2.0}, {"flex": 1.0, "ext": 4.5}) == ("flex", "ext", 3.5)
    assert sweep_seeds.stairs_gap({"flex": 5.0, "ext": 2.0}, {"flex": 4.0, "ext": 3.0}) == ("flex", "flex", 0.0)


def test_cli_pools_section_5b_beside_section_4(tmp_path, capsys) -> None:
    # seed 0: stairs prefer ext by 0.2 pp; seed 1: flex by 1.0 pp; pooled, flex wins on both terrains
    a = write_with_stairs(tmp_path / "a.json", 0, {"flex": 6.0, "ext": 2.0}, {"flex": 3.0, "ext": 3.2})
    b = write_with_stairs(tmp_path / "b.json", 1, {"flex": 5.0, "ext": 3.0}, {"flex": 4.0, "ext": 3.0})
    assert sweep_seeds.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "seed 0: P1 flat best flex, stairs best ext (+3.20 %); the flat best on stairs +3.00 % (0.20 pp behind)" in out
    assert ("5b pooled (mean of 2): P1 flat best flex (+5.50 %), stairs best flex (+3.50 %): the same; "
            "the flat best on stairs +3.50 % (0.00 pp behind)") in out
    # chosen on seed 0 (ext for stairs), scored on seed 1's stairs: ext 3.0 against flex 4.0
    assert "chosen on seed 0 (flat flex, stairs ext), scored on the others' stairs: the stairs pick -1.00 pp" in out
    c = tmp_path / "c.json"
    data = json.loads(b.read_text())
    del data["figures"]["5b_stairs"]
    c.write_text(json.dumps(data))
    assert sweep_seeds.main([str(a), str(c)]) == 0
    assert "5b: not pooled (only one file holds section 5b)" in capsys.readouterr().out


def test_cli_pools_section_5b_alone_from_its_own_flat_column(tmp_path, capsys) -> None:
    """Files of ``--sections 5`` hold no section 4: 5b is pooled from the flat column it records."""
    def only_5b(path: Path, seed: int, flat: dict, stairs: dict) -> str:
        path.write_text(json.dumps({"arguments": {"seed": seed}, "figures": {
            "5b_stairs": {"reduction_pct": stairs, "flat_reduction_pct": flat}}}))
        return str(path)

    files = [only_5b(tmp_path / "a.json", 2, {"flex": 6.0, "ext": 2.0}, {"flex": 1.0, "ext": 3.0}),
             only_5b(tmp_path / "b.json", 3, {"flex": 5.0, "ext": 3.0}, {"flex": 2.0, "ext": 4.0})]
    assert sweep_seeds.main(files) == 0
    out = capsys.readouterr().out
    assert "section 4: not pooled (0 of the files hold it)" in out
    assert ("5b pooled (mean of 2): P1 flat best flex (+5.50 %), stairs best ext (+3.50 %): different; "
            "the flat best on stairs +1.50 % (2.00 pp behind)") in out
    with pytest.raises(SystemExit):
        sweep_seeds.main([files[0], str(write(tmp_path / "c.json", 4, SEED0))])
    assert "fewer than two of the files hold section 4" in capsys.readouterr().err


def test_section_5b_records_p1s_flat_column_beside_its_stairs_table() -> None:
    """validate_sim.section_stairs: the figure sweep_seeds.py pools 5b from, on made-up sweep results."""
    from validate_sim import DITHER, section_stairs, sweep_grid

    grid = sweep_grid("limit")
    results = {}
    for terrain, zero, best in (("flat", 2.0, grid[1]["name"]), ("stairs", 4.0, grid[9]["name"])):
        results[f"sweep/{terrain}/P1/zero"] = {"ok": True, "net_metabolic_w_per_kg": zero, "falls": 0}
        results[f"sweep/{terrain}/P1/{DITHER}"] = {"ok": True, "net_metabolic_w_per_kg": zero, "falls": 0}
        for i, p in enumerate(grid):
            net = zero * (0.9 if p["name"] == best else 0.99 - 0.001 * i)
            results[f"sweep/{terrain}/P1/{p['name']}"] = {"ok": True, "net_metabolic_w_per_kg": net, "falls": 0}
    fig, [check] = section_stairs(results, "limit")
    assert fig["best_flat"]["profile"] == grid[1]["name"] and fig["best_stairs"]["profile"] == grid[9]["name"]
    assert fig["flat_reduction_pct"][grid[1]["name"]] == pytest.approx(10.0)
    assert fig["reduction_pct"][grid[9]["name"]] == pytest.approx(10.0)
    assert set(fig["flat_reduction_pct"]) == set(fig["reduction_pct"]) == {p["name"] for p in grid}
    assert check.passed is True
