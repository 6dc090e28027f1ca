#!/usr/bin/env python
"""Joint angles over the gait cycle of one simulated user, measured and planned, against DOMAIN.md.

A diagnostic for work on the simulated user's gait, not a check. One unassisted rollout (zero exo
torque; ``--settle`` s of walking, then ``--seconds`` s recorded) is binned by each leg's own gait
cycle (50 bins, both legs averaged, bin centres) for the hip, knee and ankle. The cycle runs from one
initial contact of the foot to the next, detected from its contact force as a gait lab does
(``--cycle contact``, the default, as in ``validate_sim.py`` section 1), or on the gait planner's own
clock from one planned heel strike to the next (``--cycle planner``):

* the measured angle (MuJoCo joint position) and the gait planner's set-point for it (deg; hip and
  knee flexion and ankle dorsiflexion positive);
* the events of DOMAIN.md section 1 (for example the knee's loading-response peak, the ankle's peak
  dorsiflexion): the extreme of the measured profile inside a search window of the cycle, with the
  planned profile's extreme in the same window and the normative band of value and timing.
  ``validate_sim.py`` checks two of these events (the hip's peaks); the others are reported only;
* a phase table every ``--every`` bins, with the human hip moment (Nm/kg, flexion positive).

A planner change that moves one event usually moves others: read the whole table. The user's motor
memory is practised again automatically when the planner's source changes (``memory_store``), so a
run after an edit measures the edited planner.

    python benchmarks/gait_phases.py                       # P1 on flat ground
    python benchmarks/gait_phases.py --user P4 --terrain slope --every 1
"""

from __future__ import annotations

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

import argparse
import json
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_sim import (
    HIP_EXTENSION_DEG,
    HIP_EXTENSION_PHASE,
    HIP_FLEXION_DEG,
    HIP_FLEXION_PHASE,
    N_BINS,
    contact_clock,
    leg_profiles,
    mean_speed,
    rollout,
)

JOINTS = ("hip", "knee", "ankle")


class GaitEvent(NamedTuple):
    """A normative joint-angle event of DOMAIN.md section 1 (deg; phase as a fraction of the cycle)."""

    label: str
    joint: int
    """Index into JOINTS."""
    kind: str
    """'max' or 'min' of the profile."""
    window: tuple[float, float]
    """Part of the cycle searched for the extreme."""
    value_deg: tuple[float, float]
    phase: tuple[float, float]


EVENTS = (
    GaitEvent("hip peak extension", 0, "min", (0.3, 0.75), HIP_EXTENSION_DEG, HIP_EXTENSION_PHASE),
    GaitEvent("hip peak flexion (swing)", 0, "max", (0.7, 1.0), HIP_FLEXION_DEG, HIP_FLEXION_PHASE),
    GaitEvent("knee loading-response peak", 1, "max", (0.0, 0.3), (15.0, 22.0), (0.12, 0.14)),
    GaitEvent("knee swing peak", 1, "max", (0.5, 1.0), (59.0, 65.0), (0.71, 0.76)),
    GaitEvent("ankle loading-response plantarflexion", 2, "min", (0.0, 0.2), (-6.0, -1.0), (0.05, 0.08)),
    GaitEvent("ankle peak dorsiflexion", 2, "max", (0.2, 0.55), (12.0, 17.0), (0.45, 0.48)),
    GaitEvent("ankle peak plantarflexion", 2, "min", (0.5, 0.8), (-20.0, -11.0), (0.62, 0.68)),
)


def bin_centres(bins: int = N_BINS) -> np.ndarray:
    """Phase (fraction of the cycle) at the centre of each of ``bins`` equal bins."""
    return (np.arange(bins) + 0.5) / bins


def joint_profiles(angle_rad: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Phase-averaged joint angles (3, N_BINS) (deg), both legs averaged, from per-step angles
    ``angle_rad`` (n, 2, 3) (rad) and each leg's gait phase ``phase`` (n, 2)."""
    deg = np.degrees(angle_rad)
    return np.array([np.nanmean(leg_profiles(deg[:, :, j], phase), axis=0) for j in range(3)])


def event_extreme(profile: np.ndarray, event: GaitEvent) -> tuple[float, float]:
    """Value (deg) and phase of the extreme of ``profile`` (N_BINS,) inside ``event.window``."""
    centres = bin_centres(profile.size)
    inside = np.flatnonzero((centres >= event.window[0]) & (centres < event.window[1]))
    values = profile[inside]
    k = int(np.nanargmax(values) if event.kind == "max" else np.nanargmin(values))
    return float(values[k]), float(centres[inside[k]])


def add_walk_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of one recorded walk: ``--user``, ``--terrain``, ``--settle``, ``--seconds``, ``--seed``."""
    from olive_bench.specs import terrain_names, user_names

    ap.add_argument("--user", default="P1", choices=user_names())
    ap.add_argument("--terrain", default="flat", choices=terrain_names())
    ap.add_argument("--settle", type=float, default=10.0, help="walking before recording (s, default 10)")
    ap.add_argument("--seconds", type=float, default=40.0, help="recorded walking (s, default 40)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the session (default 0)")


def main(argv: list[str] | None = None) -> int:
    from olive_bench.sim.simulator import CONTROL_PERIOD_S

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_walk_arguments(ap)
    ap.add_argument("--every", type=int, default=2, help="print every n-th phase bin (default 2)")
    ap.add_argument("--cycle", choices=("contact", "planner"), default="contact",
                    help="gait cycle: from foot contact (default, as a gait lab) or the planner's clock")
    ap.add_argument("--json", type=Path, help="also write the profiles and events as JSON here")
    args = ap.parse_args(argv)
    if args.settle < 0 or args.seconds <= 0 or args.every < 1:
        ap.error("--settle must be >= 0, --seconds > 0 and --every >= 1")

    t0 = time.perf_counter()
    r = rollout(args.user, args.terrain, {"kind": "zero"}, args.settle + args.seconds, args.seed, args.settle,
                record_loads=True)
    wall = time.perf_counter() - t0
    s = r.series
    clock = contact_clock(s["foot_load"], s["episode"], s["phase"], CONTROL_PERIOD_S)
    phase = clock["phase"] if args.cycle == "contact" else s["phase"]
    measured = joint_profiles(s["joint_angle"], phase)
    planned = joint_profiles(s["joint_angle_ref"], phase)
    moment = np.nanmean(leg_profiles(s["hip_torque"], phase), axis=0)
    speed = mean_speed(s["com_x"], s["episode"], CONTROL_PERIOD_S)

    print(f"{args.user} on {args.terrain}, zero torque: {args.settle:g} s settling, {args.seconds:g} s "
          f"recorded (seed {args.seed}; {wall:.0f} s wall); falls {r.falls}, speed {speed:.3f} m/s")
    print(f"gait cycle: {'foot contact' if args.cycle == 'contact' else 'the planner clock'}; from foot "
          f"contact: {clock['cycles']} cycles (left, right), foot-off at {100 * clock['stance_fraction']:.1f} %, "
          f"the foot lands at {100 * clock['planner_phase_at_contact']:+.1f} % of the planner's cycle")
    print(f"\n{'event (DOMAIN.md section 1)':40s} {'measured':>16s} {'planned':>16s}   normative")
    events = []
    for ev in EVENTS:
        v, ph = event_extreme(measured[ev.joint], ev)
        pv, pph = event_extreme(planned[ev.joint], ev)
        lo, hi = ev.value_deg
        print(f"{ev.label:40s} {v:+6.1f} deg @ {100 * ph:3.0f} % {pv:+6.1f} deg @ {100 * pph:3.0f} %   "
              f"{lo:+.0f} to {hi:+.0f} deg @ {100 * ev.phase[0]:.0f}-{100 * ev.phase[1]:.0f} %")
        events.append({"event": ev.label, "measured_deg": v, "measured_phase": ph, "planned_deg": pv,
                       "planned_phase": pph, "normative_deg": ev.value_deg, "normative_phase": ev.phase})

    print(f"\n{'phase':>5s}  " + "  ".join(f"{j + ' (plan)':>15s}" for j in JOINTS) + "  hip moment")
    mass, centres = r.mass_kg, bin_centres()
    for b in range(0, N_BINS, args.every):
        cells = "  ".join(f"{measured[j, b]:+6.1f} ({planned[j, b]:+6.1f})" for j in range(3))
        print(f"{100 * centres[b]:4.0f}%  {cells}  {moment[b] / mass:+.2f} Nm/kg")

    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "command": sys.argv, "user": args.user, "terrain": args.terrain, "seed": args.seed,
            "cycle": args.cycle, "stance_fraction": clock["stance_fraction"],
            "planner_phase_at_contact": clock["planner_phase_at_contact"],
            "falls": r.falls, "speed_mps": speed, "phase": centres.tolist(),
            "measured_deg": dict(zip(JOINTS, measured.tolist())),
            "planned_deg": dict(zip(JOINTS, planned.tolist())),
            "hip_moment_nm_per_kg": (moment / mass).tolist(), "events": events}, indent=1))
        print(f"\nwritten to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
