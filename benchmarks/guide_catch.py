"""How often the walker stumbles: the pelvis guide's catch, per user, terrain and session seed.

Walks each user ``--seconds`` simulated seconds on each terrain under zero torque, once per session
seed, and prints per run the number of catches (a catch starts when the pelvis sinks
``CATCH_SINK_M`` below its reference; ``ExoSimulator._catch_until``), the share of control steps with
the catch active, the RMS vertical guide force in % of body weight, and whether the walker fell. The
last lines give, per terrain, how many runs had at least one catch.

    MUJOCO_GL=egl python benchmarks/guide_catch.py                      # 9 users x 3 seeds x 40 s
    MUJOCO_GL=egl python benchmarks/guide_catch.py --users P1,P2 --terrains course --seeds 1
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator
from olive_bench.specs import terrain_names, user_names

GRAVITY = 9.81


def _names(text: str, valid: list[str], what: str) -> list[str]:
    names = [n for n in text.split(",") if n] if text else list(valid)
    for n in names:
        if n not in valid:
            raise SystemExit(f"unknown {what} {n!r}; valid choices: {', '.join(valid)}")
    return names


def walk(user: str, terrain: str, seed: int, seconds: float) -> tuple[int, float, float, bool]:
    """(catches, share of steps with the catch active, RMS vertical guide force in % BW, fell)."""
    sim = ExoSimulator(user, terrain)
    out = sim.reset(np.random.default_rng(seed))
    steps = round(seconds / CONTROL_PERIOD_S)
    catches = active = 0
    was_active = fell = False
    vertical = np.empty(steps)
    for k in range(steps):
        out = sim.step(np.zeros(2))
        now_active = sim.time < sim._catch_until
        catches += now_active and not was_active
        active += now_active
        was_active = now_active
        vertical[k] = out.guide_force[1]
        fell = fell or bool(out.fall)
    rms = 100 * float(np.sqrt(np.mean(np.square(vertical)))) / (sim.user.mass_kg * GRAVITY)
    return catches, active / steps, rms, fell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", default="", help="comma-separated users (default: all)")
    parser.add_argument("--terrains", default="", help="comma-separated terrains (default: all)")
    parser.add_argument("--seeds", type=int, default=3, help="session seeds 0..N-1 per user (default 3)")
    parser.add_argument("--seconds", type=float, default=40.0, help="simulated seconds per run (default 40)")
    args = parser.parse_args()
    if args.seeds < 1 or args.seconds <= 0:
        raise SystemExit("--seeds must be at least 1 and --seconds positive")
    users = _names(args.users, list(user_names()), "user")
    terrains = _names(args.terrains, list(terrain_names()), "terrain")
    with_catch = {t: 0 for t in terrains}
    for terrain in terrains:
        for user in users:
            for seed in range(args.seeds):
                catches, share, rms, fell = walk(user, terrain, seed, args.seconds)
                with_catch[terrain] += catches > 0
                print(f"{terrain:7s} {user:12s} seed {seed}: {catches} catches, active {100 * share:5.1f} % "
                      f"of steps, guide vertical RMS {rms:5.1f} % BW, fell {fell}", flush=True)
    runs = len(users) * args.seeds
    for terrain in terrains:
        print(f"{terrain:7s}: {with_catch[terrain]} of {runs} runs with a catch ({args.seconds:g} s each)")


if __name__ == "__main__":
    main()
