"""Walk one robustness cell of validate_sim's section 2 and report its first fall, if any.

``python benchmarks/first_fall.py P1 course adversarial`` walks the cell's first session (the same
seed and controller as ``validate_sim.py``'s task ``robust/P1/course/adversarial`` with ``--seed 0``)
for up to ``--seconds`` and prints when and where the walker fell, the terrain there, the steps the
gait planner ended early (``GaitPlanner.early_strikes``) and, for comparison, the same walk, as long, at
zero torque. A diagnostic for a failed robustness cell, not a check.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import validate_sim as vs  # noqa: E402

from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator  # noqa: E402
from olive_bench.specs import terrain_names, user_names  # noqa: E402


def walk(user: str, terrain: str, condition: str, session_seed: int, seconds: float) -> tuple[str, float]:
    """One session under ``condition`` from ``[session_seed, 0]``: a one-line report and the time walked (s)."""
    sim = ExoSimulator(user, terrain)
    spec = {"kind": condition} | ({"seed": session_seed} if condition == "random" else {})
    ctrl = vs.make_controller(spec, float(sim.user.mass_kg), float(sim.device.torque_limit_nm))
    ctrl.reset(0)
    out = sim.reset(np.random.default_rng([session_seed, 0]))
    early_before = sim.planner.early_strikes
    for _ in range(round(seconds / CONTROL_PERIOD_S)):
        out = sim.step(ctrl(out))
        if out.fall:
            break
    x = float(out.com[0])
    where = f"CoM {x:.2f} m ({x % sim.terrain.lap_m:.2f} m into the {sim.terrain.lap_m:g} m lap), terrain {out.terrain}"
    what = f"fell at {sim.time:.2f} s" if out.fall else f"no fall in {sim.time:.0f} s"
    return f"{condition:11s}: {what}; {where}; steps ended early {sim.planner.early_strikes - early_before}", sim.time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user", choices=user_names())
    parser.add_argument("terrain", choices=terrain_names())
    parser.add_argument("condition", choices=vs.CONDITIONS)
    parser.add_argument("--seed", type=int, default=0, help="validate_sim's --seed (default 0)")
    parser.add_argument("--seconds", type=float, default=vs.DEFAULT_MINUTES * 60.0,
                        help="longest walk (s; default the 10 min of a robustness task)")
    args = parser.parse_args()
    if args.seconds <= 0:
        raise SystemExit(f"--seconds must be positive; got {args.seconds}")
    key = f"robust/{args.user}/{args.terrain}/{args.condition}"
    session_seed = vs.task_seed(args.seed, key)
    print(f"{key}, first session (seed [{session_seed}, 0]):")
    report, walked = walk(args.user, args.terrain, args.condition, session_seed, args.seconds)
    print("  " + report)
    if args.condition != "zero":  # the same walk, as long, without torque
        print("  " + walk(args.user, args.terrain, "zero", session_seed, walked)[0])


if __name__ == "__main__":
    main()
