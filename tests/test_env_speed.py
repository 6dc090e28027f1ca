"""benchmarks/env_speed.py: the choice of a row's median round and its argument errors.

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
