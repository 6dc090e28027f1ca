"""benchmarks/sweep_seeds.py: pooling the personalisation sweeps of several seeds."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sweep_seeds


def write(path: Path, seed: int, table: dict, unit: str = "limit") -> Path:
    sweep = {"torque_unit": unit, "reduction_pct": table}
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
