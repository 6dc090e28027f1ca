#!/usr/bin/env python
"""Where the wall time of one control step goes, part by part, against the speed targets' budget.

``env_speed.py`` says how fast an environment steps; this script says why. For each terrain (one
user, default P1, zero torque) it creates the environment with ``gymnasium.make``, walks ``--warmup``
untimed steps, and then measures in two ways, ``--rounds`` times each, keeping the fastest round
(the episode's time limit is lifted, Gymnasium's wrappers stay; a fall stops the script with an error):

* **uninstrumented**: ``--steps`` calls of ``env.step``, timed as a whole (microseconds per step);
* **instrumented**: the same number of steps with a timer around each part below, which costs
  about a quarter of a microsecond per timed call. Parts are exclusive: ``simulator glue`` is what
  ``ExoSimulator.step`` spends outside the parts timed inside it, and ``environment layer`` what
  ``env.step`` spends outside ``ExoSimulator.step`` and the environment's own parts (argument
  checks, the stall detector, Gymnasium's wrappers).

The parts are timed on the Python sources of the simulator's modules (``OLIVE_BENCH_NATIVE=python``,
which this script sets): where the install compiled them with mypyc (``olive_bench/native.py``),
compiled code calls its own methods directly, and no timer wrapped around them from Python would see
those calls. So the script also times the step as installed, uninstrumented, in a child process that
makes the installed choice (``compiled``: the mypyc-compiled modules; ``python`` where they are not
built), the same way.

It then states the budget for the step as installed: a real-time factor ``R`` allows ``10 ms / R`` per
control step. The physics (``ExoSimulator._physics_period``: the ten 1 ms MuJoCo steps and the copy of
their sensor samples) takes what it takes, so everything else must fit into what is left. The targets
are those of ``env_speed.py`` (flat ground 50x, cobblestones 20x). A measurement, not a test: nothing is
asserted.

    python benchmarks/step_budget.py                      # flat and uneven, P1
    python benchmarks/step_budget.py --terrains stairs --steps 5000
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

# the child that times the step as installed (``installed_step_us``) keeps the installed choice; this
# process times the parts, which needs the Python sources (read when olive_bench.sim is first imported)
INSTALLED_FLAG = "--installed-step"
if INSTALLED_FLAG not in sys.argv:
    if os.environ.get("OLIVE_BENCH_NATIVE", "auto") not in ("", "auto", "python"):
        sys.exit("step_budget.py times the parts of a step on the Python sources (it sets OLIVE_BENCH_NATIVE=python) "
                 "and the step as installed in a child process; unset OLIVE_BENCH_NATIVE to run it")
    os.environ["OLIVE_BENCH_NATIVE"] = "python"
sys.path.insert(0, str(Path(__file__).resolve().parent))
# isort: off
# env_speed limits BLAS to one thread and pins the process to one CPU when imported: import it before numpy
from env_speed import TARGETS_RTF, parse_terrains
# isort: on

import gymnasium as gym
import numpy as np

from olive_bench.envs import step_core
from olive_bench.envs.hip_exo import HipExoEnv
from olive_bench.envs.reward import ShapedReward
from olive_bench.envs.step_core import StepCore
from olive_bench.envs.registration import env_id
from olive_bench.sim.gait_events import FootLoads
from olive_bench.sim.human import GaitPlanner, MotorMemory
from olive_bench.sim.kernels import KERNEL_BACKEND
from olive_bench.native import NATIVE_BACKEND
from olive_bench.sim.physiology import EffortModel
from olive_bench.sim.sensors import DeviceSensors, EmgSynthesizer
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator
from olive_bench.specs import user_names

PARTS_IN_SIMULATOR: tuple[tuple[str, type, tuple[str, ...]], ...] = (
    ("physics (10 mj_step + sensor copy)", ExoSimulator, ("_physics_period",)),
    ("gait planner: targets", GaitPlanner, ("targets",)),
    ("gait planner: support torques", GaitPlanner, ("support_torques",)),
    ("motor memory: feedforward + adapt", MotorMemory, ("feedforward", "adapt")),
    ("foot loads (contacts)", FootLoads, ("loads_and_heights",)),
    ("fall check (contacts)", ExoSimulator, ("_body_touches_ground",)),
    ("safety layer", ExoSimulator, ("_safe_command",)),
    ("period summary", ExoSimulator, ("_period_summary",)),
    ("effort model", EffortModel, ("step",)),
    ("EMG", EmgSynthesizer, ("excitation", "step")),
    ("IMU, encoders, vibration", DeviceSensors, ("read", "vibration")),
)
"""(label, class, methods) timed inside ``ExoSimulator.step``."""
PARTS_IN_ENV: tuple[tuple[str, object, tuple[str, ...]], ...] = (
    ("observation", step_core, ("observation",)),
    ("reward", ShapedReward, ("step",)),
    ("info dict", StepCore, ("info",)),
)
"""(label, class or module, functions) timed inside ``HipExoEnv.step`` (``StepCore.step``) outside the simulator."""
PHYSICS = PARTS_IN_SIMULATOR[0][0]
GLUE, ENV_LAYER = "simulator glue (rest of ExoSimulator.step)", "environment layer (rest of env.step)"


class Timers:
    """Accumulating timers wrapped around class methods; ``restore`` puts the originals back."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._saved: list[tuple[object, str, object]] = []

    def wrap(self, label: str, cls: object, name: str) -> None:
        raw = cls.__dict__[name]
        func = raw.__func__ if isinstance(raw, staticmethod) else raw
        self.seconds.setdefault(label, 0.0)
        seconds, clock = self.seconds, time.perf_counter

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return func(*args, **kwargs)
            finally:
                seconds[label] += clock() - t0

        self._saved.append((cls, name, raw))
        setattr(cls, name, staticmethod(timed) if isinstance(raw, staticmethod) else timed)

    def reset(self) -> None:
        for label in self.seconds:
            self.seconds[label] = 0.0

    def restore(self) -> None:
        for cls, name, raw in reversed(self._saved):
            setattr(cls, name, raw)
        self._saved.clear()


def run_steps(env: gym.Env, action: np.ndarray, steps: int) -> float:
    """Wall time (s) of ``steps`` calls of ``env.step(action)``; a fall would end the episode and the
    measurement with it, so it is an error."""
    t0 = time.perf_counter()
    for _ in range(steps):
        if env.step(action)[2]:
            raise RuntimeError("the simulated user fell during the measurement: its figures would mix "
                               "walking with resets; use another --user or terrain")
    return time.perf_counter() - t0


def plain_step_us(terrain: str, user: str, steps: int, warmup: int, rounds: int) -> tuple[gym.Env, float]:
    """A fresh environment after ``warmup`` steps and the fastest of ``rounds`` uninstrumented rounds of
    ``steps`` steps (us per step)."""
    # Gymnasium's wrappers stay in place (they are part of the cost); only the time limit is lifted
    env = gym.make(env_id(terrain, user), max_episode_steps=warmup + 2 * rounds * steps + 1)
    env.reset(seed=0)
    action = np.zeros(2, dtype=np.float32)
    run_steps(env, action, warmup)
    return env, 1e6 * min(run_steps(env, action, steps) for _ in range(rounds)) / steps


def installed_step_us(terrain: str, user: str, steps: int, warmup: int, rounds: int) -> dict:
    """``plain_step_us`` in a child process that makes the installed choice of compiled or Python modules:
    ``{"us": ..., "native": "compiled" or "python"}``."""
    env = {k: v for k, v in os.environ.items() if k != "OLIVE_BENCH_NATIVE"}
    args = [sys.executable, __file__, INSTALLED_FLAG, "--terrains", terrain, "--user", user, "--steps", str(steps),
            "--warmup", str(warmup), "--rounds", str(rounds)]
    done = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"timing the installed step failed:\n{done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(terrain: str, user: str, steps: int, warmup: int, rounds: int) -> dict:
    """Per-step wall time (us) of the whole step and of each part, for one terrain (the parts on the
    Python sources), and of the step as installed."""
    installed = installed_step_us(terrain, user, steps, warmup, rounds)
    env, plain_us = plain_step_us(terrain, user, steps, warmup, rounds)
    action = np.zeros(2, dtype=np.float32)

    timers = Timers()
    for label, cls, names in PARTS_IN_SIMULATOR + PARTS_IN_ENV:
        for name in names:
            timers.wrap(label, cls, name)
    timers.wrap("simulator step", ExoSimulator, "step")
    timers.wrap("env step", HipExoEnv, "step")
    best: dict[str, float] | None = None
    try:
        for _ in range(rounds):
            timers.reset()
            run_steps(env, action, steps)
            if best is None or timers.seconds["env step"] < best["env step"]:
                best = dict(timers.seconds)
    finally:
        timers.restore()
        env.close()
    assert best is not None
    us = {k: 1e6 * v / steps for k, v in best.items()}
    parts = {label: us[label] for label, _, _ in PARTS_IN_SIMULATOR}
    parts[GLUE] = us["simulator step"] - sum(parts.values())
    env_parts = {label: us[label] for label, _, _ in PARTS_IN_ENV}
    parts.update(env_parts)
    parts[ENV_LAYER] = us["env step"] - us["simulator step"] - sum(env_parts.values())
    return {"terrain": terrain, "user": user, "steps": steps, "rounds": rounds,
            "installed_us": installed["us"], "installed_native": installed["native"],
            "uninstrumented_us": plain_us, "instrumented_us": us["env step"], "parts_us": parts}


def budget_lines(result: dict) -> list[str]:
    """The speed target's budget for this terrain, where the project sets one: for the step as installed
    (``installed_us``), else the uninstrumented step of this process."""
    target = TARGETS_RTF.get(result["terrain"])
    plain, physics = result.get("installed_us", result["uninstrumented_us"]), result["parts_us"][PHYSICS]
    rest_now = plain - physics
    lines = [(f"  real-time factor now {CONTROL_PERIOD_S * 1e6 / plain:.1f}x; physics alone "
              f"{CONTROL_PERIOD_S * 1e6 / physics:.1f}x; everything but the physics {rest_now:.0f} us per step")]
    if target is not None:
        allowed = CONTROL_PERIOD_S * 1e6 / target
        left = allowed - physics
        if left <= 0:
            verdict = "the physics alone exceeds it"
        elif rest_now <= left:
            verdict = f"met: the rest may take {left:.0f} us and takes {rest_now:.0f}"
        else:
            verdict = f"the rest must fall from {rest_now:.0f} to {left:.0f} us ({100 * left / rest_now:.0f} % of now)"
        lines.append(f"  target {target:g}x allows {allowed:.0f} us per step; the physics takes {physics:.0f}: {verdict}")
    return lines


def report(result: dict) -> str:
    total = result["instrumented_us"]
    out = [(f"{result['terrain']} ({result['user']}, zero torque, fastest of {result['rounds']} rounds of "
            f"{result['steps']} steps): {result['installed_us']:.0f} us per env.step as installed (simulator "
            f"modules: {result['installed_native']}); the parts, on the Python sources: "
            f"{result['uninstrumented_us']:.0f} us per step, {total:.0f} us with the timers")]
    for label, value in sorted(result["parts_us"].items(), key=lambda kv: -kv[1]):
        out.append(f"  {label:44s} {value:7.1f} us  {100 * value / total:5.1f} %")
    return "\n".join(out + budget_lines(result))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--terrains", type=parse_terrains, default=["flat", "uneven"],
                        help="comma-separated terrains (default: flat,uneven)")
    parser.add_argument("--user", default="P1", choices=sorted(user_names()), help="simulated user (default: P1)")
    parser.add_argument("--steps", type=int, default=3000, help="control steps per round (default: 3000)")
    parser.add_argument("--warmup", type=int, default=300, help="untimed steps first (default: 300)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds per measurement; the fastest counts (default: 3)")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    parser.add_argument(INSTALLED_FLAG, action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    for name in ("steps", "rounds"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.warmup < 0:
        parser.error(f"--warmup must not be negative, got {args.warmup}")
    if args.installed_step:  # the child of installed_step_us
        env, us = plain_step_us(args.terrains[0], args.user, args.steps, args.warmup, args.rounds)
        env.close()
        print(json.dumps({"us": us, "native": NATIVE_BACKEND}))
        return 0
    print(f"kernels: {KERNEL_BACKEND}")
    results = []
    for terrain in args.terrains:
        results.append(measure(terrain, args.user, args.steps, args.warmup, args.rounds))
        print(report(results[-1]), flush=True)
    if args.json:
        meta = {"command": " ".join(getattr(sys, "orig_argv", sys.argv)), "kernels": KERNEL_BACKEND,
                "parts_on": "python sources"}
        Path(args.json).write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
        print(f"written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
