"""Where the simulated user's hip torque spikes: after a reset, in steady walking, and at re-planned footfalls.

A diagnostic for work on the gait planner, not a check. Walks each user ``--seconds`` simulated seconds
from a reset on each terrain under zero torque (one session, ``--seed``) and prints per run:

* the start: the largest |human hip torque| (Nm) and metabolic rate (W/kg) in the first second;
* steady walking, from 2 s on: the largest and the 99th-percentile |hip torque| (Nm, the larger leg),
  the control steps with a hip torque above ``SPIKE_NM_PER_KG`` times body mass, the mean metabolic rate;
* the chatter of the hip torque in steady walking: the mean |second difference| of each leg's hip torque
  from one control period to the next (Nm/kg, ``chatter``), beside its RMS (Nm/kg): a torque that
  follows the gait at about 1 Hz has a chatter of about 0.002 Nm/kg at 0.5 Nm/kg RMS, and one that
  alternates by +/- a from period to period has 4 a;
* the pelvis guide's RMS vertical force over the run (% of body weight);
* landings (a foot's contact force above ``CONTACT_THRESHOLD_N`` after at least ``AIRBORNE_S`` in the air,
  from 2 s on) and how many of them lifted off again (below the threshold) within ``RELIFT_S``, in all and
  per terrain label under the pelvis at the landing (``relifted_by_terrain``: slope_up, slope_down, ...);
* kinks of the set-points: control steps at which a leg's hip or knee reference changes its per-step
  change by more than ``KINK_DEG`` (a corner in the reference path, not fast motion), from 2 s on, and how
  many of the spike steps come at most ``KINK_WINDOW_STEPS`` control steps after one (``after kink``);
* per gait mode, the footfalls re-anchored to where the foot was (``GaitPlanner._reanchor``): how many,
  the mean of the foot's actual minus planned ankle position there (cm), and how many the re-anchoring
  moved up by more than ``TREAD_UP_M`` (a stair tread: the footfall was re-planned on the tread above).

    MUJOCO_GL=egl python benchmarks/torque_spikes.py --terrains stairs          # 9 users, 60 s each
    MUJOCO_GL=egl python benchmarks/torque_spikes.py --users P1,P5 --terrains flat,course --seconds 20
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

import numpy as np

from olive_bench.sim.gait_events import CONTACT_THRESHOLD_N, landing_steps, landings_and_relifts
from olive_bench.sim.human import GAIT_MODES, Footfall
from olive_bench.sim.model import GRAVITY_MPS2
from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator
from olive_bench.specs import terrain_names, user_names

sys.path.insert(0, str(Path(__file__).resolve().parent))
from guide_catch import comma_names

SPIKE_NM_PER_KG = 4.0
"""Hip torque counted as a spike (Nm per kg of body mass; normative walking peaks are 0.5-1.2 Nm/kg)."""
TREAD_UP_M = 0.05
"""A re-anchoring that raises a footfall by more than this (m) moved it onto a higher surface."""
KINK_DEG = 4.0
"""A change of a hip or knee set-point's per-step change (deg per control step) counted as a kink."""
KINK_WINDOW_STEPS = 2
"""A spike at most this many control steps after a kink follows it."""
START_S, STEADY_FROM_S = 1.0, 2.0
AIRBORNE_S, RELIFT_S = 0.1, 0.1
"""A landing follows at least ``AIRBORNE_S`` (s) with the foot's force below ``CONTACT_THRESHOLD_N``, and
it 'lifted off again' if the force falls below the threshold within ``RELIFT_S`` (s)."""


def chatter(torque: np.ndarray, restarts: np.ndarray) -> float:
    """Mean |second difference| of ``torque`` (steps, legs) over the steps (units of ``torque``), leaving
    out every second difference that spans a step in ``restarts`` (bool per step: the first step after a
    reset); NaN when none is left."""
    d2 = np.abs(torque[2:] - 2 * torque[1:-1] + torque[:-2])
    spans = restarts[1:-1] | restarts[2:]
    return float(d2[~spans].mean()) if (~spans).any() else float("nan")


def kink_steps(reference: np.ndarray, threshold_deg: float, restarts: np.ndarray) -> np.ndarray:
    """Bool per step (n,): a kink of the set-points ``reference`` (n, legs, joints) (rad, hip and knee
    first), that is a second difference of a leg's hip or knee reference above ``threshold_deg``; never at
    the first two steps or where the second difference spans a step in ``restarts``."""
    d2 = np.abs(reference[2:, :, :2] - 2 * reference[1:-1, :, :2] + reference[:-2, :, :2]).max(axis=(1, 2))
    out = np.zeros(len(reference), dtype=bool)
    out[2:] = (np.degrees(d2) > threshold_deg) & ~(restarts[1:-1] | restarts[2:])
    return out


def follows(events: np.ndarray, causes: np.ndarray, window: int) -> np.ndarray:
    """Bool per step: ``events`` (n,) at most ``window`` steps after (or at) a step of ``causes`` (n,)."""
    near = causes.copy()
    for lag in range(1, window + 1):
        near[lag:] |= causes[:-lag]
    return events & near


def relifts_by_label(loaded: np.ndarray, labels: list[str], first: int, airborne_steps: int,
                     hold_steps: int) -> dict[str, dict[str, int]]:
    """The landings and re-lifts of ``landing_steps`` (same arguments), split by ``labels`` (n,), the
    terrain label of each step: {label: {"landings": n, "relifted": m}} for each label landed on."""
    out: dict[str, dict[str, int]] = {}
    for k, lifted in landing_steps(loaded, first, airborne_steps, hold_steps):
        n = out.setdefault(labels[k], {"landings": 0, "relifted": 0})
        n["landings"] += 1
        n["relifted"] += int(lifted)
    return dict(sorted(out.items()))


def measure(user: str, terrain: str, seconds: float, seed: int) -> dict:
    """One zero-torque session of ``seconds`` from a reset; the figures listed in the module docstring."""
    sim = ExoSimulator(user, terrain)
    sim.reset(np.random.default_rng(seed))
    planner = sim.planner
    landings: list[tuple[int, float, float]] = []  # (gait mode, actual - planned ankle x (m), rise (m))

    def recording(planned: Footfall, now: Footfall, landed_dx: float) -> None:
        landings.append((planned.mode, landed_dx, now.z - planned.z))

    planner.reanchor_observer = recording
    mass = float(sim.user.mass_kg)
    n = round(seconds / CONTROL_PERIOD_S)
    hip, metabolic, guide_z = np.empty((n, 2)), np.empty(n), np.empty(n)
    reference = np.empty((n, 2, 3))
    restarts = np.zeros(n, dtype=bool)
    loaded = np.zeros((n, 2), dtype=bool)
    labels: list[str] = []
    falls = 0
    for k in range(n):
        out = sim.step(np.zeros(2))
        loaded[k] = np.asarray(sim._foot_loads(sim.data)) > CONTACT_THRESHOLD_N
        hip[k] = out.human_hip_torque
        reference[k] = out.joint_angle_ref
        metabolic[k] = out.metabolic_rate
        guide_z[k] = out.guide_force[1]
        labels.append(out.terrain)
        if out.fall:
            falls += 1
            sim.reset(np.random.default_rng([seed, falls]))
            if k + 1 < n:
                restarts[k + 1] = True
    torque = np.abs(hip).max(axis=1)  # the larger leg's |hip torque| per step (Nm)
    start, steady = slice(0, round(START_S / CONTROL_PERIOD_S)), slice(round(STEADY_FROM_S / CONTROL_PERIOD_S), n)
    landing_args = (steady.start, round(AIRBORNE_S / CONTROL_PERIOD_S), round(RELIFT_S / CONTROL_PERIOD_S))
    n_landings, relifted = landings_and_relifts(loaded, *landing_args)
    kinks = kink_steps(reference, KINK_DEG, restarts)
    spikes = torque > SPIKE_NM_PER_KG * mass
    modes = {}
    for m, name in enumerate(GAIT_MODES):
        rows = [(dx, dz) for mode, dx, dz in landings if mode == m]
        if rows:
            dx = np.array([r[0] for r in rows])
            modes[name] = {"landings": len(rows), "mean_offset_cm": float(100 * dx.mean()),
                           "moved_up": int(sum(r[1] > TREAD_UP_M for r in rows))}
    return {
        "user": user, "terrain": terrain, "mass_kg": mass, "falls": falls,
        "start_max_torque_nm": float(torque[start].max()), "start_max_metabolic": float(metabolic[start].max()),
        "steady_max_torque_nm": float(torque[steady].max()),
        "steady_p99_torque_nm": float(np.percentile(torque[steady], 99)),
        "spike_steps": int(spikes[steady].sum()),
        "kink_steps": int(kinks[steady].sum()),
        "spikes_after_kink": int(follows(spikes, kinks, KINK_WINDOW_STEPS)[steady].sum()),
        "steady_mean_metabolic": float(metabolic[steady].mean()),
        "chatter_nm_per_kg": chatter(hip[steady], restarts[steady]) / mass,
        "hip_rms_nm_per_kg": float(np.sqrt(np.mean(hip[steady] ** 2))) / mass,
        "guide_vertical_rms_pct_bw": float(100 * np.sqrt(np.mean(guide_z**2)) / (mass * GRAVITY_MPS2)),
        "landings": n_landings, "relifted": relifted,
        "relifted_by_terrain": relifts_by_label(loaded, labels, *landing_args),
        "modes": modes,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--users", default="", help="comma-separated users (default all nine)")
    ap.add_argument("--terrains", default="", help="comma-separated terrains (default all five)")
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run (default 60)")
    ap.add_argument("--seed", type=int, default=0, help="session seed (default 0)")
    ap.add_argument("--json", type=Path, help="also write every run's figures here")
    args = ap.parse_args(argv)
    if args.seconds <= STEADY_FROM_S:
        ap.error(f"--seconds must exceed {STEADY_FROM_S:g} (steady walking is read from {STEADY_FROM_S:g} s on)")
    users = comma_names(args.users, list(user_names()), "user")
    terrains = comma_names(args.terrains, list(terrain_names()), "terrain")
    print(f"zero torque, {args.seconds:g} s per run from a reset, seed {args.seed}; spikes: |hip torque| > "
          f"{SPIKE_NM_PER_KG:g} Nm/kg from {STEADY_FROM_S:g} s on; chatter and RMS of the hip torque in Nm/kg; "
          f"'up': footfalls re-anchored > {100 * TREAD_UP_M:g} cm higher; kinks: steps with a hip or knee set-point's "
          f"second difference > {KINK_DEG:g} deg, 'after': spikes within {KINK_WINDOW_STEPS} steps of one")
    print(f"{'user':12s} {'terrain':8s} {'start max Nm':>12s} {'W/kg':>6s} {'max Nm':>7s} {'p99 Nm':>7s} {'spikes':>6s} "
          f"{'kinks':>5s} {'after':>5s} {'W/kg':>5s} {'chatter':>7s} {'RMS':>5s} {'guide %BW':>9s} {'landings':>8s} {'relifted':>8s} falls  "
          f"re-anchored footfalls per mode (n, mean offset cm, up) | relifted per terrain label (of landings)")
    runs = []
    for terrain in terrains:
        for user in users:
            r = measure(user, terrain, args.seconds, args.seed)
            runs.append(r)
            modes = "; ".join(f"{m} {v['landings']}, {v['mean_offset_cm']:+.1f}, {v['moved_up']}" for m, v in r["modes"].items())
            modes += " | " + ", ".join(f"{lab} {v['relifted']}/{v['landings']}"
                                       for lab, v in r["relifted_by_terrain"].items())
            print(f"{user:12s} {terrain:8s} {r['start_max_torque_nm']:12.0f} {r['start_max_metabolic']:6.1f} "
                  f"{r['steady_max_torque_nm']:7.0f} {r['steady_p99_torque_nm']:7.0f} {r['spike_steps']:6d} "
                  f"{r['kink_steps']:5d} {r['spikes_after_kink']:5d} {r['steady_mean_metabolic']:5.2f} {r['chatter_nm_per_kg']:7.3f} {r['hip_rms_nm_per_kg']:5.3f} "
                  f"{r['guide_vertical_rms_pct_bw']:9.1f} {r['landings']:8d} "
                  f"{r['relifted']:8d} {r['falls']:5d}  {modes}", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"arguments": vars(args) | {"json": str(args.json)}, "runs": runs}, indent=1))
        print(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
