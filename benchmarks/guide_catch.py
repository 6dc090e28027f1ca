"""How often the walker stumbles or stalls: the pelvis guide's catch, per user, terrain and session seed.

Walks each user ``--seconds`` simulated seconds on each terrain under zero torque, once per session
seed, and prints per run the number of catches (a catch starts when the pelvis sinks
``CATCH_SINK_M`` below its reference; ``ExoSimulator._catch_until``), the share of control steps with
the catch active, the RMS vertical guide force in % of body weight, whether the walker fell, the
slowest forward speed of the CoM over a 10 s window (m/s; a stalled walker advances a few cm per
step without falling), and how many of the run's steps a swing foot ended early by meeting the
ground (``GaitPlanner.early_strikes``). The last lines give, per terrain, how many runs had at least
one catch, and the slowest window over all its runs.

    MUJOCO_GL=egl python benchmarks/guide_catch.py                      # 9 users x 3 seeds x 40 s
    MUJOCO_GL=egl python benchmarks/guide_catch.py --users P1,P2 --terrains course --seeds 1
"""

from __future__ import annotations

import argparse
import dataclasses
import math

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

import numpy as np

from olive_bench.sim.model import GRAVITY_MPS2  # the physics' own gravity
from olive_bench.sim.progress import window_speeds
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator
from olive_bench.specs import terrain_names, user_names


def comma_names(text: str, valid: list[str], what: str) -> list[str]:
    """The names in the comma-separated ``text`` (all of ``valid`` if empty); exits naming the valid choices."""
    names = [n for n in text.split(",") if n] if text else list(valid)
    for n in names:
        if n not in valid:
            raise SystemExit(f"unknown {what} {n!r}; valid choices: {', '.join(valid)}")
    return names


WINDOW_S = 10.0
"""Length of the windows over which the slowest forward speed is read (s)."""


@dataclasses.dataclass
class Run:
    catches: int
    active_share: float
    """Share of control steps with the catch active."""
    guide_rms_pct: float
    """RMS vertical guide force, % of body weight."""
    fell: bool
    slowest_mps: float
    """Slowest CoM forward speed over a ``WINDOW_S`` window (NaN if the run is shorter)."""
    strikes: int
    early_strikes: int


def walk(user: str, terrain: str, seed: int, seconds: float) -> Run:
    """One zero-torque run of ``seconds`` from session seed ``seed``."""
    sim = ExoSimulator(user, terrain)
    out = sim.reset(np.random.default_rng(seed))
    early_before = sim.planner.early_strikes
    steps = round(seconds / CONTROL_PERIOD_S)
    catches = active = strikes = 0
    was_active = fell = False
    vertical = np.empty(steps)
    x = np.empty(steps + 1)
    x[0] = out.com[0]
    for k in range(steps):
        out = sim.step(np.zeros(2))
        now_active = sim.time < sim._catch_until
        catches += now_active and not was_active
        active += now_active
        was_active = now_active
        vertical[k] = out.guide_force[1]
        x[k + 1] = out.com[0]
        strikes += int(np.sum(out.heel_strike))
        fell = fell or bool(out.fall)
    rms = 100 * float(np.sqrt(np.mean(np.square(vertical)))) / (sim.user.mass_kg * GRAVITY_MPS2)
    speeds = window_speeds(x, CONTROL_PERIOD_S, WINDOW_S)
    slowest = float(speeds.min()) if speeds.size else math.nan
    return Run(catches, active / steps, rms, fell, slowest, strikes, sim.planner.early_strikes - early_before)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", default="", help="comma-separated users (default: all)")
    parser.add_argument("--terrains", default="", help="comma-separated terrains (default: all)")
    parser.add_argument("--seeds", type=int, default=3, help="session seeds 0..N-1 per user (default 3)")
    parser.add_argument("--seconds", type=float, default=40.0, help="simulated seconds per run (default 40)")
    args = parser.parse_args()
    if args.seeds < 1 or args.seconds <= 0:
        raise SystemExit("--seeds must be at least 1 and --seconds positive")
    users = comma_names(args.users, list(user_names()), "user")
    terrains = comma_names(args.terrains, list(terrain_names()), "terrain")
    with_catch = {t: 0 for t in terrains}
    slowest = {t: (math.inf, "") for t in terrains}
    for terrain in terrains:
        for user in users:
            for seed in range(args.seeds):
                r = walk(user, terrain, seed, args.seconds)
                with_catch[terrain] += r.catches > 0
                if r.slowest_mps < slowest[terrain][0]:
                    slowest[terrain] = (r.slowest_mps, f"{user} seed {seed}")
                print(f"{terrain:7s} {user:12s} seed {seed}: {r.catches} catches, active {100 * r.active_share:5.1f} % "
                      f"of steps, guide vertical RMS {r.guide_rms_pct:5.1f} % BW, fell {r.fell}, slowest "
                      f"{WINDOW_S:g} s {r.slowest_mps:.2f} m/s, steps ended early {r.early_strikes} of {r.strikes}",
                      flush=True)
    runs = len(users) * args.seeds
    for terrain in terrains:
        v, who = slowest[terrain]
        print(f"{terrain:7s}: {with_catch[terrain]} of {runs} runs with a catch ({args.seconds:g} s each); "
              f"slowest {WINDOW_S:g} s window {v:.2f} m/s ({who})")


if __name__ == "__main__":
    main()
