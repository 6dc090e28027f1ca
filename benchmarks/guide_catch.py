"""How often the pelvis guide's stumble catch engages, and the guide's vertical help, per user and terrain.

Walks each user 60 simulated seconds on every terrain under zero torque (session seed 0) and prints
the share of control steps during which the catch is active (``ExoSimulator._catch_until``), the
RMS vertical guide force in % of body weight, and whether the walker fell.

    MUJOCO_GL=egl python benchmarks/guide_catch.py --users P1,P2
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from olive_bench.sim.simulator import ExoSimulator
from olive_bench.specs import terrain_names, user_names

STEPS = 6000
"""Control steps per run (60 s)."""
GRAVITY = 9.81


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", default="P1,P2", help="comma-separated users (default P1,P2)")
    args = parser.parse_args()
    users = [u for u in args.users.split(",") if u]
    for u in users:
        if u not in user_names():
            raise SystemExit(f"unknown user {u!r}; valid choices: {', '.join(user_names())}")
    for user in users:
        for terrain in terrain_names():
            sim = ExoSimulator(user, terrain)
            out = sim.reset(np.random.default_rng(0))
            active, vertical = 0, []
            for _ in range(STEPS):
                out = sim.step(np.zeros(2))
                active += sim.time < sim._catch_until
                vertical.append(out.guide_force[1])
            weight = sim.user.mass_kg * GRAVITY
            rms = 100 * np.sqrt(np.mean(np.square(vertical))) / weight
            print(f"{user:12s} {terrain:7s} catch active {100 * active / STEPS:5.1f} % of steps, "
                  f"guide vertical RMS {rms:5.1f} % BW, fell {bool(out.fall)}", flush=True)


if __name__ == "__main__":
    main()
