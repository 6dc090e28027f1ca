"""benchmarks/effort_parts.py: the metabolic cost splits exactly into its joints, directions and phases."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import effort_parts
from olive_bench.sim.physiology import BASAL_W_PER_KG


@pytest.fixture(scope="module")
def walk():
    model, periods = effort_parts.record_periods("P1", "flat", 2.0, 2.0, 0)
    return model, periods, effort_parts.parts(model, periods)


def test_the_whole_is_what_the_simulator_reported(walk):
    _, periods, res = walk
    reported = np.mean([p[5] for p in periods]) - BASAL_W_PER_KG
    assert res["total"] == pytest.approx(reported, rel=1e-12)
    assert 0.5 < res["total"] < 6.0  # W/kg above basal: walking, not standing still or a blow-up


def test_the_parts_add_up_to_the_whole(walk):
    _, _, res = walk
    joint_parts = [v for k, v in res.items() if k.endswith((" heat", " work")) and k != "net work"]
    assert len(joint_parts) == 12
    assert sum(joint_parts) + res["net work"] == pytest.approx(res["total"], rel=1e-9)
    assert 0.0 < res["net work"] < res["total"]  # level walking makes up each step's collision losses
    hip = sum(res[f"hip {d} {k}"] for d in ("flexing", "extending") for k in ("heat", "work"))
    phases = [v for k, v in res.items() if k.startswith("hip phase")]
    assert len(phases) == effort_parts.BINS and sum(phases) == pytest.approx(hip, rel=1e-9)
    assert all(res[f"{j} {d} heat"] >= 0.0 for j in effort_parts.JOINTS for d in ("flexing", "extending"))


def test_the_scratch_copy_leaves_the_model_alone(walk):
    model, periods, _ = walk
    before = model.fatigue.copy()
    effort_parts.part_rate(model, periods[0], np.ones((2, 3), dtype=bool), False)
    assert np.array_equal(model.fatigue, before)


def test_bad_arguments_are_named(capsys):
    with pytest.raises(SystemExit):
        effort_parts.main(["--seconds", "0"])
    assert "--seconds must be positive" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        effort_parts.main(["--terrain", "moon"])
    assert "invalid choice: 'moon'" in capsys.readouterr().err
