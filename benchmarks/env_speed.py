#!/usr/bin/env python
"""Single-core speed of the olive-bench environments, side by side with Gymnasium's Walker2d-v5.

For each terrain (one user, default P1) the script creates the environment with ``gymnasium.make``,
does one untimed ``reset()`` (the first reset of a user and terrain computes the user's motor memory
and is cached per process, so it is reported separately and never timed), then times every
``env.step`` with ``time.perf_counter_ns``. It reports:

* control steps per second and the real-time factor (steps/s * 0.01 s for olive-bench,
  steps/s * ``env.unwrapped.dt`` for Walker2d);
* mean and 99th-percentile wall time per step (microseconds);
* physics only: after the rollout, the same number of raw ``mujoco.mj_step`` calls (10 per control
  step for olive-bench, ``frame_skip`` per step for Walker2d) on a copy of the final state, as
  control steps per second and real-time factor, and the resulting share of step time spent in
  ``mj_step``. The copy keeps the last control signals, so it approximates, not replays, the
  rollout's physics (the mean contact count of both is printed as a sanity check). As a cross-check
  the rollout is replayed (same seed, same actions) with every ``mujoco.mj_step`` call timed, which
  gives the share of step time inside the physics along the real trajectory (olive-bench's simulator
  steps the physics from its compiled kernel, where no wrapper sees the calls: for the replay it
  steps through ``mujoco.mj_step``, ``ExoSimulator.physics_in_c = False``, to the same bits, so the
  share is of the replay's slightly slower step);
* resident memory added by one more instance: RSS after creating and resetting a second instance of
  the same environment (the first still alive), minus RSS before (MiB), next to what MuJoCo itself
  holds per instance (model and data buffers plus the arena's high-water mark);
* the untimed first reset's wall time, and the process's CPU time over wall time during the timed
  loop (below 100 %: another process or the VM host took the core).

Policies: zero torque on every olive-bench terrain, plus a second flat row with uniform random
actions from a seeded generator; seeded random actions for Walker2d, reset on termination. Actions
are drawn before timing starts; resets after termination or truncation are not timed.

Rounds: the whole plan (every row) is measured ``--rounds`` times, one row after another and round
after round, so that a slow spell of the machine (a busy VM host slows every step without taking CPU
time from the process, so the on-cpu share does not show it) falls on all rows alike instead of on
whichever row ran then. Each row reports the round with its median real-time factor (every column
from that one measurement), and the lowest and highest real-time factor of all rounds, for the
rollout and for the physics alone.

This is a measurement, not a test: the project's targets (flat >= 50x real time, uneven >= 20x)
are printed next to the figures with whether they are met (by the median round); nothing is asserted.
The targets were set on the feasibility study's machine (SIM_NOTES.md: physics alone 112x and 29x,
Walker2d-v5 102 us a step); a VM's speed drifts by a third and more from spell to spell, so each
target row is also scaled to that machine's speed, each round by the ratio of that round's
Walker2d-v5 to its 102 us a step, and the verdict is printed for that speed too (by the median of
the scaled rounds).

    python benchmarks/env_speed.py --seconds 10 --rounds 3
"""

from __future__ import annotations

import os

# One core, one thread: before numpy (and its BLAS) is imported.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

PINNED_CPU: int | None = None
if hasattr(os, "sched_setaffinity") and hasattr(os, "sched_getaffinity"):
    try:
        PINNED_CPU = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {PINNED_CPU})
    except OSError:
        PINNED_CPU = None

import argparse
import gc
import json
import platform
import resource
import shlex
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import olive_bench
from olive_bench.envs.registration import env_id
from olive_bench.sim.kernels import KERNEL_BACKEND, KERNELS_ENV, mujoco_functions
from olive_bench.sim.simulator import CONTROL_PERIOD_S, SUBSTEPS
from olive_bench.specs import terrain_names, user_names

DEFAULT_TERRAINS = ("flat", "slope", "stairs", "uneven", "course")
TARGETS_RTF = {"flat": 50.0, "uneven": 20.0}
"""Real-time factors the project brief asks for (flat ground, uneven = cobblestones)."""
WALKER_ID = "Walker2d-v5"
REFERENCE_WALKER_STEP_US = 102.0
"""Walker2d-v5's wall time per ``env.step`` (us) on the machine of the feasibility study, where the
physics alone ran 112x real time on flat ground and 29x on cobblestones (SIM_NOTES.md): the machine
speed that the targets' figures were set at."""
REFERENCE_WALKER_DT_S = 0.008
"""Walker2d-v5's simulated time per step (s): frame_skip 4 of 2 ms."""
REFERENCE_WALKER_RTF = REFERENCE_WALKER_DT_S / (REFERENCE_WALKER_STEP_US * 1e-6)
"""Walker2d-v5's real-time factor on the reference machine (78.4x)."""
MIB = 1024.0 * 1024.0


# ---------------------------------------------------------------------------- measurement helpers
def rss_bytes() -> int:
    """Current resident set size; falls back to the peak RSS where /proc is unavailable."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak if sys.platform == "darwin" else peak * 1024


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def cpu_ticks(cpu: int | None) -> tuple[int, int] | None:
    """(total, steal) jiffies of one CPU (or all CPUs) from /proc/stat; None where unavailable."""
    name = "cpu" if cpu is None else f"cpu{cpu}"
    try:
        with open("/proc/stat") as f:
            for line in f:
                parts = line.split()
                if parts and parts[0] == name:
                    ticks = [int(x) for x in parts[1:9]]
                    return sum(ticks), ticks[7] if len(ticks) > 7 else 0
    except (OSError, ValueError):
        pass
    return None


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


@dataclass
class Row:
    env: str
    policy: str
    terrain: str | None
    control_dt_s: float
    steps: int
    resets: int = 0
    first_reset_s: float = 0.0
    steps_per_s: float = 0.0
    rtf: float = 0.0
    mean_us: float = 0.0
    p99_us: float = 0.0
    physics_steps_per_s: float = 0.0
    physics_rtf: float = 0.0
    physics_share: float = 0.0
    mj_steps_per_control_step: int = 0
    contacts_rollout: float = 0.0
    contacts_physics: float = 0.0
    in_loop_physics_share: float = 0.0
    on_cpu_share: float = 0.0
    rss_per_env_mib: float = 0.0
    mujoco_mib: float = 0.0
    target_rtf: float | None = None
    target_met: bool | None = None
    rtf_at_reference_speed: float | None = None
    """``rtf`` scaled to the reference machine speed (``at_reference_speed``); None without a Walker2d row."""
    target_met_at_reference_speed: bool | None = None
    rounds_rtf_at_reference_speed: list[float] = field(default_factory=list)
    """Every round's ``rtf`` scaled by the machine speed of the same round's Walker2d-v5."""
    rounds_rtf: list[float] = field(default_factory=list)
    """Real-time factor of every round of this row, in the order measured."""
    rounds_physics_rtf: list[float] = field(default_factory=list)
    """Physics-only real-time factor of every round, in the same order."""
    notes: list[str] = field(default_factory=list)


def new_env(env_name: str) -> tuple[gym.Env, float]:
    """Make and reset an environment; returns it and the wall time of the first reset (s)."""
    env = gym.make(env_name)
    t0 = time.perf_counter()
    env.reset(seed=0)
    return env, time.perf_counter() - t0


def physics_handles(env: gym.Env) -> tuple[Any, Any]:
    base = env.unwrapped
    sim = getattr(base, "sim", None)
    if sim is not None:  # olive-bench: the simulator owns the model
        return sim.model, sim.data
    return base.model, base.data


def rollout(env: gym.Env, actions: np.ndarray, seed: int) -> tuple[np.ndarray, int, float, float]:
    """Time each env.step; returns per-step wall times (ns), resets done, mean contact count, and
    the process's CPU time over the loop's wall time (below 1: the core was taken by someone else)."""
    n = len(actions)
    wall = np.empty(n, dtype=np.int64)
    ncon = np.empty(n, dtype=np.int32)
    clock = time.perf_counter_ns
    step = env.step
    resets = 0
    gc.collect()
    cpu0, wall0 = time.process_time_ns(), clock()
    for i in range(n):
        a = actions[i]
        t0 = clock()
        _, _, terminated, truncated, _ = step(a)
        wall[i] = clock() - t0
        ncon[i] = physics_handles(env)[1].ncon  # untimed
        if terminated or truncated:
            resets += 1
            env.reset(seed=seed + resets)
    on_cpu = (time.process_time_ns() - cpu0) / max(clock() - wall0, 1)
    return wall, resets, float(ncon.mean()), on_cpu


def physics_only(model: Any, data: Any, n_calls: int) -> tuple[float, float]:
    """Wall time (s) of n_calls raw mj_step on a copy of the state; and its mean contact count."""
    d = mujoco.MjData(model)
    mujoco.mj_copyData(d, model, data)
    step = mujoco.mj_step
    ncon_sum = 0
    gc.collect()
    t0 = time.perf_counter_ns()
    for _ in range(n_calls):
        step(model, d)
    elapsed = (time.perf_counter_ns() - t0) * 1e-9
    # contact count along the same trajectory, untimed (replayed from the same copy)
    mujoco.mj_copyData(d, model, data)
    for _ in range(n_calls):
        step(model, d)
        ncon_sum += d.ncon
    return elapsed, ncon_sum / max(n_calls, 1)


def in_loop_physics_share(env: gym.Env, actions: np.ndarray, seed: int) -> float:
    """Share of env.step wall time inside mujoco.mj_step, from a second, instrumented rollout.

    The rollout restarts from the same seed with the same actions, so it follows the timed one; every
    ``mujoco.mj_step`` call (both simulators call it through the module: olive-bench's with
    ``physics_in_c`` off for the replay) is timed by a thin wrapper, whose own cost (~0.1-0.3 us per
    call) is included in the mj_step time.
    """
    real = mujoco.mj_step
    clock = time.perf_counter_ns
    spent = [0]

    def timed(*args: Any, **kwargs: Any) -> None:
        t0 = clock()
        real(*args, **kwargs)
        spent[0] += clock() - t0

    env.reset(seed=0)
    sim = getattr(env.unwrapped, "sim", None)
    if sim is not None:  # olive-bench: step the physics through mujoco.mj_step, which the wrapper sees
        sim.physics_in_c = False
    mujoco.mj_step = timed
    try:
        wall, _, _, _ = rollout(env, actions, seed)
    finally:
        mujoco.mj_step = real
        if sim is not None:
            sim.physics_in_c = mujoco_functions() is not None
    return spent[0] / max(int(wall.sum()), 1)


_KEEP_ALIVE: list[gym.Env] = []


def rss_per_instance(env_name: str) -> float:
    """MiB of RSS added by creating and resetting a second instance of env_name (the first is alive).

    The second instance is kept alive until the process ends, so that freed pages are not reused by
    later measurements; RSS is counted in whole pages and lazily touched memory (MuJoCo's arena) only
    counts where the reset touched it.
    """
    gc.collect()
    before = rss_bytes()
    env2 = gym.make(env_name)
    env2.reset(seed=1)
    gc.collect()
    after = rss_bytes()
    _KEEP_ALIVE.append(env2)
    return (after - before) / MIB


def measure(env_name: str, label: str, policy: str, terrain: str | None, seconds: float, seed: int) -> Row:
    env, first_reset = new_env(env_name)
    base = env.unwrapped
    is_olive = hasattr(base, "sim")
    dt = CONTROL_PERIOD_S if is_olive else float(base.dt)
    substeps = SUBSTEPS if is_olive else int(base.frame_skip)
    n = max(1, round(seconds / dt))
    row = Row(env=label, policy=policy, terrain=terrain, control_dt_s=dt, steps=n,
              first_reset_s=first_reset, mj_steps_per_control_step=substeps)

    space = env.action_space
    if policy == "zero":
        actions = np.zeros((n, *space.shape), dtype=space.dtype)
    else:
        rng = np.random.default_rng(seed)
        actions = rng.uniform(space.low, space.high, size=(n, *space.shape)).astype(space.dtype)

    wall, row.resets, row.contacts_rollout, row.on_cpu_share = rollout(env, actions, seed)
    total_s = wall.sum() * 1e-9
    row.steps_per_s = n / total_s
    row.rtf = row.steps_per_s * dt
    row.mean_us = float(wall.mean()) * 1e-3
    row.p99_us = float(np.percentile(wall, 99)) * 1e-3

    model, data = physics_handles(env)
    phys_s, row.contacts_physics = physics_only(model, data, n * substeps)
    row.physics_steps_per_s = n / phys_s
    row.physics_rtf = row.physics_steps_per_s * dt
    row.physics_share = phys_s / total_s

    row.in_loop_physics_share = in_loop_physics_share(env, actions, seed)
    row.rss_per_env_mib = rss_per_instance(env_name)
    row.mujoco_mib = (model.nbuffer + data.nbuffer + data.maxuse_arena) / MIB
    _KEEP_ALIVE.append(env)  # freed environments would let the next row's RSS delta reuse their pages
    if terrain in TARGETS_RTF:
        row.target_rtf = TARGETS_RTF[terrain]
        row.target_met = bool(row.rtf >= row.target_rtf)
    if row.resets:
        row.notes.append(f"{row.resets} untimed reset(s) after termination/truncation")
    return row


def median_round(rounds: list[Row]) -> Row:
    """The round of one row with the median real-time factor (the lower middle one of an even count),
    carrying every round's real-time factors, rollout and physics alone, in ``rounds_rtf`` and
    ``rounds_physics_rtf``."""
    if not rounds:
        raise ValueError("no rounds measured")
    chosen = sorted(rounds, key=lambda r: r.rtf)[(len(rounds) - 1) // 2]
    notes = (chosen.notes if len(rounds) == 1
             else [f"round {i + 1}: {n}" for i, r in enumerate(rounds) for n in r.notes])
    return replace(chosen, rounds_rtf=[r.rtf for r in rounds],
                   rounds_physics_rtf=[r.physics_rtf for r in rounds], notes=list(notes))


def spread(values: list[float]) -> str:
    """'lo-hi' of a row's per-round figures, or '-' for a single round."""
    return "-" if len(values) < 2 else f"{min(values):.1f}-{max(values):.1f}"


# ---------------------------------------------------------------------------- reporting
COLUMNS: tuple[tuple[str, str, str], ...] = (
    # (header, attribute or computed key, format)
    ("environment", "env", "<"),
    ("policy", "policy", "<"),
    ("steps", "steps", ">d"),
    ("steps/s", "steps_per_s", ">.0f"),
    ("RTF", "rtf", ">.1f"),
    ("RTF rounds", "rtf_spread", ">"),
    ("mean us", "mean_us", ">.0f"),
    ("p99 us", "p99_us", ">.0f"),
    ("phys steps/s", "physics_steps_per_s", ">.0f"),
    ("phys RTF", "physics_rtf", ">.1f"),
    ("phys rounds", "physics_spread", ">"),
    ("mj_step % copy", "physics_pct", ">.0f"),
    ("mj_step % loop", "in_loop_pct", ">.0f"),
    ("ncon roll/phys", "contacts", ">"),
    ("MiB/env", "rss_per_env_mib", ">.2f"),
    ("mj MiB", "mujoco_mib", ">.2f"),
    ("1st reset s", "first_reset_s", ">.2f"),
    ("on-cpu %", "on_cpu_pct", ">.0f"),
    ("target", "target", "<"),
)


def cell(row: Row, key: str, fmt: str) -> str:
    if key == "on_cpu_pct":
        value: Any = 100.0 * row.on_cpu_share
    elif key == "in_loop_pct":
        value = 100.0 * row.in_loop_physics_share
    elif key == "physics_pct":
        value = 100.0 * row.physics_share
    elif key == "rtf_spread":
        value = spread(row.rounds_rtf)
    elif key == "physics_spread":
        value = spread(row.rounds_physics_rtf)
    elif key == "contacts":
        value = f"{row.contacts_rollout:.1f}/{row.contacts_physics:.1f}"
    elif key == "target":
        if row.target_rtf is None:
            return "-"
        value = f">={row.target_rtf:g}x {'met' if row.target_met else 'NOT met'}"
    else:
        value = getattr(row, key)
    spec = fmt.lstrip("<>")
    return format(value, spec) if spec else str(value)


def table(rows: list[Row]) -> str:
    cells = [[cell(r, key, fmt) for _, key, fmt in COLUMNS] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, (h, _, _) in enumerate(COLUMNS)]
    align = [fmt[0] if fmt[0] in "<>" else "<" for _, _, fmt in COLUMNS]

    def line(values: list[str]) -> str:
        return "  ".join(v.ljust(w) if a == "<" else v.rjust(w) for v, w, a in zip(values, widths, align)).rstrip()

    out = [line([h for h, _, _ in COLUMNS]), "  ".join("-" * w for w in widths)]
    out += [line(c) for c in cells]
    return "\n".join(out)


def parse_terrains(text: str) -> list[str]:
    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    valid = set(terrain_names())
    bad = [t for t in names if t not in valid]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown terrain(s) {', '.join(bad) or '(none given)'}; valid: {', '.join(sorted(valid))}")
    return names


def machine_speed(walker_rtf: float) -> float:
    """This run's machine speed as a fraction of the reference machine's: Walker2d-v5's measured
    real-time factor over its reference one (``REFERENCE_WALKER_RTF``, 78.4x). Walker2d-v5 is Gymnasium's code, not olive-bench's, so the scale does not depend on what is
    being measured."""
    if not walker_rtf > 0.0:
        raise ValueError(f"Walker2d-v5's real-time factor must be positive; got {walker_rtf}")
    return walker_rtf / REFERENCE_WALKER_RTF


def lower_median(values: list[float]) -> float:
    """The median of ``values``, the lower middle one of an even count (as ``median_round`` chooses)."""
    return sorted(values)[(len(values) - 1) // 2]


def at_reference_speed(rows: list[Row], walker_rounds_rtf: list[float]) -> float:
    """Fill each target row's real-time factor scaled to the reference machine speed, and whether it
    meets its target there. Each round is scaled by the machine speed of its own round's Walker2d-v5
    (measured seconds later: the speed drifts within a run too), and the row takes the median (the
    lower middle one of an even count) of its scaled rounds, kept in ``rounds_rtf_at_reference_speed``.
    Returns the machine speed of the median Walker2d-v5 round."""
    speeds = [machine_speed(w) for w in walker_rounds_rtf]
    for r in rows:
        if r.target_rtf is not None:
            if len(r.rounds_rtf) != len(speeds):
                raise ValueError(f"{r.env}: {len(r.rounds_rtf)} rounds against {len(speeds)} of Walker2d-v5")
            r.rounds_rtf_at_reference_speed = [x / v for x, v in zip(r.rounds_rtf, speeds)]
            r.rtf_at_reference_speed = lower_median(r.rounds_rtf_at_reference_speed)
            r.target_met_at_reference_speed = bool(r.rtf_at_reference_speed >= r.target_rtf)
    return lower_median(speeds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="simulated seconds timed per row (default: 30)")
    parser.add_argument("--terrains", type=parse_terrains, default=list(DEFAULT_TERRAINS),
                        help=f"comma-separated terrains (default: {','.join(DEFAULT_TERRAINS)})")
    parser.add_argument("--user", default="P1", choices=sorted(user_names()),
                        help="simulated user (default: P1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random-action policies (default: 0)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="times the whole plan is measured, interleaved; each row reports its median "
                             "round (default: 3)")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error("--seconds must be positive")
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    try:  # Walker2d-v5 is the side-by-side reference: check it loads before timing anything
        gym.make(WALKER_ID).close()
    except (ImportError, gym.error.DependencyNotInstalled) as exc:
        parser.error(f"{WALKER_ID} cannot be created ({exc}); it needs Gymnasium's MuJoCo extra: "
                     "pip install -e \".[bench]\"")

    command = shlex.join(getattr(sys, "orig_argv", [sys.executable, *sys.argv]))
    meta = {
        "command": command,
        "cwd": os.getcwd(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "gymnasium": gym.__version__,
        "olive_bench": getattr(olive_bench, "__version__", "unknown"),
        "kernels": KERNEL_BACKEND,
        "cpu_model": cpu_model(),
        "cpus_online": os.cpu_count(),
        "pinned_cpu": PINNED_CPU,
        "threads_env": {v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
        "load_average_start": load_average(),
        "seconds_per_row": args.seconds,
        "rounds": args.rounds,
        "user": args.user,
        "seed": args.seed,
    }
    print(f"command     : {command}")
    print(f"versions    : Python {meta['python']}, numpy {meta['numpy']}, mujoco {meta['mujoco']}, "
          f"gymnasium {meta['gymnasium']}, olive_bench {meta['olive_bench']}")
    print(f"kernels     : {KERNEL_BACKEND} (per-period arithmetic; {KERNELS_ENV}=numpy runs the NumPy references)")
    print(f"cpu         : {meta['cpu_model']} ({meta['cpus_online']} online), "
          f"pinned to cpu {PINNED_CPU if PINNED_CPU is not None else 'n/a (no sched_setaffinity)'}, 1 thread")
    print(f"load average: {meta['load_average_start']} (1/5/15 min, at start)")
    ticks_start = cpu_ticks(PINNED_CPU)
    print(f"per row     : {args.seconds:g} simulated s, user {args.user}, {args.rounds} round(s) of the whole "
          "plan; timing excludes every reset", flush=True)

    plan: list[tuple[str, str, str, str | None]] = []
    for terrain in args.terrains:
        name = env_id(terrain, args.user)
        plan.append((name, f"{terrain} ({args.user})", "zero", terrain))
        if terrain == "flat":
            plan.append((name, f"{terrain} ({args.user})", "random", terrain))
    plan.append((WALKER_ID, WALKER_ID, "random", None))

    measured: list[list[Row]] = [[] for _ in plan]
    for k in range(args.rounds):
        for i, (name, label, policy, terrain) in enumerate(plan):
            print(f"  round {k + 1}/{args.rounds}: measuring {label:<16} {policy:<6} ...", end="", flush=True)
            t0 = time.perf_counter()
            row = measure(name, label, policy, terrain, args.seconds, args.seed)
            measured[i].append(row)
            print(f" {row.rtf:6.1f}x real time, physics alone {row.physics_rtf:6.1f}x "
                  f"({time.perf_counter() - t0:.1f} s)", flush=True)
    rows = [median_round(r) for r in measured]
    walker = next(r for r in rows if r.env == WALKER_ID)
    speed = at_reference_speed(rows, walker.rounds_rtf)
    meta["machine_speed_vs_reference"] = speed

    for env in _KEEP_ALIVE:
        env.close()
    _KEEP_ALIVE.clear()
    meta["load_average_end"] = load_average()
    ticks_end = cpu_ticks(PINNED_CPU)
    steal = None
    if ticks_start and ticks_end and ticks_end[0] > ticks_start[0]:
        steal = (ticks_end[1] - ticks_start[1]) / (ticks_end[0] - ticks_start[0])
    meta["pinned_cpu_steal_share"] = steal
    print()
    print(table(rows))
    print()
    print(f"Each row is its median round of {args.rounds}; 'rounds' columns give the lowest and highest "
          "real-time factor over all rounds.")
    print("RTF = real-time factor (simulated s per wall s). phys = raw mujoco.mj_step only "
          f"({SUBSTEPS} per olive-bench step, frame_skip per Walker2d step) on a copy of the final state;")
    print("mj_step % copy = physics-only time / env.step time; mj_step % loop = time inside mj_step during an "
          "instrumented replay of the rollout / its env.step time.")
    print("ncon = mean MuJoCo contacts in the rollout / in the physics-only run.")
    print("MiB/env = RSS added by creating and resetting a second instance (page-granular; the allocator may reuse "
          "freed heap, so small models can read ~0);")
    print("mj MiB = MuJoCo model + data buffers + arena high-water mark of the timed instance (what MuJoCo itself "
          "holds per instance).")
    print("1st reset s = the untimed first reset (the user's motor memory is computed once per user and terrain "
          "and process, so later rows of the same pair read ~0).")
    print("on-cpu % = process CPU time / wall time over the timed loop (below ~100: the core was shared or the VM "
          "was descheduled).")
    for r in rows:
        for note in r.notes:
            print(f"note: {r.env} {r.policy}: {note}")
    print()
    print("targets (project brief; reported, not asserted):")
    for r in rows:
        if r.target_rtf is not None:
            verdict = "met" if r.target_met else "NOT met"
            print(f"  {r.env:<16} {r.policy:<6} {r.rtf:7.1f}x vs >= {r.target_rtf:g}x: {verdict}"
                  f" (rounds {spread(r.rounds_rtf)}; physics alone: {r.physics_rtf:.1f}x)")
    print(f"at the reference machine speed ({WALKER_ID} {REFERENCE_WALKER_RTF:.1f}x, {REFERENCE_WALKER_STEP_US:g} us a step, "
          f"SIM_NOTES.md; this run's rounds of it {spread(walker.rounds_rtf)}x, median {100.0 * speed:.0f}% of "
          "that speed; each round scaled by its own):")
    for r in rows:
        if r.rtf_at_reference_speed is not None:
            verdict = "met" if r.target_met_at_reference_speed else "NOT met"
            print(f"  {r.env:<16} {r.policy:<6} {r.rtf_at_reference_speed:7.1f}x vs >= {r.target_rtf:g}x: {verdict}"
                  f" (rounds {spread(r.rounds_rtf_at_reference_speed)})")
    steal_text = "n/a" if steal is None else f"{100.0 * steal:.0f}% of the pinned cpu's time"
    print(f"load average: {meta['load_average_end']} (at end); hypervisor steal during the run: {steal_text}")
    print("Other processes on the machine (or a busy VM host) slow every row; compare rows of one run, not runs, "
          "and read the rounds' spread as the run's uncertainty.")

    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": [asdict(r) for r in rows]}, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
