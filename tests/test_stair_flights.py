"""benchmarks/stair_flights.py: the spans it reads out of a run, and its argument errors."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import stair_flights


def test_a_short_stairs_run_gives_its_whole_spans(monkeypatch):
    monkeypatch.setattr(stair_flights, "SWEEP_RUN_S", 20.0)
    monkeypatch.setattr(stair_flights, "SWEEP_WINDOW_S", 10.0)
    _, (zero, spans, fell) = stair_flights.run(("P1", "stairs", "zero", 0))
    assert not fell
    # in 20 s P1 walks the start's level ground (cut), a flight up, the landing, a flight down, the level
    # ground after it, and the start of the next flight (cut): the four whole spans between
    assert [label for label, _ in spans] == ["stairs_up", "flat", "stairs_down", "flat"]
    assert all(3.0 < rate < 13.0 for _, rate in spans)  # W/kg gross (the flight up about 10.5)
    _, (dither, dither_spans, _) = stair_flights.run(("P1", "stairs", "dither", 0))
    assert dither != zero  # the dither does act
    assert [label for label, _ in dither_spans] == ["stairs_up", "flat", "stairs_down", "flat"]
    # the first flight, walked before the two runs drift apart, costs the same to 1 %
    assert dither_spans[0][1] == pytest.approx(spans[0][1], rel=0.01)


def test_argument_errors_name_the_valid_choices(capsys):
    with pytest.raises(SystemExit, match="unknown user 'P9'; valid choices: .*HeavyTall"):
        stair_flights.main(["--users", "P9"])
    for argv, message in ((["--workers", "0"], "--workers must be at least 1"),
                          (["--seeds", "x"], "--seeds takes comma-separated integers"),
                          (["--terrain", "ice"], "invalid choice: 'ice'")):
        with pytest.raises(SystemExit):
            stair_flights.main(argv)
        assert message in capsys.readouterr().err
