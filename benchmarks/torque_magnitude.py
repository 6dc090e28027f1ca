#!/usr/bin/env python
"""Whether a user has an optimal assistance magnitude below the device's limit: timing profiles at several peaks.

Section 4 varies mostly timing; people's optimal *magnitudes* are reported to vary more than their timings
(README, the personalisation discussion). This script runs, for P1-P6 on flat ground with section 4's tasks
and seed (``validate_sim.run_task``, 130 s, the reduction over the last 120 s against the same user's
zero-torque run), chosen timing profiles of ``sweep_bracket.EXTRA_PROFILES`` (default B2 40-55-90 and B7
25-50-75) at several peak torques (fractions of the device's limit, default 0.25, 0.5, 0.75 and 1.0). It
prints each user's reduction per timing and peak, and the peak at which each user's reduction is largest.
If every user's best is at the limit, the simulated users do not differ in how much help suits them.

Finished runs go to a checkpoint (``--checkpoint``) that the same command reuses. A measurement, not a check.

    python benchmarks/torque_magnitude.py                       # 54 runs, about 3 min on 2 workers
    python benchmarks/torque_magnitude.py --profiles B1,B3 --peaks 0.6,0.8,1.0 --seed 1
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sweep_bracket import EXTRA_PROFILES, add_run_arguments, open_checkpoint, plan, unprefixed
from validate_sim import (
    PEAK_KEY,
    SWEEP_RUN_S,
    SWEEP_USERS,
    SWEEP_WINDOW_S,
    reused_results,
    run_all,
    sweep_table,
)

PROFILE_TIMINGS = {label: (onset, peak, end) for label, onset, peak, end in EXTRA_PROFILES}
"""Timing (onset, peak, end; fractions of the cycle) of each profile label this script accepts."""


def parse_peaks(text: str) -> list[float]:
    try:
        peaks = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, e.g. 0.5,1.0") from None
    if not peaks or any(not 0.0 < p <= 1.0 for p in peaks):
        raise argparse.ArgumentTypeError(f"{text!r}: peaks are fractions of the device's limit, in (0, 1]")
    return peaks


def parse_profiles(text: str) -> list[str]:
    labels = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in labels if s not in PROFILE_TIMINGS]
    if bad or not labels:
        raise argparse.ArgumentTypeError(f"unknown profile(s) {bad or text!r}; valid: {', '.join(PROFILE_TIMINGS)}")
    return labels


def grid(labels: list[str], peaks: list[float]) -> list[dict[str, Any]]:
    """Every (timing, peak) pair as a section-4 timing profile, named like ``validate_sim.sweep_grid``'s."""
    out = []
    for label in labels:
        onset, peak, end = PROFILE_TIMINGS[label]
        for frac in peaks:
            name = f"{label} {frac:+.2f} {onset * 100:02.0f}-{peak * 100:02.0f}-{end * 100:02.0f}"
            out.append({"name": name, "label": label, "family": "B", "onset": onset, "peak": peak, "end": end,
                        PEAK_KEY["limit"]: frac})
    return out


def report(table: dict[str, dict[str, float]], profiles: list[dict[str, Any]], labels: list[str],
           peaks: list[float]) -> list[str]:
    """Lines: per timing, each user's reduction (%) at each peak, and the peak of each user's largest one."""
    lines = []
    for label in labels:
        rows = [p for p in profiles if p["label"] == label]
        lines.append(f"{rows[0]['name'].split(' ', 2)[2]} ({label}): reduction % at peak (fraction of the limit)")
        lines.append(f"  {'user':<6}" + "".join(f"{f:>8.2f}" for f in peaks) + f"{'best at':>10}")
        for user in SWEEP_USERS:
            values = [table[p["name"]][user] for p in rows]
            best = peaks[max(range(len(values)), key=values.__getitem__)]
            lines.append(f"  {user:<6}" + "".join(f"{v:8.2f}" for v in values) + f"{best:10.2f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profiles", type=parse_profiles, default=["B2", "B7"],
                        help=f"comma-separated timing labels of sweep_bracket's profiles ({', '.join(PROFILE_TIMINGS)}); "
                             "default B2,B7")
    parser.add_argument("--peaks", type=parse_peaks, default=[0.25, 0.5, 0.75, 1.0],
                        help="comma-separated peak torques, fractions of the device's limit (default 0.25,0.5,0.75,1)")
    parser.add_argument("--seed", type=int, default=0, help="section 4's base seed (default 0)")
    add_run_arguments(parser, "torque_magnitude")
    args = parser.parse_args(argv)
    profiles = grid(args.profiles, args.peaks)
    tasks = plan(args.seed, profiles)
    checkpoint, stored, path = open_checkpoint(parser, args, "torque_magnitude")
    reused, to_run = reused_results(tasks, stored, args.seed)
    print(f"P1-P6 on flat ground, seed {args.seed}: {len(to_run)} runs to do, {len(reused)} reused from {path}",
          flush=True)
    t0 = time.perf_counter()
    try:
        done = run_all(to_run, args.workers, args.seed, checkpoint, reused)
    finally:
        checkpoint.close()
    table = sweep_table(unprefixed(done), "flat", SWEEP_USERS, profiles)
    print(f"net metabolic reduction against the same user's zero-torque run, {SWEEP_RUN_S:.0f} s runs, "
          f"the last {SWEEP_WINDOW_S:.0f} s")
    for line in report(table, profiles, args.profiles, args.peaks):
        print("  " + line)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
