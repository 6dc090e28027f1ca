"""Who raises and lowers the body: the legs' joint work against the pelvis guide's vertical work, per span.

Walks each user ``--seconds`` simulated seconds on a terrain (default: stairs, up one flight and down
the next) under zero torque from one session seed, and sums over each kind of terrain span (the
``terrain`` label of ``info``: ``flat``, ``stairs_up``, ``stairs_down``, ...):

* the pelvis's height change (m) and the potential energy it stands for, ``m g dz`` (J, ``m`` the
  user's mass with the device);
* the guide's vertical work (J): its vertical force times the pelvis's height change, period by period,
  and its share of ``m g dz`` where the pelvis rose or fell more than ``MIN_RISE_M`` in all;
* each joint's work, both legs summed (J): the period's mean human joint torque (servo plus
  feedforward) times the joint's angle change over the period, net and positive parts.

The first and last spans of the walk are left out (the walk starts and stops inside them). With
``--moments`` it also prints, per kind of span, the human hip moment (Nm/kg of body mass, flexion
positive, both legs averaged) in ``MOMENT_BINS`` bins of the gait planner's phase, over the whole
walk. A diagnostic, not a check: it answers whether the legs or the guide lift the body on stairs,
and where in the cycle the hips work on each kind of span.

    python benchmarks/lift_work.py                                   # P1, stairs, 200 s
    python benchmarks/lift_work.py --users P1,P4 --terrain slope --seconds 120
    python benchmarks/lift_work.py --moments                         # and the hip moment by phase
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from guide_catch import comma_names  # noqa: E402  (chooses the GL backend before MuJoCo loads)

import numpy as np  # noqa: E402

from olive_bench.sim.model import GRAVITY_MPS2  # noqa: E402  (the physics' own gravity)
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator  # noqa: E402
from olive_bench.specs import terrain_names, user_names  # noqa: E402

JOINTS = ("hip", "knee", "ankle")
MIN_RISE_M = 1.0
"""Below this summed pelvis rise (m) the guide's share of ``m g dz`` is not printed (level spans)."""
MOMENT_BINS = 25
"""Bins of the gait planner's phase for ``--moments`` (4 % of the cycle each)."""


def span_work(user: str, terrain: str, seconds: float,
              seed: int) -> tuple[float, dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The user's mass with the device (kg); per span label, a (2 + 2 * 3,) row: pelvis rise (m), guide
    vertical work (J), net joint work hip, knee, ankle (J), positive joint work hip, knee, ankle (J),
    summed over the spans of that label, the walk's first and last spans left out; and per span label
    the mean human hip moment (MOMENT_BINS,) (Nm/kg of body mass) by the planner's phase, whole walk."""
    sim = ExoSimulator(user, terrain)
    sim.reset(np.random.default_rng(seed))
    iz = sim._qpos_root[1]
    spans: list[tuple[str, np.ndarray]] = []
    moment_sum: dict[str, np.ndarray] = {}
    moment_n: dict[str, np.ndarray] = {}
    q_prev = sim.joint_angles()
    for _ in range(round(seconds / CONTROL_PERIOD_S)):
        z0 = float(sim.data.qpos[iz])
        out = sim.step(np.zeros(2))
        if out.fall:
            raise SystemExit(f"{user} fell on {terrain} at {sim.time:.2f} s: no figures")
        dz = float(sim.data.qpos[iz]) - z0
        q = sim.joint_angles()
        w = out.human_joint_torque * (q - q_prev)  # (2, 3) J per leg and joint
        q_prev = q
        row = np.concatenate(([dz, float(out.guide_force[1]) * dz], w.sum(axis=0), np.maximum(w, 0.0).sum(axis=0)))
        if not spans or spans[-1][0] != out.terrain:
            spans.append((out.terrain, np.zeros_like(row)))
        spans[-1][1][:] += row
        bins = (np.asarray(out.gait_phase) * MOMENT_BINS).astype(int) % MOMENT_BINS
        np.add.at(moment_sum.setdefault(out.terrain, np.zeros(MOMENT_BINS)), bins, out.human_hip_torque)
        np.add.at(moment_n.setdefault(out.terrain, np.zeros(MOMENT_BINS)), bins, 1.0)
    totals: dict[str, np.ndarray] = {}
    for label, row in spans[1:-1]:
        totals[label] = totals.get(label, 0.0) + row
    body_kg = sim.user.mass_kg
    moments = {label: moment_sum[label] / np.maximum(moment_n[label], 1.0) / body_kg for label in moment_sum}
    return sim.total_mass_kg, totals, moments


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", default="P1", help="comma-separated users (default: P1)")
    parser.add_argument("--terrain", default="stairs", choices=terrain_names())
    parser.add_argument("--seconds", type=float, default=200.0, help="simulated seconds per user")
    parser.add_argument("--seed", type=int, default=0, help="session seed")
    parser.add_argument("--moments", action="store_true", help="also print the hip moment by planner phase")
    args = parser.parse_args(argv)
    users = comma_names(args.users, user_names(), "user")
    print(f"{args.terrain}, zero torque, {args.seconds:.0f} s per user, seed {args.seed}; J summed over "
          "each kind of span (first and last span of the walk left out)")
    for user in users:
        mass, totals, moments = span_work(user, args.terrain, args.seconds, args.seed)
        for label, r in totals.items():
            lifted = mass * GRAVITY_MPS2 * r[0]
            share = f"{100 * r[1] / lifted:+6.1f} %" if abs(r[0]) > MIN_RISE_M else "   n/a"
            print(f"  {user:11s} {label:12s} pelvis {r[0]:+7.2f} m, m g dz {lifted:+7.0f} J; guide vertical work "
                  f"{r[1]:+6.0f} J ({share} of m g dz); joints net " +
                  " ".join(f"{j} {v:+6.0f}" for j, v in zip(JOINTS, r[2:5])) + ", positive " +
                  " ".join(f"{j} {v:5.0f}" for j, v in zip(JOINTS, r[5:8])))
        if args.moments:
            width = 100 // MOMENT_BINS
            for label, m in moments.items():
                print(f"  {user:11s} {label:12s} hip moment (Nm/kg, flexion +) by planner phase: " +
                      " ".join(f"{width * b}%:{v:+.2f}" for b, v in enumerate(m)))


if __name__ == "__main__":
    main()
