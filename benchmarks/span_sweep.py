"""Section 5b's stairs sweep for one user, with the effort reduction split by the kind of terrain span.

``validate_sim.py`` section 5b reads each timing profile's effort over the whole stairs terrain: up one
flight, a landing, down the next, level ground between laps. This script runs the same rollouts (the
zero-torque run and every profile of ``validate_sim.sweep_grid``, ``SWEEP_RUN_S`` s each from the
seed that section uses for ``--seed``) and averages the gross metabolic rate over the last
``SWEEP_WINDOW_S`` s separately for each kind of span (``info["terrain"]``: ``stairs_up``,
``stairs_down``, ``flat``) and for all of them. It prints each profile's reduction against the
zero-torque run, per kind of span (%; the ranking is the same for net and gross rates, since every run
shares the zero run's resting rate), and the best profile of each column. With several ``--seeds``
it prints each seed's table and then their mean, cell by cell, with its best per column. A
diagnostic, not a check; a run that falls is reported and left out (of the mean too).

    python benchmarks/span_sweep.py                     # P1, stairs, seed 0 (2.5 min wall on 2 workers)
    python benchmarks/span_sweep.py --seeds 0,1,2       # three seeds and their mean (8 min)
    python benchmarks/span_sweep.py --seeds 1 --terrain course
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_sim import (  # noqa: E402  (imports no MuJoCo)
    SWEEP_RUN_S,
    SWEEP_WINDOW_S,
    make_controller,
    steps_for,
    sweep_grid,
    task_seed,
)

ALL = "all"
"""Column of the whole window, every span together."""


def span_means(task: tuple[str, str, str, dict[str, Any], int]) -> tuple[str, dict[str, float] | None]:
    """Mean gross metabolic rate (W/kg) over the window, per span label and over ``ALL``, of one run
    ``(profile name, user, terrain, controller spec, seed)``; None if the walker fell."""
    import numpy as np

    from olive_bench.sim.simulator import ExoSimulator

    name, user, terrain, spec, seed = task
    sim = ExoSimulator(user, terrain)
    ctrl = make_controller(spec, float(sim.user.mass_kg), float(sim.device.torque_limit_nm))
    ctrl.reset(0)
    out = sim.reset(np.random.default_rng([seed, 0]))  # session 0 of validate_sim.rollout
    n = steps_for(SWEEP_RUN_S)
    first = n - steps_for(SWEEP_WINDOW_S)
    sums: dict[str, list[float]] = {}
    for k in range(n):
        out = sim.step(ctrl(out))
        if out.fall:
            return name, None
        if k >= first:
            s = sums.setdefault(out.terrain, [0.0, 0.0])
            s[0] += out.metabolic_rate
            s[1] += 1.0
    means = {label: s[0] / s[1] for label, s in sums.items()}
    means[ALL] = sum(s[0] for s in sums.values()) / sum(s[1] for s in sums.values())
    return name, means


def print_table(title: str, table: dict[str, dict[str, float] | None], labels: list[str]) -> None:
    """Print ``table`` (profile -> reduction per label, fraction; None for a fall) and each column's best."""
    print(f"{title}\n{'profile':24s} " + " ".join(f"{label:>11s}" for label in labels) +
          "   (gross metabolic reduction against zero torque, %)")
    for name, row in table.items():
        cells = "fell" if row is None else " ".join(f"{100 * row[lb]:+11.2f}" for lb in labels)
        print(f"{name:24s} {cells}")
    for label in labels:
        scored = {n: r[label] for n, r in table.items() if r is not None and label in r}
        best = max(scored, key=scored.__getitem__)
        print(f"best on {label:11s}: {best} ({100 * scored[best]:+.2f} %)")


def reductions(results: dict[str, dict[str, float] | None]) -> dict[str, dict[str, float] | None]:
    """Each profile's reduction (fraction) per span label against the ``zero`` run of ``results``."""
    zero = results["zero"]
    if zero is None:
        raise SystemExit("the zero-torque run fell: no reference, no figures")
    return {name: None if means is None else {lb: 1.0 - means[lb] / zero[lb] for lb in zero if lb in means}
            for name, means in results.items() if name != "zero"}


def parse_seeds(parser: argparse.ArgumentParser, text: str) -> list[int]:
    """The comma-separated integers of a ``--seeds`` value; exits through ``parser`` if there are none or
    one is not an integer."""
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        parser.error(f"--seeds takes comma-separated integers; got {text!r}")
    if not seeds:
        parser.error(f"--seeds names no seed; got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> None:
    from olive_bench.specs import terrain_names, user_names

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--user", default="P1", choices=user_names())
    parser.add_argument("--terrain", default="stairs", choices=terrain_names())
    parser.add_argument("--seeds", default="0", help="comma-separated validate_sim.py --seed values (default 0)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be at least 1; got {args.workers}")
    seeds = parse_seeds(parser, args.seeds)
    profiles = [("zero", {"kind": "zero"})] + [(p["name"], {"kind": "timing", **p}) for p in sweep_grid("limit")]
    tables = []
    labels: list[str] = []
    for base in seeds:
        seed = task_seed(base, f"sweep/{args.terrain}/{args.user}")  # section 5b's key on stairs
        tasks = [(name, args.user, args.terrain, spec, seed) for name, spec in profiles]
        print(f"{args.user} on {args.terrain}, {SWEEP_RUN_S:.0f} s per run, window the last {SWEEP_WINDOW_S:.0f} s, "
              f"validate_sim --seed {base}; {len(tasks)} runs on {args.workers} workers", flush=True)
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            table = reductions(dict(pool.map(span_means, tasks)))
        labels = [ALL] + sorted({lb for row in table.values() if row for lb in row} - {ALL})
        print_table(f"seed {base}", table, labels)
        tables.append(table)
    if len(tables) > 1:
        mean: dict[str, dict[str, float] | None] = {}
        for name in tables[0]:
            rows = [t[name] for t in tables]
            mean[name] = None if any(r is None for r in rows) else {
                lb: sum(r[lb] for r in rows) / len(rows) for lb in labels if all(lb in r for r in rows)}
        print_table(f"mean of seeds {', '.join(map(str, seeds))}", mean, labels)

if __name__ == "__main__":
    main()
