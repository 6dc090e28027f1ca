#!/usr/bin/env python
"""Section 4's personalisation sweep with profiles beyond the edges of its grid, merged with recorded runs.

In section 4's grid (``validate_sim.sweep_grid``) the users' best profiles lie on edges of their family:
on the records of 8000f12 and 22d4d10, P1's and P2's best is F2 (onset 45 %, the F family's earliest;
peak 60 %, its earliest; end 90 %, its latest), P3's and P6's L2 (onset 30 %, the L family's earliest;
end 70 %, its latest) and P5's L1 (onset 30 %). A grid whose bests sit on its edges may not resolve how
far apart the users' optima are: their true optima may lie further apart (the check's shortfall would
grow) or between the families (a profile in between may suit everyone, and it would shrink).

This script answers that by measurement. For each given ``validate_sim.py --json`` file with section 4 (one
per seed) it runs, on flat ground for P1-P6, the zero-torque run and the profiles of ``EXTRA_PROFILES`` as
section 4's tasks of that seed (``validate_sim.run_task``: the same controller, ``SWEEP_RUN_S`` s, the same
seeds). Each new zero run must reproduce the file's zero run to the bit (net metabolic rate), which shows
that the file's runs come from the same simulator; otherwise the script stops with the difference. It then
prints, per seed and on the table averaged over the seeds (as ``sweep_seeds.py`` pools), the most universal
profile's largest shortfall on the recorded grid and on the union of the two grids, and each user's best on
the union grid. A measurement, not a check.

Every finished run is appended to a checkpoint (``--checkpoint``, default
``benchmarks/results/sweep_bracket.tasks.jsonl``) and reused by the same command run again with the same code:
an interrupted run loses no finished run.

    python benchmarks/sweep_bracket.py benchmarks/records/validate_8000f12_seed0.json \\
        benchmarks/records/sections45_22d4d10_seed{1,2,3,4}.json      # 5 seeds: 270 runs, 18 min on 2 workers
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_sim import (
    DITHER,
    PEAK_KEY,
    PERSONALISATION_MARGIN_PP,
    REPO_ROOT,
    SWEEP_USERS,
    TaskCheckpoint,
    closest_to_universal,
    code_fingerprint,
    reused_results,
    run_all,
    sweep_run_tasks,
    sweep_table,
    task_seed,
)

EXTRA_PEAK_FRACTION = 0.75
"""Peak torque of every extra profile, a fraction of the device's limit (the F, E and L families' level)."""
EXTRA_PROFILES: tuple[tuple[str, float, float, float], ...] = (
    ("B1", 0.40, 0.60, 0.90),  # F2 with an earlier onset
    ("B2", 0.40, 0.55, 0.90),  # ... and an earlier peak
    ("B3", 0.35, 0.55, 0.80),  # between the L and F families
    ("B4", 0.35, 0.50, 0.75),
    ("B5", 0.30, 0.50, 0.75),  # L2 with a later end
    ("B6", 0.25, 0.50, 0.70),  # L2 with an earlier onset
    ("B7", 0.25, 0.50, 0.75),
    ("B8", 0.25, 0.45, 0.65),  # L1 earlier
)
"""(family label, onset, peak, end) of the profiles added to section 4's grid (fractions of the cycle)."""


def extra_grid() -> list[dict[str, Any]]:
    """The extra profiles in ``validate_sim.sweep_grid``'s form (flexion assistance, +0.75 of the limit)."""
    grid = []
    for label, onset, peak, end in EXTRA_PROFILES:
        name = f"{label} {EXTRA_PEAK_FRACTION:+.2f} {onset * 100:02.0f}-{peak * 100:02.0f}-{end * 100:02.0f}"
        grid.append({"name": name, "family": "B", "onset": onset, "peak": peak, "end": end,
                     PEAK_KEY["limit"]: EXTRA_PEAK_FRACTION})
    return grid


def load_section4(path: Path) -> tuple[int, dict[str, dict[str, Any]]]:
    """A ``validate_sim.py --json`` file's seed and its flat sweep tasks' raw results ({task key: result})."""
    try:
        data = json.loads(path.read_text())
        seed = int(data["arguments"]["seed"])
        unit = data["figures"]["4_personalisation"]["torque_unit"]
        tasks = data["tasks"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SystemExit(f"{path}: not a validate_sim.py --json file with section 4 ({exc!r})")
    if unit != "limit":
        raise SystemExit(f"{path}: its sweep is in {unit!r} units; the extra profiles are in fractions of the "
                         "limit (--sweep-torque limit)")
    return seed, {k: v for k, v in tasks.items() if k.startswith("sweep/flat/")}


def load_records(parser: argparse.ArgumentParser, paths: list[Path]
                 ) -> list[tuple[Path, int, dict[str, dict[str, Any]]]]:
    """(path, seed, flat sweep results) of each ``validate_sim.py --json`` file (``load_section4``); a
    parser error unless the files come from different seeds."""
    records = [(path, *load_section4(path)) for path in paths]
    seeds = [seed for _, seed, _ in records]
    if len(set(seeds)) != len(seeds):
        parser.error(f"the files must come from different --seed values; got seeds {seeds}")
    return records


def plan(seed: int, grid: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Section 4's tasks (``validate_sim.plan_tasks``' form) for the zero run and ``grid``, every user, each
    key prefixed by the seed (``seed<N>/sweep/flat/<user>/<profile>``; ``unprefixed`` takes it off)."""
    return [task for user in SWEEP_USERS
            for task in sweep_run_tasks("flat", user, grid, task_seed(seed, f"sweep/flat/{user}"), f"seed{seed}/")]


def unprefixed(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``plan``'s results under section 4's own keys (``sweep/flat/<user>/<profile>``)."""
    return {k.split("/", 1)[1]: v for k, v in results.items()}


def add_run_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    """``--workers`` and ``--checkpoint`` (default ``benchmarks/results/<name>.tasks.jsonl``)."""
    parser.add_argument("--workers", type=int, default=2, help="spawned worker processes (default 2)")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help=f"JSON-lines file of finished runs (default benchmarks/results/{name}.tasks.jsonl)")


def open_checkpoint(parser: argparse.ArgumentParser, args: argparse.Namespace, name: str
                    ) -> tuple[TaskCheckpoint, dict[str, tuple[str, dict[str, Any]]], Path]:
    """Check ``--workers``; open the checkpoint of ``add_run_arguments`` for appending. Returns it, its
    reusable results (``TaskCheckpoint.load``) and its path."""
    if args.workers < 1:
        parser.error(f"--workers must be at least 1; got {args.workers}")
    path = args.checkpoint or REPO_ROOT / "benchmarks" / "results" / f"{name}.tasks.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    checkpoint = TaskCheckpoint(path, code_fingerprint())
    stored = checkpoint.load()
    checkpoint.open()
    return checkpoint, stored, path


def merge(file: Path, recorded: dict[str, dict[str, Any]], new: dict[str, dict[str, Any]],
          extra: list[dict[str, Any]]) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """The recorded grid's reduction table and the union grid's, from a file's sweep results ``recorded``
    and the new runs ``new`` (both {``sweep/flat/<user>/<profile>``: result}). Stops (SystemExit) unless
    every user's new zero run reproduces the recorded one to the bit."""
    for user in SWEEP_USERS:
        key = f"sweep/flat/{user}/zero"
        a = recorded.get(key, {}).get("net_metabolic_w_per_kg")
        b = new.get(key, {}).get("net_metabolic_w_per_kg") if new.get(key, {}).get("ok") else None
        if a is None or b is None or a != b:
            raise SystemExit(f"{file}: {key} does not reproduce (recorded {a!r}, now {b!r}): the file comes from "
                             "another simulator, so its runs cannot be merged with new ones")
    names = sorted({k.rsplit("/", 1)[1] for k in recorded} - {"zero", DITHER})
    rec_table = sweep_table(recorded, "flat", SWEEP_USERS, [{"name": n} for n in names])
    return rec_table, {**rec_table, **sweep_table(new, "flat", SWEEP_USERS, extra)}


def describe(label: str, table: dict[str, dict[str, float]]) -> str:
    """One line: the most universal profile and its shortfall (pp), against the check's margin."""
    if any(math.isnan(v) for row in table.values() for v in row.values()):
        return f"{label}: a run failed (NaN in the table)"
    universal, _, shortfall = closest_to_universal(table, SWEEP_USERS)
    verdict = "above" if shortfall[universal] > PERSONALISATION_MARGIN_PP else "not above"
    return (f"{label}: most universal {universal}, largest shortfall {shortfall[universal]:.2f} pp "
            f"({verdict} the {PERSONALISATION_MARGIN_PP:.0f} pp of section 4)")


def bests_line(table: dict[str, dict[str, float]]) -> str:
    _, best, _ = closest_to_universal(table, SWEEP_USERS)
    return ", ".join(f"{u} {b[0]} ({b[1]:+.2f} %)" for u, b in best.items())


def mean_table(tables: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    return {p: {u: sum(t[p][u] for t in tables) / len(tables) for u in SWEEP_USERS} for p in tables[0]}


def pooled_lines(grid_label: str, grid_tables: list[dict[str, dict[str, float]]],
                 union_tables: list[dict[str, dict[str, float]]]) -> list[str]:
    """``describe`` of the seeds' mean table on a grid (named ``grid_label``) and on the union grid, and
    the users' bests on the union grid."""
    pooled = mean_table(union_tables)
    return [describe(grid_label, mean_table(grid_tables)), describe("union grid".ljust(len(grid_label)), pooled),
            "bests on the union grid: " + bests_line(pooled)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="validate_sim.py --json files with section 4")
    add_run_arguments(parser, "sweep_bracket")
    args = parser.parse_args(argv)
    records = load_records(parser, args.files)
    seeds = [seed for _, seed, _ in records]
    extra = extra_grid()
    checkpoint, stored, path = open_checkpoint(parser, args, "sweep_bracket")
    t0 = time.perf_counter()
    recorded_tables, union_tables = [], []
    try:
        for file, seed, recorded in records:
            tasks = plan(seed, extra)
            reused, to_run = reused_results(tasks, stored, seed)
            print(f"seed {seed} ({file.name}): {len(to_run)} runs to do, {len(reused)} reused from {path}", flush=True)
            done = run_all(to_run, args.workers, seed, checkpoint, reused)
            rec_table, union = merge(file, recorded, unprefixed(done), extra)
            recorded_tables.append(rec_table)
            union_tables.append(union)
            print(f"  zero runs reproduce the file's to the bit ({len(SWEEP_USERS)} users)")
            print("  " + f"{'extra profile':<20}" + "".join(f"{u:>7}" for u in SWEEP_USERS))
            for p in extra:
                print("  " + f"{p['name']:<20}" + "".join(f"{union[p['name']][u]:7.2f}" for u in SWEEP_USERS))
            print("  " + describe("recorded grid", rec_table))
            print("  " + describe("union grid   ", union))
            print("  bests on the union grid: " + bests_line(union), flush=True)
    finally:
        checkpoint.close()
    if len(records) > 1:
        print(f"pooled over seeds {', '.join(map(str, seeds))} (mean table):")
        for line in pooled_lines("recorded grid", recorded_tables, union_tables):
            print("  " + line)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
