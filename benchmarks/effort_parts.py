"""Where the simulated user's metabolic cost comes from: joint, torque direction, heat or work, and phase.

The effort model (``olive_bench/sim/physiology.py``) sums, over physics steps, sides and joints, a heat
term (activation cubed, times muscle mass) and a work term (positive and negative joint power); each
element's activation depends on that element's torque alone. These joint terms therefore split exactly
into parts. The model's last term, the cost of the low-passed net positive power of all joints together
(``NET_WORK_EFFICIENCY``), does not split by joint: it is its own part (``net work``). This script walks
one user under zero torque (``--settle`` s, then ``--seconds`` recorded), keeps every control period's
inputs to the effort model, and re-evaluates them with the model's own joint terms
(``EffortModel._joint_terms``), on a scratch copy at the same fatigue, once per part with every other
element's torques set to zero:

* per joint and torque direction (flexing: torque > 0; extending: torque <= 0), heat and work
  (heat alone comes from the same call with the joint velocities set to zero);
* the hips by the gait planner's phase of their leg (``BINS`` bins);
* the net-work term, as the simulator computed it.

It prints each part's mean rate (W/kg above basal) and its share of the muscle terms (the rate minus
``BASAL_W_PER_KG``). A diagnostic, not a check: it shows which torques an assistance profile can save.

    python benchmarks/effort_parts.py                        # P1, flat ground (about 15 s wall)
    python benchmarks/effort_parts.py --user P4 --terrain stairs
"""

from __future__ import annotations

import argparse
import copy

import numpy as np

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from olive_bench.sim.physiology import BASAL_W_PER_KG, EffortModel  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gait_phases import add_walk_arguments  # noqa: E402

JOINTS = ("hip", "knee", "ankle")
BINS = 25
"""Bins of the gait planner's phase for the hips (4 % of the cycle each)."""


def record_periods(user: str, terrain: str, settle_s: float, seconds: float, seed: int
                   ) -> tuple[EffortModel, list[tuple[np.ndarray, ...]]]:
    """Walk under zero torque; return the user's effort model and, per recorded control period, its
    inputs ``(tau, tau_servo, omega)`` (n, 2, 3), its fatigue (2,), the legs' planner phase (2,), the
    metabolic rate the simulator reported (W/kg) and the net-work term's part of it (W/kg)."""
    from olive_bench.sim.simulator import CONTROL_PERIOD_S, SUBSTEPS, ExoSimulator

    sim = ExoSimulator(user, terrain)
    sim.reset(np.random.default_rng(seed))
    effort, col, n = sim.effort, sim._col, SUBSTEPS
    first = round(settle_s / CONTROL_PERIOD_S)
    periods = []
    for k in range(first + round(seconds / CONTROL_PERIOD_S)):
        fatigue = effort.fatigue.copy()  # what the period's effort step starts from
        out = sim.step(np.zeros(2))
        if out.fall:
            raise SystemExit(f"{user} fell on {terrain} at {sim.time:.2f} s: no figures")
        if k >= first:
            # the effort model's inputs, from the period's samples as ExoSimulator.step forms them
            buf = sim._buf
            tau_servo = buf[:, col.servo].reshape(n, 2, 3).copy()
            tau = tau_servo + buf[:, col.ff].reshape(n, 2, 3)
            omega = buf[:, col.dq].reshape(n, 2, 3).copy()
            phase = np.asarray(out.gait_phase, dtype=float)
            periods.append((tau, tau_servo, omega, fatigue, phase, out.metabolic_rate, effort.net_work_rate))
    return effort, periods


def part_rate(model: EffortModel, period: tuple[np.ndarray, ...], mask: np.ndarray, heat_only: bool) -> float:
    """Joint-term rate above basal (W/kg) of the elements ``mask`` (2, 3) or (n, 2, 3) of one period, from
    the model's own joint terms on a scratch copy at the period's fatigue (the model is left unchanged)."""
    tau, tau_servo, omega, fatigue = period[:4]
    scratch = copy.copy(model)
    scratch.fatigue = fatigue.copy()
    scratch.reference_activation = None  # no fatigue accrues on the scratch copy
    m = np.broadcast_to(mask, tau.shape)
    w = np.zeros_like(omega) if heat_only else omega * m
    rate, _, _, _ = scratch._joint_terms(tau * m, tau_servo * m, w, 0.01)
    return rate - BASAL_W_PER_KG


def parts(model: EffortModel, periods: list[tuple[np.ndarray, ...]]) -> dict[str, float]:
    """Mean rate above basal (W/kg) of the whole cost (``total``), of the net-work term (``net work``), of
    each joint x direction split into heat and work (``hip flexing heat``, ...), and of the hips by planner
    phase (``hip phase 4 %``, ...)."""
    out: dict[str, float] = {}
    count = len(periods)
    full = np.ones((2, 3), dtype=bool)
    out["net work"] = sum(p[6] for p in periods) / count
    out["total"] = sum(part_rate(model, p, full, False) for p in periods) / count + out["net work"]
    for j, joint in enumerate(JOINTS):
        for name, sign in (("flexing", 1.0), ("extending", -1.0)):
            heat = work = 0.0
            for p in periods:
                tau = p[0]
                chosen = (tau > 0.0) if sign > 0 else (tau <= 0.0)
                mask = np.zeros(tau.shape, dtype=bool)
                mask[:, :, j] = chosen[:, :, j]
                h = part_rate(model, p, mask, True)
                heat += h
                work += part_rate(model, p, mask, False) - h
            out[f"{joint} {name} heat"] = heat / count
            out[f"{joint} {name} work"] = work / count
    width = 100 // BINS
    for b in range(BINS):
        out[f"hip phase {width * b} %"] = 0.0
    for p in periods:
        bins = (p[4] * BINS).astype(int) % BINS
        for side in (0, 1):
            mask = np.zeros((2, 3), dtype=bool)
            mask[side, 0] = True
            out[f"hip phase {width * bins[side]} %"] += part_rate(model, p, mask, False) / count
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_walk_arguments(ap)
    args = ap.parse_args(argv)
    if args.seconds <= 0.0 or args.settle < 0.0:
        ap.error(f"--seconds must be positive and --settle not negative; got {args.seconds} and {args.settle}")
    model, periods = record_periods(args.user, args.terrain, args.settle, args.seconds, args.seed)
    res = parts(model, periods)
    total = res["total"]
    print(f"{args.user} on {args.terrain}, zero torque, {args.seconds:.0f} s after {args.settle:.0f} s, seed "
          f"{args.seed}: muscle terms {total:.3f} W/kg above basal ({BASAL_W_PER_KG} W/kg)")
    for joint in JOINTS:
        cells = []
        for name in ("flexing", "extending"):
            for kind in ("heat", "work"):
                v = res[f"{joint} {name} {kind}"]
                cells.append(f"{name} {kind} {v:.3f} W/kg ({100 * v / total:4.1f} %)")
        print(f"  {joint:5s} " + ", ".join(cells))
    net = res["net work"]
    print(f"  net work of all joints (low-passed, not split by joint) {net:.3f} W/kg ({100 * net / total:4.1f} %)")
    hip = [(k.split()[-2], v) for k, v in res.items() if k.startswith("hip phase")]
    print("  hips by planner phase (% of the muscle terms): " +
          " ".join(f"{b}%:{100 * v / total:.1f}" for b, v in hip))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
