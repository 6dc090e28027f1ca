#!/usr/bin/env python
"""Which user traits move the best assistance profile: section 4's sweep on variants of one user.

Section 4 asks whether the best timing profile differs between the users P1-P6 by more than 2 pp; on the
union grid of ``sweep_bracket.py`` one profile comes within about 1 pp of every user's best. This script
measures which of a user's traits would have to differ for the best profile to move. It takes one user
(default P1, flat ground), changes one trait at a time (``VARIANTS``: the swing timing, the stance
fraction and the cadence, each beyond the P1-P6 range in both directions), and runs for each variant the
zero-torque run and every profile of section 4's grid plus ``sweep_bracket.EXTRA_PROFILES`` (130 s each,
section 4's seed for that user, ``validate_sim``'s controlled-run task with a ``gait`` change; each variant practises its own motor memory
first). It prints, per variant, its zero-torque net metabolic rate (a variant far above the user's own walks
another gait, and its table says little about assistance timing), its best profile and reduction, and what
the unchanged user's best profile and the most universal profile of the union grid on P1-P6 (``B2 +0.75 40-55-90``, measured on seeds 0-4)
fall short of it (pp). A variant whose shortfalls exceed 2 pp is one whose difference section 4 would see.

Finished runs go to a checkpoint (``--checkpoint``) that the same command reuses, so an interrupted run
loses no finished run. A measurement, not a check.

    python benchmarks/trait_sensitivity.py                 # P1: 7 variants x 33 runs, about 15 min on 2 workers
    python benchmarks/trait_sensitivity.py --variants swing_timing=-0.06,swing_timing=+0.06
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sweep_bracket import add_run_arguments, extra_grid, open_checkpoint
from validate_sim import (
    SWEEP_RUN_S,
    SWEEP_WINDOW_S,
    reused_results,
    run_all,
    sweep_grid,
    sweep_run_tasks,
    sweep_table,
    task_seed,
)

TRAITS = ("swing_timing", "stance_fraction", "cadence_spm")
"""The gait traits a variant may change (``olive_bench.specs.GaitTraits``)."""
VARIANTS: tuple[tuple[str, float], ...] = (
    ("swing_timing", -0.06), ("swing_timing", +0.06),
    ("stance_fraction", 0.57), ("stance_fraction", 0.63),
    ("cadence_spm", 104.0), ("cadence_spm", 128.0),
)
"""Default variants (trait, value); P1-P6 span swing timing -0.04 to +0.04, stance fraction 0.58-0.62 and
cadence 104-124 steps/min. Speed stays the user's, so a cadence change is also a step-length change."""
UNIVERSAL = "B2 +0.75 40-55-90"
"""The union grid's most universal profile on P1-P6 (``sweep_bracket.py`` on seeds 0-4)."""
BASE = "as specified"


def parse_variants(text: str) -> list[tuple[str, float]]:
    """``trait=value,trait=value`` into (trait, value) pairs, with errors that name the valid traits."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        trait, sep, value = item.partition("=")
        if not sep or trait not in TRAITS:
            raise argparse.ArgumentTypeError(f"{item!r}: expected trait=value with trait one of {', '.join(TRAITS)}")
        try:
            out.append((trait, float(value)))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{item!r}: {value!r} is not a number") from None
    if not out:
        raise argparse.ArgumentTypeError("no variants given")
    return out


def variant_label(variant: tuple[str, float] | None) -> str:
    return BASE if variant is None else f"{variant[0]}={variant[1]:g}"


def plan(user: str, variants: list[tuple[str, float] | None], grid: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Section 4's controlled-run tasks, the zero run and ``grid``, for each variant of ``user`` (its ``gait``
    change; none for the user as specified), all from section 4's seed for ``user``; keys
    ``<variant label>/sweep/flat/<user>/<profile>``."""
    seed = task_seed(0, f"sweep/flat/{user}")
    return [task for v in variants
            for task in sweep_run_tasks("flat", user, grid, seed, f"{variant_label(v)}/", {v[0]: v[1]} if v else None)]


def variant_results(done: dict[str, dict[str, Any]], label: str) -> dict[str, dict[str, Any]]:
    """One variant's results under section 4's own keys (``sweep/flat/<user>/<profile>``)."""
    prefix = f"{label}/"
    return {k[len(prefix):]: v for k, v in done.items() if k.startswith(prefix)}


def summary_lines(tables: dict[str, dict[str, float]], zero_rates: dict[str, float]) -> list[str]:
    """Per variant: its zero-torque net metabolic rate (W/kg; a variant far above the user's own walks
    another gait), its best profile, and what the base user's best and ``UNIVERSAL`` fall short of it."""
    base = tables[BASE]
    base_best = max(base, key=base.get)
    header = (f"{'variant':<24}{'zero W/kg':>10}  {'best profile':<22}{'reduction %':>12}{'base best short pp':>20}"
              f"{'universal short pp':>20}")
    lines = [header]
    for label, table in tables.items():
        if any(math.isnan(v) for v in table.values()):
            lines.append(f"{label:<24}a run failed")
            continue
        best = max(table, key=table.get)
        lines.append(f"{label:<24}{zero_rates.get(label, math.nan):10.3f}  {best:<22}{table[best]:12.2f}"
                     f"{table[best] - table[base_best]:20.2f}{table[best] - table.get(UNIVERSAL, math.nan):20.2f}")
    lines.append(f"base best: {base_best}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--user", default="P1", help="the user whose traits are varied (default P1)")
    parser.add_argument("--variants", type=parse_variants, default=list(VARIANTS),
                        help=f"comma-separated trait=value (traits: {', '.join(TRAITS)}); default: {len(VARIANTS)} "
                             "variants of swing timing, stance fraction and cadence")
    add_run_arguments(parser, "trait_sensitivity")
    args = parser.parse_args(argv)
    from olive_bench.specs import user_names

    if args.user not in user_names():
        parser.error(f"unknown user {args.user!r}; valid: {', '.join(user_names())}")
    grid = sweep_grid("limit") + extra_grid()
    names = [p["name"] for p in grid]
    variants: list[tuple[str, float] | None] = [None, *args.variants]
    checkpoint, stored, path = open_checkpoint(parser, args, "trait_sensitivity")
    tasks = plan(args.user, variants, grid)
    reused, to_run = reused_results(tasks, stored, 0)
    print(f"{args.user} on flat ground, {len(variants)} variants x {len(names) + 1} runs: {len(to_run)} to do, "
          f"{len(reused)} reused from {path}", flush=True)
    t0 = time.perf_counter()
    try:
        done = run_all(to_run, args.workers, 0, checkpoint, reused)
    finally:
        checkpoint.close()
    per_variant = {variant_label(v): variant_results(done, variant_label(v)) for v in variants}
    tables = {label: {name: row[args.user] for name, row in sweep_table(res, "flat", (args.user,), grid).items()}
              for label, res in per_variant.items()}
    falls = {label: sum(r.get("falls", 0) for r in res.values()) for label, res in per_variant.items()}
    print(f"net metabolic reduction against each variant's own zero-torque run (%), {SWEEP_RUN_S:.0f} s runs, "
          f"the last {SWEEP_WINDOW_S:.0f} s; falls per variant: " + ", ".join(f"{k} {v}" for k, v in falls.items()))
    zero_rates = {label: res.get(f"sweep/flat/{args.user}/zero", {}).get("net_metabolic_w_per_kg", math.nan)
                  for label, res in per_variant.items()}
    for line in summary_lines(tables, zero_rates):
        print("  " + line)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
