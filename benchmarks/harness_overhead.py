"""The evaluation harness's own cost per environment step, and the wall time of the quick protocol.

Part 1 walks the same seeded session twice with the Unassisted agent: once as a bare loop
(``env.step`` only) and once through the harness's session loop (act, step, observe, latency
timing, ground-truth recording), then reduces the recording to the session's metrics. The overhead
is (harness loop + metrics - bare loop) per control step, as a share of the bare step. Runs
alternate (harness, bare, bare, harness, ...) and the fastest of each kind is reported, as timeit
does: other load on the machine only ever slows a run down.

Part 2 (skipped with ``--no-quick``) times ``olive-bench run`` on the quick protocol (all available
agents, a fresh results folder, default workers) as a subprocess.

    MUJOCO_GL=egl python benchmarks/harness_overhead.py            # both parts
    MUJOCO_GL=egl python benchmarks/harness_overhead.py --no-quick # part 1 only (about a minute)

Target: harness overhead under 10 % of the environment step.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import olive_bench  # noqa: F401
from olive_bench.agents.base import AgentContext, Unassisted
from olive_bench.harness.session import run_session

ENV_ID = "olive_bench/HipExo-Flat-P1-v0"
WALKING_STEPS = 200
TARGET_SHARE = 0.10


def bare_loop(env: gym.Env, seed: int, control_steps: int) -> float:
    """Seconds for ``control_steps`` zero-torque steps after a reset, nothing recorded."""
    env.reset(seed=seed)
    zero = np.zeros(2, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(control_steps):
        env.step(zero)
    return time.perf_counter() - start


def harness_loop(env: gym.Env, seed: int) -> tuple[float, int]:
    """Seconds for one harness session of ``WALKING_STEPS`` (loop and metrics) and its control steps."""
    agent = Unassisted()
    context = AgentContext.from_env(env, ENV_ID)
    start = time.perf_counter()
    record = run_session(env, agent, context, seed, 0, WALKING_STEPS, 10**7)
    elapsed = time.perf_counter() - start
    return elapsed, int(record["control_steps"])


def measure_overhead(repeats: int) -> None:
    env = gym.make(ENV_ID, max_episode_steps=10**7)
    env.reset(seed=0)
    bare_s, harness_s, steps = [], [], 0
    for r in range(repeats):
        if r % 2 == 0:
            h, steps = harness_loop(env, seed=0)
            b = bare_loop(env, seed=0, control_steps=steps)
        else:
            b = bare_loop(env, seed=0, control_steps=steps)
            h, steps = harness_loop(env, seed=0)
        bare_s.append(b / steps)
        harness_s.append(h / steps)
    bare = min(bare_s)
    harness = min(harness_s)
    share = (harness - bare) / bare
    print(f"environment {ENV_ID}, {WALKING_STEPS} walking steps = {steps} control steps per session, "
          f"{repeats} repeats (fastest of each)")
    print(f"  bare env.step loop      {1e3 * bare:8.4f} ms per control step")
    print(f"  harness session loop    {1e3 * harness:8.4f} ms per control step (incl. metrics)")
    print(f"  harness overhead        {1e3 * (harness - bare):8.4f} ms per step = {100 * share:5.1f} % of the step "
          f"(target < {100 * TARGET_SHARE:.0f} %: {'met' if share < TARGET_SHARE else 'NOT met'})")


def measure_quick() -> None:
    with tempfile.TemporaryDirectory() as folder:
        cmd = [sys.executable, "-m", "olive_bench.cli", "run", "--results", folder, "--no-progress"]
        start = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
    if done.returncode != 0:
        print(done.stdout[-2000:], done.stderr[-2000:])
        raise SystemExit(f"olive-bench run failed with exit code {done.returncode}")
    print(f"olive-bench run (quick protocol, all available agents, {os.cpu_count()} cores): {wall:.1f} s wall")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="alternating repeats of each loop (default 5)")
    parser.add_argument("--no-quick", action="store_true", help="skip timing the quick protocol")
    args = parser.parse_args()
    if args.repeats < 1:
        raise SystemExit(f"--repeats must be >= 1; got {args.repeats}")
    measure_overhead(args.repeats)
    if not args.no_quick:
        measure_quick()


if __name__ == "__main__":
    main()
