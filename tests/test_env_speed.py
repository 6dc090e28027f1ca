"""benchmarks/env_speed.py: the choice of a row's median round, the scaling to the reference machine speed
and its argument errors.

The script pins its process to one core when imported, so these tests run it in a child process."""

import json
from pathlib import Path

SCRIPT_DIR = Path(__file__).resolve().parents[1] / "benchmarks"

MEDIAN_PROBE = """
import json, sys
sys.path.insert(0, sys.argv[1])
import env_speed
rows = [env_speed.Row(env="flat", policy="zero", terrain="flat", control_dt_s=0.01, steps=100, rtf=r,
                      physics_rtf=p, mean_us=1e4 / r, notes=[f"n{i}"] if i == 1 else [])
        for i, (r, p) in enumerate([(12.0, 40.0), (9.0, 30.0), (15.0, 45.0), (10.0, 35.0)])]
m = env_speed.median_round(rows)
one = env_speed.median_round(rows[:1])
try:
    env_speed.median_round([])
    empty = None
except ValueError as exc:
    empty = str(exc)
print(json.dumps({"rtf": m.rtf, "mean_us": m.mean_us, "physics_rtf": m.physics_rtf, "rounds": m.rounds_rtf,
                  "physics_rounds": m.rounds_physics_rtf, "notes": m.notes, "one_notes": one.notes,
                  "spread": env_speed.spread(m.rounds_rtf), "one_spread": env_speed.spread(one.rounds_rtf),
                  "empty": empty}))
"""



def test_a_row_reports_its_median_round_with_every_rounds_figures(run_python) -> None:
    out = run_python("-c", MEDIAN_PROBE, str(SCRIPT_DIR), timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    # rounds at 12, 9, 15 and 10x: the lower middle one (10x) is reported, with its own other columns
    assert got["rtf"] == 10.0 and got["mean_us"] == 1000.0 and got["physics_rtf"] == 35.0
    assert got["rounds"] == [12.0, 9.0, 15.0, 10.0] and got["physics_rounds"] == [40.0, 30.0, 45.0, 35.0]
    assert got["spread"] == "9.0-15.0" and got["one_spread"] == "-"
    assert got["notes"] == ["round 2: n1"]  # every round's notes, named by round
    assert got["one_notes"] == []
    assert got["empty"] == "no rounds measured"


def test_rounds_below_one_are_refused_with_the_value(run_python) -> None:
    out = run_python(str(SCRIPT_DIR / "env_speed.py"), "--rounds", "0", timeout=120)
    assert out.returncode == 2
    assert "--rounds must be at least 1, got 0" in out.stderr


SPEED_PROBE = """
import json, sys
sys.path.insert(0, sys.argv[1])
import env_speed
rows = [env_speed.Row(env="flat", policy="zero", terrain="flat", control_dt_s=0.01, steps=1, rtf=45.0,
                      target_rtf=50.0, target_met=False, rounds_rtf=[45.0, 60.0, 40.0]),
        env_speed.Row(env="uneven", policy="zero", terrain="uneven", control_dt_s=0.01, steps=1, rtf=30.0,
                      target_rtf=20.0, target_met=True, rounds_rtf=[30.0, 30.0, 30.0]),
        env_speed.Row(env="Walker2d-v5", policy="random", terrain=None, control_dt_s=0.008, steps=1, rtf=55.0,
                      rounds_rtf=[55.0, 78.431372549, 44.0])]
speed = env_speed.at_reference_speed(rows, rows[2].rounds_rtf)
errors = []
try:
    env_speed.at_reference_speed(rows, [55.0])
except ValueError as exc:
    errors.append(str(exc))
for bad in (0.0, float("nan")):
    try:
        env_speed.machine_speed(bad)
    except ValueError as exc:
        errors.append(str(exc))
print(json.dumps({"speed": speed, "reference": env_speed.machine_speed(8e-3 / 102e-6),
                  "scaled": [r.rtf_at_reference_speed for r in rows],
                  "scaled_rounds": [r.rounds_rtf_at_reference_speed for r in rows],
                  "met": [r.target_met_at_reference_speed for r in rows], "errors": errors}))
"""


def test_target_rows_are_scaled_to_the_reference_machine_by_walker2d(run_python) -> None:
    out = run_python("-c", SPEED_PROBE, str(SCRIPT_DIR), timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    # Walker2d-v5 at 102 us a step (8 ms simulated) is the reference: 78.43x is speed 1
    assert abs(got["reference"] - 1.0) < 1e-12
    # Walker2d-v5's rounds at 55x, 78.43x and 44x: 70 %, 100 % and 56 % of the reference speed; the median
    # round's speed (70 %) is returned
    speeds = [x * 102e-6 / 8e-3 for x in (55.0, 78.431372549, 44.0)]
    assert abs(got["speed"] - speeds[0]) < 1e-12
    # each round is scaled by its own round's speed: flat's 45, 60 and 40x are 64.2, 60.0 and 71.3x at the
    # reference, median 64.2x, so the flat target is met there; rows without a target stay None
    flat = got["scaled_rounds"][0]
    assert all(abs(a - x / v) < 1e-9 for a, x, v in zip(flat, (45.0, 60.0, 40.0), speeds))
    assert abs(got["scaled"][0] - sorted(flat)[1]) < 1e-12 and 64.0 < got["scaled"][0] < 64.3
    assert got["met"] == [True, True, None] and got["scaled"][2] is None and got["scaled_rounds"][2] == []
    assert "flat: 3 rounds against 1 of Walker2d-v5" in got["errors"][0]
    assert len(got["errors"]) == 3 and all("must be positive" in e for e in got["errors"][1:])

