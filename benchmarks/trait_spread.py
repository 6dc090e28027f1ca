#!/usr/bin/env python
"""Would section 4 pass if P1-P6 differed more in gait? Its sweep on users whose traits are spread wider.

Section 4 (``validate_sim.py``) asks that no single timing profile come within 2 pp of every user's own best.
On P1-P6 as specified it fails: on the union grid of ``sweep_bracket.py`` one profile comes within about
0.5-1.4 pp of every user's best. ``trait_sensitivity.py`` found that, of the gait traits, the stance
fraction and the cadence move a user's best profile. This script measures what a wider spread of those
traits among the users would do to section 4's verdict, which is the question the issue's owner has to
decide (how much the simulated users should differ).

For a spread factor ``s`` every user's traits (``--traits``, default stance fraction and cadence) move away
from the reference user P1's by ``s`` times their difference: ``value = P1 + s (value - P1)``. P1 itself is
unchanged, so its runs are section 4's, and ``s = 1`` is the suite as specified. Each user keeps its
preferred speed, so a cadence change is also a step-length change. For P1-P6 as specified (stance fraction
0.58-0.62, cadence 108-124 steps/min) ``s = 2`` gives 0.56-0.64 and 100-132 steps/min.

For each given ``validate_sim.py --json`` file with section 4 (one per seed) and each spread factor it runs,
on flat ground, every user's zero-torque run and the profiles of section 4's grid plus
``sweep_bracket.EXTRA_PROFILES`` (``validate_sim``'s controlled-run task with a ``gait`` change, section 4's
seeds; each changed user practises its own motor memory). P1's zero run must reproduce the file's to the bit,
or the script stops: the file then comes from another simulator. It prints per seed and spread, and on the
table averaged over the seeds: each user's traits and its zero-torque net metabolic rate against its own in
the file (a ratio far above 1 means the user walks another gait), the most universal profile and its
largest shortfall on section 4's grid and on the union grid, and each user's best. A measurement, not a
check: the users of the suite are not changed.

Every finished run goes to a checkpoint (``--checkpoint``, default
``benchmarks/results/trait_spread.tasks.jsonl``) that the same command reuses: an interrupted run loses no
finished run.

    python benchmarks/trait_spread.py benchmarks/records/validate_8000f12_seed0.json     # s = 2: 198 runs, 12 min on 2 workers
    python benchmarks/trait_spread.py benchmarks/records/validate_8000f12_seed0.json --spreads 1.5,3
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sweep_bracket import (
    add_run_arguments,
    bests_line,
    describe,
    extra_grid,
    load_records,
    open_checkpoint,
    pooled_lines,
)
from validate_sim import (
    SWEEP_USERS,
    reused_results,
    run_all,
    sweep_grid,
    sweep_run_tasks,
    sweep_table,
    task_seed,
)

REFERENCE_USER = "P1"
"""The user whose traits stay as specified; the others' move away from its values."""
SPREAD_TRAITS = ("stance_fraction", "cadence_spm", "swing_timing")
"""Gait traits a spread may act on (``olive_bench.specs.GaitTraits`` fields)."""
DEFAULT_TRAITS = ("stance_fraction", "cadence_spm")
"""The traits that move a user's best profile in ``trait_sensitivity.py`` (swing timing +0.06 breaks gaits)."""
OTHER_GAIT_RATIO = 1.3
"""A spread user whose zero-torque net metabolic rate exceeds its own by this factor walks another gait."""


def parse_spreads(text: str) -> list[float]:
    """``2`` or ``1.5,3`` into positive spread factors, with a clear error otherwise."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        try:
            value = float(item)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{item!r} is not a number") from None
        if not value > 0 or math.isinf(value):
            raise argparse.ArgumentTypeError(f"spread factors must be positive and finite; got {item!r}")
        out.append(value)
    if not out:
        raise argparse.ArgumentTypeError("no spread factors given")
    return out


def parse_traits(text: str) -> tuple[str, ...]:
    """``stance_fraction,cadence_spm`` into trait names, with an error that names the valid traits."""
    names = tuple(filter(None, (s.strip() for s in text.split(","))))
    bad = [n for n in names if n not in SPREAD_TRAITS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown or no traits {', '.join(bad) or text!r}; "
                                         f"valid: {', '.join(SPREAD_TRAITS)}")
    return names


def spread_gaits(spread: float, traits: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per user of section 4, the traits ({trait: value}, rounded to 6 decimals) that ``spread`` changes
    from the user's own: none for the reference user, none at a spread of 1."""
    from olive_bench.specs import load_user

    ref = load_user(REFERENCE_USER).gait
    gaits: dict[str, dict[str, float]] = {}
    for user in SWEEP_USERS:
        own = load_user(user).gait
        moved = {t: round(getattr(ref, t) + spread * (getattr(own, t) - getattr(ref, t)), 6) for t in traits}
        gaits[user] = {t: v for t, v in moved.items() if v != getattr(own, t)}
    return gaits


def spread_label(spread: float) -> str:
    return f"spread{spread:g}"


def plan(seed: int, spreads: list[float], traits: tuple[str, ...], grid: list[dict[str, Any]]
         ) -> list[dict[str, Any]]:
    """Section 4's tasks for the zero run and ``grid``: the reference user's once (``seed<N>/sweep/flat/P1/...``),
    every other user's per spread (``spread<s>/seed<N>/sweep/flat/<user>/...``, with its ``gait`` change)."""
    users: list[tuple[str, str, dict[str, float]]] = [(f"seed{seed}/", REFERENCE_USER, {})]
    for s in spreads:
        gaits = spread_gaits(s, traits)
        users += [(f"{spread_label(s)}/seed{seed}/", u, gaits[u]) for u in SWEEP_USERS if u != REFERENCE_USER]
    return [task for prefix, user, gait in users
            for task in sweep_run_tasks("flat", user, grid, task_seed(seed, f"sweep/flat/{user}"), prefix, gait)]


def spread_results(done: dict[str, dict[str, Any]], seed: int, spread: float) -> dict[str, dict[str, Any]]:
    """One seed's and spread's results under section 4's own keys (``sweep/flat/<user>/<profile>``): the
    reference user's shared runs and the other users' runs at ``spread``."""
    out = {}
    for prefix in (f"seed{seed}/", f"{spread_label(spread)}/seed{seed}/"):
        out.update({k[len(prefix):]: v for k, v in done.items() if k.startswith(prefix)})
    return out


def zero_rate(results: dict[str, dict[str, Any]], user: str) -> float:
    run = results.get(f"sweep/flat/{user}/zero", {})
    return float(run["net_metabolic_w_per_kg"]) if run.get("ok") else math.nan


def check_reference(file: Path, recorded: dict[str, dict[str, Any]], new: dict[str, dict[str, Any]]) -> None:
    """Stop (SystemExit) unless the reference user's new zero run equals the file's to the bit."""
    a, b = zero_rate(recorded, REFERENCE_USER), zero_rate(new, REFERENCE_USER)
    if not a == b:
        raise SystemExit(f"{file}: {REFERENCE_USER}'s zero run does not reproduce (recorded {a!r}, now {b!r}): "
                         "the file comes from another simulator")


def user_lines(gaits: dict[str, dict[str, float]], recorded: dict[str, dict[str, Any]],
               new: dict[str, dict[str, Any]]) -> list[str]:
    """Per user: its changed traits, its zero-torque net metabolic rate now and as specified (W/kg), their
    ratio, and the falls over its runs."""
    lines = []
    for user in SWEEP_USERS:
        traits = ", ".join(f"{t} {v:.4g}" for t, v in gaits[user].items()) or "as specified"
        z, z0 = zero_rate(new, user), zero_rate(recorded, user)
        falls = sum(r.get("falls", 0) for k, r in new.items() if k.startswith(f"sweep/flat/{user}/"))
        flag = "  another gait" if z > OTHER_GAIT_RATIO * z0 else ""
        lines.append(f"{user}: {traits}; zero torque {z:.3f} W/kg (as specified {z0:.3f}, x{z / z0:.2f}); "
                     f"falls {falls}{flag}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="validate_sim.py --json files with section 4, one per seed")
    parser.add_argument("--spreads", type=parse_spreads, default=[2.0],
                        help="comma-separated spread factors (default 2; 1 is the suite as specified)")
    parser.add_argument("--traits", type=parse_traits, default=DEFAULT_TRAITS,
                        help=f"comma-separated traits to spread (default {','.join(DEFAULT_TRAITS)}; "
                             f"valid: {', '.join(SPREAD_TRAITS)})")
    add_run_arguments(parser, "trait_spread")
    args = parser.parse_args(argv)
    records = load_records(parser, args.files)
    seeds = [seed for _, seed, _ in records]
    grid = sweep_grid("limit")
    union_grid = grid + extra_grid()
    checkpoint, stored, path = open_checkpoint(parser, args, "trait_spread")
    print(f"traits spread about {REFERENCE_USER}'s: {', '.join(args.traits)}; spreads {', '.join(map(str, args.spreads))}")
    t0 = time.perf_counter()
    tables: dict[float, list[tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]]] = {
        s: [] for s in args.spreads}
    try:
        for file, seed, recorded in records:
            tasks = plan(seed, args.spreads, args.traits, union_grid)
            reused, to_run = reused_results(tasks, stored, seed)
            print(f"seed {seed} ({file.name}): {len(to_run)} runs to do, {len(reused)} reused from {path}", flush=True)
            done = run_all(to_run, args.workers, seed, checkpoint, reused)
            for s in args.spreads:
                res = spread_results(done, seed, s)
                check_reference(file, recorded, res)
                own = sweep_table(res, "flat", SWEEP_USERS, grid)
                union = sweep_table(res, "flat", SWEEP_USERS, union_grid)
                tables[s].append((own, union))
                print(f"  spread {s:g} (the reference user's zero run reproduces the file's to the bit):")
                for line in user_lines(spread_gaits(s, args.traits), recorded, res):
                    print("    " + line)
                print("    " + describe("section 4 grid", own))
                print("    " + describe("union grid".ljust(14), union))
                print("    bests on the union grid: " + bests_line(union), flush=True)
    finally:
        checkpoint.close()
    if len(records) > 1:
        for s in args.spreads:
            print(f"spread {s:g}, pooled over seeds {', '.join(map(str, seeds))} (mean table):")
            for line in pooled_lines("section 4 grid", [t[0] for t in tables[s]], [t[1] for t in tables[s]]):
                print("  " + line)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
