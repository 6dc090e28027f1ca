"""benchmarks/lift_work.py and span_sweep.py: who lifts the body on stairs, and their argument errors."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import lift_work
import span_sweep
from olive_bench.sim.model import GRAVITY_MPS2

FLIGHT_RISE_M = 8 * 0.17
"""Rise of one flight of envs/terrains/stairs.toml (8 steps of 0.17 m)."""


@pytest.fixture(scope="module")
def stairs_walk():
    """P1's first 16 s on the stairs: the level start, the up flight, the landing, the down flight."""
    return lift_work.span_work("P1", "stairs", 16.0, 0)


def test_the_legs_not_the_guide_lift_the_body_up_a_flight(stairs_walk):
    mass, totals, _ = stairs_walk
    up = totals["stairs_up"]
    rise, guide_work, net = up[0], up[1], up[2:5]
    assert rise == pytest.approx(FLIGHT_RISE_M, abs=0.05)
    lifted = mass * GRAVITY_MPS2 * rise
    assert abs(guide_work) < 0.05 * lifted  # the guide holds the pelvis on its path, it does not raise it
    assert net.sum() > lifted  # the joints supply the potential energy and the losses on top
    assert net[1] > 0.0  # the knees extend under load going up


def test_the_knees_absorb_going_down(stairs_walk):
    mass, totals, _ = stairs_walk
    down = totals["stairs_down"]
    assert down[0] == pytest.approx(-FLIGHT_RISE_M, abs=0.05)
    assert down[3] < 0.0  # negative net knee work: the knee yields under load on the way down
    positive = down[5:8]
    assert np.all(positive >= 0.0) and np.all(positive >= down[2:5] - 1e-9)


def test_hip_moments_are_per_kind_of_span_and_finite(stairs_walk):
    _, totals, moments = stairs_walk
    assert set(totals) <= set(moments)
    for m in moments.values():
        assert m.shape == (lift_work.MOMENT_BINS,) and np.all(np.isfinite(m))
        assert np.abs(m).max() < 3.0  # Nm/kg: a human hip, not a numerical blow-up


def test_bad_arguments_name_the_valid_choices(capsys):
    with pytest.raises(SystemExit, match="unknown user 'Nobody'; valid choices: .*P1"):
        lift_work.main(["--users", "P1,Nobody"])
    with pytest.raises(SystemExit):
        span_sweep.main(["--terrain", "moon"])
    err = capsys.readouterr().err
    assert "invalid choice: 'moon'" in err and "stairs" in err
    with pytest.raises(SystemExit):
        span_sweep.main(["--workers", "0"])
    assert "--workers must be at least 1; got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        span_sweep.main(["--seeds", "0,x"])
    assert "--seeds takes comma-separated integers; got '0,x'" in capsys.readouterr().err


def test_span_reductions_are_against_the_zero_run_and_keep_falls_apart():
    results = {"zero": {"all": 4.0, "stairs_up": 5.0}, "A": {"all": 3.0, "stairs_up": 5.5}, "B": None}
    table = span_sweep.reductions(results)
    assert set(table) == {"A", "B"} and table["B"] is None
    assert table["A"] == pytest.approx({"all": 0.25, "stairs_up": -0.1})
    with pytest.raises(SystemExit, match="zero-torque run fell"):
        span_sweep.reductions({"zero": None, "A": {"all": 1.0}})
