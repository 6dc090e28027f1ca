"""Where each swing foot lands against its plan, and what follows from it: walking speed and effort.

The gait planner re-anchors a footfall where the foot really landed (``GaitPlanner._reanchor``), and
plans the next step from there, so a foot that lands beyond its plan moves the whole plan forward by as
much. Nothing in the planner brings the walk back to the user's preferred speed. This script measures
how far the feet land from their plans and what the walk then costs. For each user it walks
``--seconds`` simulated seconds on a terrain (default flat) under zero torque, from one session seed,
and prints, over the walk after ``--settle`` seconds:

* the net metabolic rate (W/kg above basal), and the lowest and highest mean of its 10 s windows
  (``WINDOW_S``): a wide spread means the walk switches between gaits of different cost, and that is
  the noise of any effort figure read over a minute or two;
* the CoM's mean forward speed (m/s), and its ratio to the user's preferred speed (``speed_mps``);
* the landing shift (m): how far each re-anchored footfall moved, positive where the foot landed
  beyond its plan. It reports the mean, the standard deviation, and the share of footfalls with
  ``abs(shift)`` above ``BIG_SHIFT_M``. Footfalls within ``REANCHOR_THRESHOLD_M`` of their plan are
  not re-anchored and count as zero;
* the guide's vertical force RMS (% of body weight).

``--swing-timing`` puts each listed value of the gait trait ``swing_timing`` (the shift of the swing
knee's flexion peak, a fraction of the cycle) in place of the user's own, one run per value. A user
spec changed this way has no stored motor memory: the simulator practises one in process first, which
adds a few seconds per run. A diagnostic, not a check.

    python benchmarks/landing_shift.py                                   # P1-P6, flat, 70 s each
    python benchmarks/landing_shift.py --users P1 --swing-timing=-0.04,0,0.02,0.04
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from guide_catch import comma_names  # noqa: E402  (chooses the GL backend before MuJoCo loads)

import numpy as np  # noqa: E402

from olive_bench.sim.human import Footfall  # noqa: E402
from olive_bench.sim.model import GRAVITY_MPS2  # noqa: E402
from olive_bench.sim.physiology import BASAL_W_PER_KG  # noqa: E402
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator  # noqa: E402
from olive_bench.specs import load_user, terrain_names, user_names  # noqa: E402

PAPER_USERS = ("P1", "P2", "P3", "P4", "P5", "P6")
WINDOW_S = 10.0
"""Length of the windows whose mean net metabolic rate gives the spread (s)."""
BIG_SHIFT_M = 0.03
"""A landing shift beyond this (m, either way) is counted as a big one."""


@dataclasses.dataclass
class Walk:
    """What one walk measured (units in the module docstring)."""

    user: str
    terrain: str
    swing_timing: float
    seed: int
    net_w_per_kg: float
    window_low: float
    window_high: float
    speed_mps: float
    preferred_mps: float
    shift_mean_m: float
    shift_sd_m: float
    big_shift_share: float
    footfalls: int
    guide_vertical_rms_pct_bw: float
    falls: int
    shifts_m: list[float]
    """Every re-anchoring after the settling time, in order (m); the steps not in it landed on plan."""

    @property
    def speed_ratio(self) -> float:
        return self.speed_mps / self.preferred_mps


def moved_footfalls(before: list[tuple[object, float]], footfalls: list, lap_m: float = 0.0) -> list[float]:
    """Shifts (m) of the footfalls in ``before`` (each with its ``x`` before the step) still planned now.

    Within one control step the planner moves a footfall's ``x`` when it re-anchors it, and moves every
    footfall back by ``lap_m`` (m) when the walker is moved back one terrain lap (``GaitPlanner.shift``);
    footfalls planned anew are new objects. ``before`` holds its footfalls alive, so that no new one can
    take the ``id`` of an old one."""
    now = {id(f) for f in footfalls}
    moved = []
    for f, x0 in before:
        if id(f) in now:
            dx = f.x - (x0 - lap_m)
            if dx != 0.0:
                moved.append(dx)
    return moved


def walk(user: str, terrain: str, swing_timing: float | None, seconds: float, settle: float, seed: int,
         reanchor_observer: Callable[[Footfall, Footfall, float], None] | None = None) -> Walk:
    """One zero-torque walk; ``swing_timing`` None keeps the user's own; ``reanchor_observer`` goes to the
    planner (``GaitPlanner.reanchor_observer``)."""
    spec = load_user(user)
    if swing_timing is not None:
        spec = dataclasses.replace(spec, gait=dataclasses.replace(spec.gait, swing_timing=swing_timing))
    sim = ExoSimulator(spec, terrain)
    out = sim.reset(np.random.default_rng(seed))
    planner = sim.planner
    planner.reanchor_observer = reanchor_observer
    n, first = round(seconds / CONTROL_PERIOD_S), round(settle / CONTROL_PERIOD_S)
    net = np.empty(n - first)
    guide_z = np.empty(n - first)
    shifts: list[float] = []
    strikes = 0
    falls = 0
    x_start = x_end = float(out.com[0])
    zero = np.zeros(2)
    for k in range(n):
        before = [(f, f.x) for f in planner.footfalls]
        lap_before = sim.lap_offset
        out = sim.step(zero)
        if out.fall:  # restart the session: the walk's figures then cover both parts
            falls += 1
            out = sim.reset(np.random.default_rng([seed, falls]))
            x_start += float(out.com[0]) - x_end
        x_end = float(out.com[0])
        if k < first:
            x_start = x_end
            continue
        net[k - first] = out.metabolic_rate - BASAL_W_PER_KG
        guide_z[k - first] = out.guide_force[1]
        strikes += int(sum(out.heel_strike))
        shifts.extend(moved_footfalls(before, planner.footfalls, sim.lap_offset - lap_before))
    per_window = round(WINDOW_S / CONTROL_PERIOD_S)
    windows = net[: len(net) // per_window * per_window].reshape(-1, per_window).mean(axis=1)
    if not windows.size:
        windows = net[None].mean(axis=1)
    # a footfall not re-anchored landed within the threshold of its plan: it counts as a zero shift
    all_shifts = np.array(shifts + [0.0] * max(strikes - len(shifts), 0))
    walked_s = (n - first) * CONTROL_PERIOD_S
    weight_n = sim.user.mass_kg * GRAVITY_MPS2  # body weight without the device, as guide_catch.py and validate_sim.py
    return Walk(user=user, terrain=terrain, swing_timing=float(spec.gait.swing_timing), seed=seed,
                net_w_per_kg=float(net.mean()), window_low=float(windows.min()), window_high=float(windows.max()),
                speed_mps=(x_end - x_start) / walked_s, preferred_mps=float(spec.gait.speed_mps),
                shift_mean_m=float(all_shifts.mean()) if all_shifts.size else 0.0,
                shift_sd_m=float(all_shifts.std()) if all_shifts.size else 0.0,
                big_shift_share=float(np.mean(np.abs(all_shifts) > BIG_SHIFT_M)) if all_shifts.size else 0.0,
                footfalls=int(all_shifts.size),
                guide_vertical_rms_pct_bw=float(100 * np.sqrt(np.mean(guide_z ** 2)) / weight_n), falls=falls,
                shifts_m=[float(x) for x in shifts])


def _walk_task(task: tuple) -> Walk:
    return walk(*task)


def format_row(w: Walk) -> str:
    return (f"{w.user:<11} {w.swing_timing:+.2f}  {w.net_w_per_kg:6.3f}  {w.window_low:6.3f}-{w.window_high:<6.3f} "
            f"{w.speed_mps:6.3f} {w.speed_ratio:6.3f}  {100 * w.shift_mean_m:+6.1f}  {100 * w.shift_sd_m:6.1f}  "
            f"{100 * w.big_shift_share:4.0f}  {w.footfalls:5d}  {w.guide_vertical_rms_pct_bw:5.1f}  {w.falls:5d}")


HEADER = ("user        swing   net    10 s windows   speed  /pref   landing shift   >3cm  steps  guide  falls\n"
          "            timing  W/kg   W/kg           m/s            mean cm  sd cm  %             % BW")


def parse_timings(text: str | None) -> list[float | None]:
    """``--swing-timing`` values (each in [-0.1, 0.1]); [None] (the users' own) when not given."""
    if not text:
        return [None]
    try:
        values = [float(v) for v in text.split(",") if v]
    except ValueError as exc:
        raise SystemExit(f"--swing-timing takes comma-separated numbers, got {text!r}") from exc
    for v in values:
        if not -0.1 <= v <= 0.1:
            raise SystemExit(f"--swing-timing {v} is outside [-0.1, 0.1] (a fraction of the gait cycle)")
    return values or [None]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--users", default=",".join(PAPER_USERS), help="comma-separated users (default: P1-P6)")
    ap.add_argument("--terrain", default="flat", choices=terrain_names())
    ap.add_argument("--swing-timing", help="comma-separated swing_timing values in place of each user's own")
    ap.add_argument("--seconds", type=float, default=70.0, help="simulated seconds per walk (default 70)")
    ap.add_argument("--settle", type=float, default=10.0, help="walking before the figures start (s, default 10)")
    ap.add_argument("--seed", type=int, default=0, help="session seed (default 0)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    if args.settle < 0 or args.seconds <= args.settle + WINDOW_S or args.workers < 1:
        ap.error(f"--settle must be >= 0, --seconds more than --settle + {WINDOW_S:g} and --workers >= 1")
    users = comma_names(args.users, list(user_names()), "user")
    tasks = [(u, args.terrain, st, args.seconds, args.settle, args.seed)
             for u in users for st in parse_timings(args.swing_timing)]
    t0 = time.perf_counter()
    print(f"{args.terrain}, zero torque, {args.seconds:g} s per walk (figures after {args.settle:g} s), "
          f"seed {args.seed}, {len(tasks)} walks on {args.workers} workers")
    print(HEADER, flush=True)
    rows: list[Walk] = []
    with ProcessPoolExecutor(max_workers=min(args.workers, len(tasks))) as pool:
        for w in pool.map(_walk_task, tasks):
            rows.append(w)
            print(format_row(w), flush=True)
    print(f"{time.perf_counter() - t0:.0f} s wall")
    if args.json:
        arguments = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
        payload = {"command": " ".join(sys.argv), "arguments": arguments, "rows": [dataclasses.asdict(w) for w in rows]}
        args.json.write_text(json.dumps(payload, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
