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
                      target_rtf=50.0, target_met=False),
        env_speed.Row(env="uneven", policy="zero", terrain="uneven", control_dt_s=0.01, steps=1, rtf=30.0,
                      target_rtf=20.0, target_met=True),
        env_speed.Row(env="Walker2d-v5", policy="random", terrain=None, control_dt_s=0.008, steps=1, rtf=55.0)]
speed = env_speed.at_reference_speed(rows, 55.0)
errors = []
for bad in (0.0, float("nan")):
    try:
        env_speed.machine_speed(bad)
    except ValueError as exc:
        errors.append(str(exc))
print(json.dumps({"speed": speed, "reference": env_speed.machine_speed(8e-3 / 102e-6),
                  "scaled": [r.rtf_at_reference_speed for r in rows],
                  "met": [r.target_met_at_reference_speed for r in rows], "errors": errors}))
"""


def test_target_rows_are_scaled_to_the_reference_machine_by_walker2d(run_python) -> None:
    out = run_python("-c", SPEED_PROBE, str(SCRIPT_DIR), timeout=120)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    # Walker2d-v5 at 102 us a step (8 ms simulated) is the reference: 78.43x is speed 1
    assert abs(got["reference"] - 1.0) < 1e-12
    # a run whose Walker2d-v5 makes 55x ran at 55 / 78.43 = 70 % of the reference speed
    assert abs(got["speed"] - 55.0 * 102e-6 / 8e-3) < 1e-12
    # 45x at 70 % speed is 64.2x at the reference: the flat target is met there; rows without a target stay None
    assert abs(got["scaled"][0] - 45.0 / got["speed"]) < 1e-9 and got["scaled"][0] > 64.0
    assert got["met"] == [True, True, None] and got["scaled"][2] is None
    assert len(got["errors"]) == 2 and all("must be positive" in e for e in got["errors"])

