#!/usr/bin/env python
"""Pool the personalisation sweeps (sections 4 and 5b) of several ``validate_sim.py --json`` files, one per seed.

A single sweep's check compares maxima over 24 noisy runs: each user's own best is the highest of 24
values, each of which moves by about the noise reference between seeds. This script asks the same
question with that noise reduced or held out:

* **pooled**: the reduction table averaged over the files (profile x user, %), then each user's best,
  the profile closest to universal and its largest shortfall (pp), as in section 4;
* **held out**: for each file in turn, each user's best and the most universal profile are chosen on
  that file and scored on the mean of the others: the largest shortfall there (pp) is what choosing a
  personal profile over a universal one gains on runs that did not pick them.

Over the files that hold section 5b (P1's sweep on stairs, ``--sections 5`` or ``4,5``), the same is done
for its check, that terrain changes P1's best profile (P1's flat column from the 5b figure, or, in
files written before it recorded one, from the same file's section 4):

* **pooled**: P1's best on the mean flat column and on the mean stairs table, and what P1's flat best
  loses on stairs against the stairs best (pp; zero where the two bests are the same profile);
* **held out**: both bests chosen on one file, scored on the mean stairs table of the others.

Each part needs two files that hold it. The files must come from the same grid (``--sweep-torque``)
and differ in ``--seed``. Reads only; runs nothing. Example::

    python benchmarks/validate_sim.py --sections 4,5 --seed 0 --json s0.json   # sections 4 and 5b
    python benchmarks/validate_sim.py --sections 4,5 --seed 1 --json s1.json
    python benchmarks/validate_sim.py --sections 5 --seed 2 --json s2.json     # 5b only
    python benchmarks/sweep_seeds.py s0.json s1.json s2.json   # section 4 over seeds 0-1, 5b over 0-2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_sim import (PERSONALISATION_MARGIN_PP, bests_record, closest_to_universal, format_bests,
                          format_slowed, has_nan)

Table = dict[str, dict[str, float]]


Sweep = tuple[Table, str, list[dict] | None, Table | None]
"""Section 4 of one file: the reduction table, its torque unit, its slowed runs and its cost-of-transport
reduction table (profile -> user -> %; None in files written before it was recorded)."""
Column = dict[str, float]
"""P1's reduction per profile (%)."""


def load_record(path: Path) -> tuple[int, Sweep | None, tuple[Column, Column] | None]:
    """One ``validate_sim.py --json`` file, read once: its seed; its flat sweep (section 4: the reduction
    table, profile -> user -> %, its torque unit and its slowed runs, ``validate_sim.SLOWED_RUN_FRACTION``,
    None in files written before they were recorded), or None; and P1's flat and stairs columns of
    section 5b, or None (also where a file written before 5b recorded its flat column has no section 4
    with P1 to take it from)."""
    try:
        data = json.loads(path.read_text())
        seed = int(data["arguments"]["seed"])
        fig4, fig5b = data["figures"].get("4_personalisation"), data["figures"].get("5b_stairs")
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SystemExit(f"{path}: not a validate_sim.py --json file ({exc!r})")
    sweep = None
    if fig4 and "reduction_pct" in fig4:
        sweep = (fig4["reduction_pct"], fig4.get("torque_unit", "per-kg"), fig4.get("slowed_runs"),
                 fig4.get("cost_of_transport_reduction_pct"))
    stairs = None
    if fig5b and "reduction_pct" in fig5b:
        flat = fig5b.get("flat_reduction_pct")
        if flat is None and sweep is not None and all("P1" in row for row in sweep[0].values()):
            flat = {p: row["P1"] for p, row in sweep[0].items()}
        if flat is not None:
            stairs = ({p: float(v) for p, v in flat.items()}, {p: float(v) for p, v in fig5b["reduction_pct"].items()})
    return seed, sweep, stairs


def mean_column(columns: list[Column]) -> Column:
    """Profile-wise mean of columns with the same profiles."""
    return {p: sum(c[p] for c in columns) / len(columns) for p in columns[0]}


def stairs_gap(flat: Column, stairs: Column) -> tuple[str, str, float]:
    """P1's best profile on ``flat`` and on ``stairs`` (profile -> %), and what the flat best loses on
    stairs against the stairs best (pp, >= 0)."""
    b_flat, b_stairs = max(flat, key=flat.get), max(stairs, key=stairs.get)
    return b_flat, b_stairs, stairs[b_stairs] - stairs[b_flat]


def print_stairs_pooling(seeds: list[int], flats: list[Column], stairs: list[Column]) -> None:
    """Section 5b per seed, pooled and held out (``flats``: P1's flat column per file)."""
    print(f"{len(seeds)} P1 sweeps on stairs (section 5b), seeds {', '.join(map(str, seeds))}")
    for seed, fl, st in zip(seeds, flats, stairs):
        b_fl, b_st, gap = stairs_gap(fl, st)
        print(f"  seed {seed}: P1 flat best {b_fl}, stairs best {b_st} ({st[b_st]:+.2f} %); the flat best "
              f"on stairs {st[b_fl]:+.2f} % ({gap:.2f} pp behind)")
    fl, st = mean_column(flats), mean_column(stairs)
    b_fl, b_st, gap = stairs_gap(fl, st)
    print(f"5b pooled (mean of {len(flats)}): P1 flat best {b_fl} ({fl[b_fl]:+.2f} %), stairs best {b_st} "
          f"({st[b_st]:+.2f} %): {'different' if b_fl != b_st else 'the same'}; the flat best on stairs "
          f"{st[b_fl]:+.2f} % ({gap:.2f} pp behind)")
    for i, seed in enumerate(seeds):
        rest = mean_column([c for j, c in enumerate(stairs) if j != i])
        b_fl, b_st, _ = stairs_gap(flats[i], stairs[i])
        print(f"5b held out: chosen on seed {seed} (flat {b_fl}, stairs {b_st}), scored on the others' stairs: "
              f"the stairs pick {rest[b_st] - rest[b_fl]:+.2f} pp against the flat pick")


def mean_table(tables: list[Table]) -> Table:
    """Cell-wise mean of tables with the same profiles and users."""
    return {p: {u: sum(t[p][u] for t in tables) / len(tables) for u in tables[0][p]} for p in tables[0]}


def seed_spread(tables: list[Table]) -> tuple[float, float]:
    """Seed-to-seed standard deviation of one cell (pp, sample sd over the tables): its mean and its
    largest value over the cells."""
    sds = []
    for p in tables[0]:
        for u in tables[0][p]:
            values = [t[p][u] for t in tables]
            mean = sum(values) / len(values)
            sds.append(math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)))
    return sum(sds) / len(sds), max(sds)


def universal(table: Table, users: tuple[str, ...]) -> tuple[str, dict[str, tuple[str, float]], float]:
    """The profile whose largest shortfall from a user's own best is smallest, the bests, that shortfall."""
    name, best, shortfall = closest_to_universal(table, users)
    return name, best, shortfall[name]


def held_out_shortfall(pick: Table, score: Table, users: tuple[str, ...]) -> tuple[str, dict[str, float]]:
    """Universal profile and users' bests chosen on ``pick``; each user's shortfall (pp) on ``score``."""
    name, best, _ = universal(pick, users)
    return name, {u: score[best[u][0]][u] - score[name][u] for u in users}


def pool_sweeps(parser: argparse.ArgumentParser, seeds: list[int], sweeps: list[Sweep]) -> None:
    """Section 4 per seed, pooled and held out (the module docstring)."""
    tables = [t for t, _, _, _ in sweeps]
    units = {u for _, u, _, _ in sweeps}
    if len(units) != 1:
        parser.error(f"the files use different sweep torque units: {sorted(units)}")
    if any(set(t) != set(tables[0]) or any(set(t[p]) != set(tables[0][p]) for p in t) for t in tables):
        parser.error("the files hold different profiles or users")
    users = tuple(next(iter(tables[0].values())))
    print(f"{len(tables)} sweeps, torque unit {units.pop()}, seeds {', '.join(map(str, seeds))}; users "
          f"{', '.join(users)}")
    for seed, table, (_, _, slowed, _) in zip(seeds, tables, sweeps):
        name, _, gap = universal(table, users)
        print(f"  seed {seed}: closest to universal {name}, largest shortfall {gap:.2f} pp; "
              f"{format_slowed(slowed, table, explain=False)}")
    sd_mean, sd_max = seed_spread(tables)
    print(f"  seed-to-seed sd of a cell: {sd_mean:.2f} pp on average, {sd_max:.2f} at most; standard error "
          f"of a pooled cell about {sd_mean / math.sqrt(len(tables)):.2f} pp")
    pooled = mean_table(tables)
    name, best, gap = universal(pooled, users)
    print(f"pooled (mean of {len(tables)}): closest to universal {name}, largest shortfall {gap:.2f} pp "
          f"({'>' if gap > PERSONALISATION_MARGIN_PP else '<='} {PERSONALISATION_MARGIN_PP:.0f} pp)")
    print("  bests: " + format_bests(bests_record(best)))
    slowed_cells = sorted({(r["user"], r["profile"]) for _, _, runs, _ in sweeps for r in runs or ()})
    if any(runs is None for _, _, runs, _ in sweeps):
        print("  pooled cells holding a slowed run: not known (some files do not record slowed runs)")
    else:
        print(f"  pooled cells holding a slowed run (validate_sim.SLOWED_RUN_FRACTION): "
              + (", ".join(f"{u} {p}" for u, p in slowed_cells) or "none"))
    cots = [cot for _, _, _, cot in sweeps]
    if any(cot is None or has_nan(cot) for cot in cots):
        print("  pooled as net cost of transport: not known (some files do not record the runs' speeds)")
    else:
        name, best, gap = universal(mean_table(cots), users)
        print(f"  pooled as net cost of transport (reported, not checked): closest to universal {name}, largest "
              f"shortfall {gap:.2f} pp; bests " + format_bests(bests_record(best)))
    for i, seed in enumerate(seeds):
        rest = mean_table([t for j, t in enumerate(tables) if j != i])
        name, gaps = held_out_shortfall(tables[i], rest, users)
        worst = max(gaps, key=gaps.get)
        print(f"held out: chosen on seed {seed} ({name} universal), scored on the others: largest shortfall "
              f"{gaps[worst]:.2f} pp ({worst}); per user "
              + ", ".join(f"{u} {g:+.2f}" for u, g in gaps.items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", type=Path, help="validate_sim.py --json files, one per seed")
    args = parser.parse_args(argv)
    if len(args.files) < 2:
        parser.error("give at least two files (one per seed)")
    loaded = [load_record(f) for f in args.files]
    seeds = [seed for seed, _, _ in loaded]
    if len(set(seeds)) != len(seeds):
        parser.error(f"the files must come from different seeds; got seeds {seeds}")
    with_sweep = [(seed, sweep) for seed, sweep, _ in loaded if sweep is not None]
    stairs = [(seed, st[0], st[1]) for seed, _, st in loaded if st is not None]
    with_sweep.sort(key=lambda item: item[0])
    stairs.sort(key=lambda item: item[0])
    if len(with_sweep) < 2 and len(stairs) < 2:
        parser.error("fewer than two of the files hold section 4, and fewer than two section 5b with P1's flat sweep")
    if len(with_sweep) >= 2:
        pool_sweeps(parser, [seed for seed, _ in with_sweep], [sweep for _, sweep in with_sweep])
    else:
        print(f"section 4: not pooled ({len(with_sweep)} of the files hold it)")
    if len(stairs) >= 2:
        if any(set(fl) != set(stairs[0][1]) or set(st) != set(fl) for _, fl, st in stairs):
            parser.error("the files' section 5b tables hold different profiles")
        print_stairs_pooling([s for s, _, _ in stairs], [fl for _, fl, _ in stairs], [st for _, _, st in stairs])
    elif stairs:
        print("5b: not pooled (only one file holds section 5b)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
