"""benchmarks/step_budget.py: exclusive parts, restored methods, the budget's wording and argument errors.

The script pins its process to one core when imported (through env_speed), so these tests run it in a
child process."""

import json
from pathlib import Path

SCRIPT_DIR = Path(__file__).resolve().parents[1] / "benchmarks"

PARTS_PROBE = """
import json, sys
sys.path.insert(0, sys.argv[1])
import step_budget as sb
watched = [(cls, name) for _, cls, names in sb.PARTS_IN_SIMULATOR + sb.PARTS_IN_ENV for name in names]
watched += [(sb.ExoSimulator, "step"), (sb.HipExoEnv, "step")]
before = {(c.__name__, n): c.__dict__[n] for c, n in watched}
r = sb.measure("flat", "P1", steps=40, warmup=5, rounds=1)
restored = all(c.__dict__[n] is before[(c.__name__, n)] for c, n in watched)
from olive_bench.native import NATIVE_BACKEND, compiled_status
print(json.dumps({"parts": r["parts_us"], "instrumented": r["instrumented_us"], "plain": r["uninstrumented_us"],
                  "restored": restored, "native_here": NATIVE_BACKEND, "installed": r["installed_us"],
                  "installed_native": r["installed_native"], "compiled_current": compiled_status() == "current"}))
"""

BUDGET_PROBE = """
import json, sys
sys.path.insert(0, sys.argv[1])
import step_budget as sb
def lines(terrain, plain, physics):
    return sb.budget_lines({"terrain": terrain, "uninstrumented_us": plain, "parts_us": {sb.PHYSICS: physics}})
print(json.dumps({"short": lines("flat", 350.0, 150.0), "met": lines("uneven", 440.0, 225.0),
                  "over": lines("flat", 300.0, 250.0), "none": lines("stairs", 380.0, 160.0)}))
"""



def test_the_parts_are_exclusive_and_the_methods_are_restored(run_python) -> None:
    out = run_python("-c", PARTS_PROBE, str(SCRIPT_DIR))
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    parts = got["parts"]
    # a part timed inside another would be counted twice and drive the remainder below zero
    assert all(v > 0.0 for v in parts.values()), parts
    assert abs(sum(parts.values()) - got["instrumented"]) < 1e-6 * got["instrumented"]
    assert parts["physics (10 mj_step + sensor copy)"] == max(parts.values())
    assert got["plain"] > 0.0
    assert got["restored"]
    # the parts are timed on the Python sources; the step as installed in a child, compiled where built
    assert got["native_here"] == "python"
    assert got["installed"] > 0.0
    assert got["installed_native"] == ("compiled" if got["compiled_current"] else "python")


def test_the_budget_says_what_is_left_met_or_impossible(run_python) -> None:
    out = run_python("-c", BUDGET_PROBE, str(SCRIPT_DIR))
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    # flat: 50x allows 200 us; 150 us of physics leave 50 us for a rest that takes 200 us now
    assert "target 50x allows 200 us per step; the physics takes 150" in got["short"][1]
    assert "the rest must fall from 200 to 50 us (25 % of now)" in got["short"][1]
    assert "real-time factor now 28.6x; physics alone 66.7x" in got["short"][0]
    assert "met: the rest may take 275 us and takes 215" in got["met"][1]  # uneven, 20x: 500 us
    assert "the physics alone exceeds it" in got["over"][1]
    assert len(got["none"]) == 1  # no target for stairs: only the figures


def test_bad_arguments_are_refused_with_the_valid_choices(run_python) -> None:
    out = run_python(str(SCRIPT_DIR / "step_budget.py"), "--steps", "0")
    assert out.returncode == 2 and "--steps must be at least 1, got 0" in out.stderr
    out = run_python(str(SCRIPT_DIR / "step_budget.py"), "--terrains", "moon")
    assert out.returncode == 2
    assert "unknown terrain(s) moon; valid: course, flat, slope, stairs, uneven" in out.stderr
