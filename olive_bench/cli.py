"""``olive-bench`` command line: thin calls into the library.

Until the evaluation harness lands, ``olive-bench run`` is a demonstration rollout: it walks a user
over every terrain with zero torque and with a delayed-output-feedback hip controller (Lim 2019,
tau = k * sin(theta_R - theta_L) delayed, computed from the hip encoders only) and prints what it
measured: net metabolic effort, the controller's effort reduction, the guide's help, falls,
safety-layer interventions and simulation speed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import deque
from collections.abc import Sequence

import numpy as np

DEMO_GAIN_NM = -8.0
"""Delayed-output-feedback gain (Nm per unit of sin(theta_R - theta_L)); its sign and the delay below
were chosen by a small sweep on P1, flat ground (effort reduction about 8 %)."""
DEMO_DELAY_S = 0.2


def _delayed_feedback(limit_nm: float, delay_steps: int):
    """A controller from hip encoder angles only: returns ``act(obs) -> action`` (fraction of the limit)."""
    history: deque[float] = deque([0.0] * (delay_steps + 1), maxlen=delay_steps + 1)

    def act(obs: np.ndarray) -> np.ndarray:
        history.append(float(np.sin(obs[13] - obs[12])))  # right minus left hip angle
        y = history[0]
        return np.array([-DEMO_GAIN_NM * y, DEMO_GAIN_NM * y], dtype=np.float32) / limit_nm

    return act


def demo_rollout(user: str, terrain: str, seconds: float, seed: int, controller: str) -> dict[str, float]:
    """Walk ``seconds`` with ``controller`` ("zero" or "feedback"), no time limit; measured figures."""
    from olive_bench.envs import HipExoEnv
    from olive_bench.sim.physiology import BASAL_W_PER_KG
    from olive_bench.sim.simulator import CONTROL_PERIOD_S

    env = HipExoEnv(user=user, terrain=terrain)
    obs, info = env.reset(seed=seed)
    sim = env.unwrapped.sim
    limit = sim.device.torque_limit_nm
    act = _delayed_feedback(limit, int(round(DEMO_DELAY_S / CONTROL_PERIOD_S))) if controller == "feedback" else None
    steps = int(seconds / CONTROL_PERIOD_S)
    met, guide_z, falls = [], [], 0
    start = time.perf_counter()
    for _ in range(steps):
        action = np.zeros(2, dtype=np.float32) if act is None else act(obs)
        obs, _, terminated, _, info = env.step(action)
        met.append(info["metabolic_rate"])
        guide_z.append(info["guide_force"][1])
        if terminated:
            falls += 1
            obs, info = env.reset()
    wall = time.perf_counter() - start
    settled = slice(len(met) // 4, None)  # the first quarter lets the user adapt to the controller
    weight = sim.user.mass_kg * 9.81
    return {
        "net_effort_w_per_kg": float(np.mean(met[settled]) - BASAL_W_PER_KG),
        "guide_vertical_rms_pct_bw": float(100 * np.sqrt(np.mean(np.square(guide_z))) / weight),
        "falls": falls,
        "safety_events": sum(info["safety_events"].values()),
        "walking_steps": int(info["walking_steps"]),
        "steps_per_s": steps / wall,
    }


def cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from olive_bench.specs import terrain_names

    terrains = args.terrains.split(",") if args.terrains else list(terrain_names())
    for t in terrains:
        if t not in terrain_names():
            raise SystemExit(f"olive-bench run: unknown terrain {t!r}; valid choices: {', '.join(terrain_names())}")
    print(f"olive-bench demo rollout: user {args.user}, {args.seconds:g} s per terrain and controller, seed {args.seed}")
    print("(the evaluation harness and leaderboard are not built yet; this measures the simulator itself)")
    rows = []
    jobs = [(t, c) for t in terrains for c in ("zero", "feedback")]
    for terrain, controller in tqdm(jobs, desc="rollouts", unit="run", disable=not sys.stderr.isatty()):
        rows.append((terrain, controller, demo_rollout(args.user, terrain, args.seconds, args.seed, controller)))
    print(f"\n{'terrain':8s} {'controller':10s} {'net effort':>11s} {'reduction':>9s} {'guide z':>8s} "
          f"{'falls':>5s} {'safety':>6s} {'steps':>6s} {'steps/s':>8s}")
    zero = {t: r["net_effort_w_per_kg"] for t, c, r in rows if c == "zero"}
    for terrain, controller, r in rows:
        red = 100 * (zero[terrain] - r["net_effort_w_per_kg"]) / zero[terrain]
        print(f"{terrain:8s} {controller:10s} {r['net_effort_w_per_kg']:7.3f} W/kg {red:+8.1f}% "
              f"{r['guide_vertical_rms_pct_bw']:6.1f}%BW {r['falls']:5d} {r['safety_events']:6d} "
              f"{r['walking_steps']:6d} {r['steps_per_s']:8.0f}")
    print("\nnet effort: ground-truth metabolic rate minus basal, after the first quarter of each run;"
          "\nreduction: against zero torque on the same terrain and seed; guide z: RMS vertical force of the"
          "\npelvis guide in % of body weight; safety: safety-layer interventions; steps: walking steps.")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from olive_bench.envs import register_all, suites
    from olive_bench.specs import load_user, terrain_names, user_names

    if args.what == "envs":
        print("\n".join(register_all()))
    elif args.what == "users":
        for u in user_names():
            spec = load_user(u)
            print(f"{u:12s} {spec.split:8s} {spec.description}")
    elif args.what == "terrains":
        print("\n".join(terrain_names()))
    else:
        for name, ids in suites().items():
            print(f"{name:8s} {len(ids):3d} environments")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from olive_bench.specs import user_names

    parser = argparse.ArgumentParser(prog="olive-bench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="demonstration rollout over every terrain (the default job)")
    run.add_argument("--user", default="P1", choices=user_names(), help="simulated user (default P1)")
    run.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per terrain and controller")
    run.add_argument("--terrains", default="", help="comma-separated terrains (default: all)")
    run.add_argument("--seed", type=int, default=0)
    run.set_defaults(func=cmd_run)
    lst = sub.add_parser("list", help="list environments, users, terrains or suites")
    lst.add_argument("what", choices=("envs", "users", "terrains", "suites"))
    lst.set_defaults(func=cmd_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = build_parser().parse_args(argv)
    if getattr(args, "seconds", 1.0) <= 0:
        raise SystemExit(f"olive-bench run: --seconds must be positive; got {args.seconds}")
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
