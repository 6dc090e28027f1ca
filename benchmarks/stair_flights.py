"""How much one stairs run moves when the walk changes a little, and which spans move it.

For each user and ``validate_sim.py --seed``, this runs the two runs of section 5b's noise reference on a
terrain (default stairs): the zero-torque run and the dither run (seeded random torque within
``validate_sim.DITHER_FRACTION`` of the limit), both from the seed section 5b gives that user
(``task_seed(seed, "sweep/<terrain>/<user>")``), ``SWEEP_RUN_S`` s each. It prints:

* each run's mean gross metabolic rate over the last ``SWEEP_WINDOW_S`` s (W/kg) and the dither run's
  apparent reduction against the zero run (%; what section 5b calls the noise reference);
* per kind of span (``info["terrain"]``: ``stairs_up``, ``stairs_down``, ``flat``, ...), the lowest and
  highest mean rate of a whole span walked in either run (spans shorter than ``MIN_SPAN_S`` or cut by the
  run's start or end are left out): a flight that costs far more than the others is a stumble, a foot
  against a riser or a re-planned footfall, and where the noise comes from;
* the mean absolute apparent reduction over every user and seed.

A diagnostic, not a check.

    python benchmarks/stair_flights.py                         # nine users, seed 0 (2 min wall)
    python benchmarks/stair_flights.py --seeds 0,1,2 --users P1,P6
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from guide_catch import comma_names  # (chooses the GL backend before MuJoCo loads)
from span_sweep import parse_seeds
from validate_sim import (
    DITHER_FRACTION,
    SWEEP_RUN_S,
    SWEEP_WINDOW_S,
    make_controller,
    reduction_pct,
    steps_for,
    task_seed,
)

from olive_bench.specs import terrain_names, user_names

RUNS = ("zero", "dither")
MIN_SPAN_S = 2.0
"""Whole spans shorter than this (s) are left out of the per-span ranges."""


def run(task: tuple[str, str, str, int]) -> tuple[tuple[str, str, str, int], tuple[float, list[tuple[str, float]], bool]]:
    """One run ``(user, terrain, "zero" or "dither", validate_sim seed)``: its mean gross metabolic rate
    over the window (W/kg), the (label, mean rate W/kg) of each whole span of at least ``MIN_SPAN_S``, and
    whether it fell (the run stops there)."""
    import numpy as np

    from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator

    user, terrain, kind, base = task
    seed = task_seed(base, f"sweep/{terrain}/{user}")
    sim = ExoSimulator(user, terrain)
    spec = {"kind": "random", "seed": seed, "amplitude": DITHER_FRACTION} if kind == "dither" else {"kind": "zero"}
    ctrl = make_controller(spec, float(sim.user.mass_kg), float(sim.device.torque_limit_nm))
    ctrl.reset(0)
    out = sim.reset(np.random.default_rng([seed, 0]))  # session 0 of validate_sim.rollout
    n = steps_for(SWEEP_RUN_S)
    first = n - steps_for(SWEEP_WINDOW_S)
    window = 0.0
    spans: list[list] = []  # [label, summed rate, periods]
    fell = False
    for k in range(n):
        out = sim.step(ctrl(out))
        if out.fall:
            fell = True
            break
        if k >= first:
            window += out.metabolic_rate
        if not spans or spans[-1][0] != out.terrain:
            spans.append([out.terrain, 0.0, 0])
        spans[-1][1] += out.metabolic_rate
        spans[-1][2] += 1
    whole = spans[1:-1]  # the first and last spans are cut by the run's start and end
    kept = [(label, total / count) for label, total, count in whole if count * CONTROL_PERIOD_S >= MIN_SPAN_S]
    return task, (window / max(n - first, 1), kept, fell)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", default="", help="comma-separated users (default all nine)")
    parser.add_argument("--terrain", default="stairs", choices=terrain_names())
    parser.add_argument("--seeds", default="0", help="comma-separated validate_sim.py --seed values (default 0)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    args = parser.parse_args(argv)
    users = comma_names(args.users, list(user_names()), "user")
    if args.workers < 1:
        parser.error(f"--workers must be at least 1; got {args.workers}")
    seeds = parse_seeds(parser, args.seeds)
    tasks = [(u, args.terrain, kind, s) for s in seeds for u in users for kind in RUNS]
    print(f"{args.terrain}, {SWEEP_RUN_S:.0f} s per run, window the last {SWEEP_WINDOW_S:.0f} s; zero torque "
          f"and a {100 * DITHER_FRACTION:.0f} % dither from section 5b's seed; {len(tasks)} runs on "
          f"{args.workers} workers", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = dict(pool.map(run, tasks))
    noise = []
    for s in seeds:
        print(f"seed {s}")
        for u in users:
            (z, z_spans, z_fell), (d, d_spans, d_fell) = (results[(u, args.terrain, k, s)] for k in RUNS)
            labels = sorted({lb for lb, _ in z_spans + d_spans})
            ranges = "; ".join(
                f"{lb} {min(r for b, r in z_spans + d_spans if b == lb):.2f}-"
                f"{max(r for b, r in z_spans + d_spans if b == lb):.2f}" for lb in labels)
            fell = f"  FELL ({'zero' if z_fell else ''}{' dither' if d_fell else ''})" if z_fell or d_fell else ""
            apparent = reduction_pct(z, d)
            if not (z_fell or d_fell):
                noise.append(abs(apparent))
            print(f"  {u:12s} zero {z:.3f}  dither {d:.3f} W/kg  apparent {apparent:+6.2f} %   whole spans (W/kg): "
                  f"{ranges}{fell}")
    if noise:
        print(f"mean absolute apparent reduction over {len(noise)} user-seed pairs: {sum(noise) / len(noise):.2f} %")


if __name__ == "__main__":
    main()
