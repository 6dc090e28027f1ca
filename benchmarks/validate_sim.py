"""Validation envelope of the simulated user: gait, robustness, assistance signal, personalisation.

Every figure printed here comes from a simulation run by this script; nothing is typed in. Each
finished task is appended to a checkpoint next to ``--json`` (its name + ``.tasks.jsonl``) as it
finishes, so an interrupted run loses no finished task: the same command continues from them. A
stored task is reused only when the code (package sources, motor memories, suite specs, this script,
library versions) and the task's parameters are unchanged; the simulation is deterministic, so it is
the result a new run would compute. ``--fresh`` runs every task again (for wall-time figures). The
five sections follow the issue's 'Validation envelope':

1. **Unassisted gait** of P1 (10 s settling, then 40 s recorded) on every terrain: measured mean
   speed from the CoM x position (m/s); phase-averaged hip angle (deg, 50 bins of each leg's own gait
   cycle, both legs averaged) against DOMAIN.md section 1 (peak extension -2 to -10 deg at 52-56 %,
   peak flexion 34 to 37 deg at 87-90 %, with a printed tolerance); phase-averaged hip moment peaks
   (Nm/kg, flexion positive, after a 3-bin moving average: the extensor peak is the most negative value
   in 0-30 % of the cycle, the flexor peak the most positive in 30-70 %; each 0.5-1.2 Nm/kg in
   magnitude); RMS of the human hip torque (Nm/kg, below 0.6); RMS of the pelvis guide's vertical
   force (% of body weight m g, below 10 % on flat, slope and uneven ground; stairs and course are
   reported without a bound). The cycle is the gait lab's: from one initial contact of the foot to the
   next, where its contact force crosses 20 N (``olive_bench.sim.gait_events``), not the gait planner's
   clock; the timing on the planner's clock and where on it the foot lands are printed too.
2. **Robustness**: every user on every terrain walks ``--minutes`` simulated minutes under zero
   torque, seeded uniform random torque in [-1, 1] of the limit per control step, and adversarial
   torque (full limit against the user's hip moment of the previous step). A fall, a NaN output or
   a MuJoCo warning is counted; after a fall or a NaN the session restarts from a new seed until the
   time is used. A second check counts stalls: 30 s windows of one session in which the CoM advanced
   more slowly than 0.2 m/s (``MIN_WINDOW_SPEED_MPS``).
3. **Assistance signal** on P1, flat: the unassisted hip-moment profile of section 1 (per side,
   50 bins, Nm; its mean and first ``ASSIST_HARMONICS`` harmonics) scaled to a 0.2 Nm/kg peak is
   commanded from the current gait phase, and so is its negation; 60 s per condition from the same
   seed. The raw 50-bin profile at the same peak, and its negation, are run and reported too. Net
   metabolic rate (gross minus the basal 1.2 W/kg) over the last 30 s against zero torque:
   reduction = 100 (C_zero - C) / C_zero (%).
4. **Personalisation**: a grid of 24 four-parameter timing profiles (DOMAIN.md section 2; see
   ``sweep_grid``; peak torques as fractions of the device's limit, or in Nm/kg with
   ``--sweep-torque per-kg``) on P1-P6, flat, 130 s per run, net metabolic reduction over 10-130 s
   against zero torque for the same user and seed. It passes if no single profile comes within 2 percentage
   points of every user's own best. A run with random dither within +/-1 % of the torque limit is
   reported per user as the sweep's noise reference (its apparent 'reduction'), not checked.
5. **Non-stationarity**: (a) fatigue: P1, flat, zero torque for 2 x ``--minutes`` (20 min by
   default): mean EMG (MVC) and mean |human hip torque| (Nm) in the first and last 60 s; (b) the same
   grid on stairs for P1: its best profile should differ from the best on flat.

Runs execute in a pool of spawned processes (``--workers``, default 2), one task per user x terrain
x condition (or profile); each finished task prints a progress line, and a task that raises is
reported with a traceback summary instead of stopping the script. The summary lists PASS / FAIL
(or ERROR where a run failed) per figure; the exit status is 0 whatever the checks' outcome, like
every script in ``benchmarks/``, and 130 after Ctrl-C. All figures, the command line and the versions
go to ``--json``.

    python benchmarks/validate_sim.py --quick         # smoke run: 60 s robustness, P1 and Hemiparetic
    python benchmarks/validate_sim.py                 # full run: 10 simulated minutes per robustness task
    python benchmarks/validate_sim.py --sections 3,4,5  # only the sections an effort-model change can move

``--sections`` runs only the tasks the listed sections need (section 3 also runs section 1's flat gait,
the source of its profile; section 5b also runs P1's flat sweep, its reference) and checks only those
sections. The physiology (``olive_bench.sim.physiology``) does not act on the physics, so a change to it
leaves sections 1 and 2 as they were; any other simulator change needs the full run.
"""

from __future__ import annotations

import os

# two worker processes on two cores: keep BLAS/OpenMP to one thread each (inherited by spawned workers),
# before NumPy is first imported (the package below imports it)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()

import argparse
import ast
import dataclasses
import hashlib
import json
import math
import multiprocessing
import platform
import shlex
import signal
import sys
import time
import traceback
import zlib
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

# re-exported for the benchmarks and tests that import them from here
from olive_bench.agents.profiles import periodic_harmonics, smoothstep, timing_profile  # noqa: F401
from olive_bench.harness.files import write_text_atomically
from olive_bench.sim.gait_events import (
    CONTACT_THRESHOLD_N,
    MIN_UNLOADED_S,
    FootLoads,
    circular_moving_average,
    contact_events,
    cycle_phase,
    phase_binned_mean,
    stance_fractions,
)
from olive_bench.sim.model import GRAVITY_MPS2  # the physics' own gravity
from olive_bench.sim.progress import MIN_WINDOW_SPEED_MPS, STALL_WINDOW_S, window_speeds

# ---------------------------------------------------------------------------- constants
REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_JSON = REPO_ROOT / "benchmarks" / "results" / "validate_sim.json"
N_BINS = 50
"""Gait-phase bins of every phase-averaged profile (2 % of the gait cycle each)."""
DEFAULT_MINUTES = 10.0
QUICK_MINUTES = 1.0
QUICK_USERS = ("P1", "Hemiparetic")
SWEEP_USERS = ("P1", "P2", "P3", "P4", "P5", "P6")
CONDITIONS = ("zero", "random", "adversarial")
"""Robustness conditions: no torque, uniform random torque, full torque against the user's hip moment."""
# A robustness task stalls if the CoM advances more slowly than MIN_WINDOW_SPEED_MPS over any
# STALL_WINDOW_S of one session (windows that a fall cuts short are left out): the environment's own
# definition (olive_bench.sim.progress, which gives the measurements behind both numbers).

REFERENCE_USER = "P1"
NOMINAL_SPEED_MPS = 1.25
SETTLE_S = 10.0
"""Unassisted walking discarded before a gait recording starts (s)."""
GAIT_RECORD_S = 40.0
"""Length of the recorded unassisted gait of section 1, also the source of section 3's profile (s)."""

# section 1: DOMAIN.md sections 1 and 2
HIP_EXTENSION_DEG = (-10.0, -2.0)
HIP_EXTENSION_PHASE = (0.52, 0.56)
HIP_FLEXION_DEG = (34.0, 37.0)
HIP_FLEXION_PHASE = (0.87, 0.90)
ANGLE_TOLERANCE_DEG = 3.0
"""Allowed excursion of a hip angle peak beyond its normative band (deg)."""
PHASE_TOLERANCE = 0.04
"""Allowed excursion of a peak's timing beyond its normative band (fraction of the gait cycle: 2 bins)."""
MOMENT_PEAK_NM_PER_KG = (0.5, 1.2)
EXTENSOR_WINDOW = (0.0, 0.3)
FLEXOR_WINDOW = (0.3, 0.7)
"""Phases searched for the stance extensor peak (normative 2-12 %) and the late-stance flexor peak
(normative 50-56 %): a heel-strike transient or a late-swing moment cannot stand in for either."""
MOMENT_SMOOTHING_BINS = 3
"""The moment peaks are read from the phase-averaged profile after a circular moving average over this
many bins (6 % of the cycle), as normative curves are low-pass filtered: a one-bin transient at a foot's
contact cannot stand in for a peak (raw peaks are reported)."""
HIP_TORQUE_RMS_MAX_NM_PER_KG = 0.6
GUIDE_VERTICAL_MAX_FRACTION = 0.10
"""Bound on the guide's vertical force RMS as a fraction of body weight (mass * g)."""
GUIDE_BOUNDED_TERRAINS = ("flat", "slope", "uneven")
GUIDE_REPORTED_TERRAINS = ("stairs", "course")

# section 3
ASSIST_PEAK_NM_PER_KG = 0.2
ASSIST_RUN_S = 60.0
ASSIST_WINDOW_S = 30.0
"""Metabolic rate and EMG are averaged over the last ASSIST_WINDOW_S of each run (s)."""
ASSIST_MIN_REDUCTION_PCT = 8.0
ASSIST_HARMONICS = 8
"""Harmonics of the phase-averaged unassisted hip moment kept in the assistance profile. The raw 50-bin
average carries a one-bin heel-strike spike (about 1.0 Nm/kg on P1) that would set the 0.2 Nm/kg peak and
shrink the rest of the profile to about 0.1 Nm/kg; eight harmonics keep the pattern (extensor in early
stance, flexor in late stance and swing, extensor in late swing) and drop that transient. The raw profile
at the same peak is run too and reported, not checked."""
ASSIST_CONDITIONS = ("zero", "profile", "negated", "raw_profile", "raw_negated")

# section 4
SWEEP_RUN_S = 130.0
SWEEP_WINDOW_S = 120.0
"""The sweep averages over the last 120 s of each 130 s run (10-130 s after the reset). The simulated
gait is chaotic: a 1 % torque dither changed a 30 s mean of net metabolic rate by up to 2 % for some
users (P2, P5), as much as the differences the sweep looks for; 120 s windows about halve that."""
PERSONALISATION_MARGIN_PP = 2.0
SLOWED_RUN_FRACTION = 0.8
"""A sweep run is flagged as slowed when its slowest ``STALL_WINDOW_S`` window is below this fraction of
the slowest window of the same user's zero-torque run (same seed): that user walked another gait (short
quick steps), not the same walk with another effort, so its reduction mixes the two. Flagged runs stay in
the table and are listed. In the five sweeps of seeds 0-4 on fdf0b37 (720 profile runs), every run but
one kept at least 0.987 of its zero run's slowest window; the one (P6, E2, seed 3) walked at 0.21-0.73
m/s for 80 s (0.29 of it) at 5.5 W/kg net."""
SPEED_CHANGE_FLAG_PCT = 5.0
"""A sweep run whose mean speed over the averaging window differs from the same user's zero-torque run by
more than this (either way) is listed as "speed changed" (reported, not a check). Effort per second rises
with speed, so a profile that speeds the user up shows less reduction than the same help at the same speed;
the sweep also reports each run's reduction of net cost of transport (net metabolic energy per distance,
J/(kg m)), which divides that out."""
DITHER = "dither"
DITHER_FRACTION = 0.01
"""Noise reference of the sweep: seeded uniform random torque within +/-1 % of the limit (0.15 Nm), a
negligible push whose apparent 'reduction' against zero torque shows how much the sweep's single runs move
when the trajectory changes a little (reported, not a check). It keeps the zero run's seed, so the
user's step-length variation starts from the same stream and the two runs differ by the push alone."""

# section 5
FATIGUE_WINDOW_S = 60.0
MAX_ATTEMPTS = 3
"""Attempts per task when worker processes die (a task that raises is not retried)."""
RETRY_WAIT_S = 30.0
"""Pause before a new pool replaces one whose worker died (s)."""
FATIGUE_SESSION_FACTOR = 2.0
"""The fatigue session lasts this many times ``--minutes`` (20 min at the default 10)."""


def steps_for(seconds: float) -> int:
    """Number of 10 ms control steps in ``seconds`` of simulated time."""
    from olive_bench.sim.simulator import CONTROL_PERIOD_S

    return round(seconds / CONTROL_PERIOD_S)


def task_seed(base: int, key: str) -> int:
    """A reproducible seed for a task, from the base seed and a stable key (CRC32, not ``hash``)."""
    return (base * 1_000_003 + zlib.crc32(key.encode())) % 2**32


# ---------------------------------------------------------------------------- assistance profiles
_SWEEP_LEVELS = {"limit": (0.75, 0.40, 0.95), "per-kg": (0.12, 0.06, 0.16)}
"""Per unit: the F, E and L families' peak torque, then the M family's low and high peak."""
SWEEP_TORQUE_UNITS = tuple(_SWEEP_LEVELS)
"""Units of the sweep grid's peak torques (``--sweep-torque``); see ``sweep_grid``."""
PEAK_KEY = {"limit": "peak_fraction", "per-kg": "peak_nm_per_kg"}
"""The key under which a timing profile of each unit carries its signed peak."""
TORQUE_UNIT_TEXT = {"limit": "fraction of the device's torque limit", "per-kg": "Nm/kg"}


def sweep_grid(unit: str = "limit") -> list[dict[str, Any]]:
    """The 24 timing profiles of sections 4 and 5b; times in fractions of the gait cycle.

    Flexion is positive. ``unit`` sets what the peak torque is a fraction of:

    * ``"limit"`` (default): the device's torque limit (15 Nm), the unit the device is commanded in,
      the same Nm for every user: 0.75 of the limit is 0.125 Nm/kg on the 90 kg P4 and 0.216 Nm/kg on
      the 52 kg P3, inside the 0.1-0.3 Nm/kg that portable hip devices deliver (DOMAIN.md section 2);
    * ``"per-kg"``: body mass, the same Nm/kg for every user (0.12, and 0.06 / 0.16 in family M),
      which the heaviest user's 15 Nm limit caps at 0.16 Nm/kg (14.4 Nm on P4).

    With peak ``h`` (0.75 of the limit or 0.12 Nm/kg) and the M family's ``lo``, ``hi`` (0.40, 0.95
    of the limit or 0.06, 0.16 Nm/kg), the families are:

    * F (8): hip-flexion assistance around push-off and early swing, +h:
      onset {0.45, 0.55} x peak {0.60, 0.70} x end {0.80, 0.90};
    * E (8): hip-extension assistance in late swing and early stance, -h:
      onset {0.90, 0.00} x peak {0.10, 0.20} x end {0.30, 0.40};
    * L (4): flexion assistance in late stance (the biological flexor moment peaks at 50-56 %),
      +h: onset {0.30, 0.35} x peak 0.50 x end {0.65, 0.70};
    * M (4): magnitude: the F centre (0.50, 0.65, 0.85) at +lo and +hi and the E centre
      (0.95, 0.15, 0.35) at -lo and -hi.

    Each profile's signed peak is under ``peak_fraction`` (unit ``limit``) or ``peak_nm_per_kg``.
    """
    if unit not in SWEEP_TORQUE_UNITS:
        raise ValueError(f"unknown sweep torque unit {unit!r}; "
                         f"valid choices: {', '.join(SWEEP_TORQUE_UNITS)}")
    key = PEAK_KEY[unit]
    h, lo, hi = _SWEEP_LEVELS[unit]
    grid: list[dict[str, Any]] = []

    def add(family: str, onset: float, peak: float, end: float, torque: float) -> None:
        name = f"{family}{sum(p['family'] == family for p in grid) + 1} {torque:+.2f} " \
               f"{onset * 100:02.0f}-{peak * 100:02.0f}-{end * 100:02.0f}"
        grid.append({"name": name, "family": family, "onset": onset, "peak": peak, "end": end, key: torque})

    for onset in (0.45, 0.55):
        for peak in (0.60, 0.70):
            for end in (0.80, 0.90):
                add("F", onset, peak, end, +h)
    for onset in (0.90, 0.00):
        for peak in (0.10, 0.20):
            for end in (0.30, 0.40):
                add("E", onset, peak, end, -h)
    for onset in (0.30, 0.35):
        for end in (0.65, 0.70):
            add("L", onset, 0.50, end, +h)
    for torque in (+lo, +hi):
        add("M", 0.50, 0.65, 0.85, torque)
    for torque in (-lo, -hi):
        add("M", 0.95, 0.15, 0.35, torque)
    return grid


def periodic_interp(table: np.ndarray, phase: float) -> float:
    """Linear interpolation of a periodic 50-bin profile (values at bin centres) at ``phase`` in [0, 1)."""
    n = table.shape[-1]
    x = phase * n - 0.5
    i0 = math.floor(x)
    w = x - i0
    return float((1.0 - w) * table[i0 % n] + w * table[(i0 + 1) % n])


def leg_profiles(values: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Per-leg phase averages (2, N_BINS) of ``values`` (n, 2), each leg binned by its own gait phase
    ``phase`` (n, 2); steps whose phase is NaN (outside a complete cycle) are left out."""
    out = []
    for i in (0, 1):
        keep = np.isfinite(phase[:, i])
        out.append(phase_binned_mean(values[keep, i], phase[keep, i], N_BINS))
    return np.array(out)


def contact_clock(foot_load: np.ndarray, episode: np.ndarray, planner_phase: np.ndarray, dt: float
                  ) -> dict[str, Any]:
    """The gait lab's cycle of each leg from its foot's contact force (``olive_bench.sim.gait_events``).

    Args:
        foot_load: (n, 2) normal contact force under each foot (N).
        episode: (n,) session index; no cycle spans two sessions.
        planner_phase: (n, 2) the planner's gait phase, to report where on it the foot lands.
        dt: control period (s).

    Returns:
        ``phase`` (n, 2) on the contact cycle (NaN outside complete cycles); ``cycles`` (per leg);
        ``stance_fraction`` (mean foot-off time, fraction of the cycle); ``planner_phase_at_contact``
        (mean planner phase at initial contact, in [-0.5, 0.5): negative = the foot lands before its
        planned strike).
    """
    n = len(foot_load)
    phase = np.full((n, 2), np.nan)
    cycles, stance, at_contact = [0, 0], [], []
    min_unloaded = max(1, round(MIN_UNLOADED_S / dt))
    for e in np.unique(episode):
        rows = np.flatnonzero(episode == e)
        for side in (0, 1):
            starts, offs = contact_events(foot_load[rows, side] > CONTACT_THRESHOLD_N, min_unloaded)
            phase[rows, side] = cycle_phase(len(rows), starts)
            cycles[side] += max(len(starts) - 1, 0)
            stance.extend(stance_fractions(starts, offs).tolist())
            at_contact.extend(((planner_phase[rows[starts], side] + 0.5) % 1.0 - 0.5).tolist())
    return {"phase": phase, "cycles": cycles,
            "stance_fraction": float(np.mean(stance)) if stance else math.nan,
            "planner_phase_at_contact": float(np.mean(at_contact)) if at_contact else math.nan}


# ---------------------------------------------------------------------------- controllers
class Controller:
    """Maps the latest step output to the next command (2,), fraction of the torque limit."""

    def reset(self, seed: int) -> None:
        """Start of a session (also after a fall)."""

    def __call__(self, out: Any) -> np.ndarray:
        raise NotImplementedError


class ZeroTorque(Controller):
    def __call__(self, out: Any) -> np.ndarray:
        return np.zeros(2)


class RandomTorque(Controller):
    """Uniform in [-amplitude, amplitude] per side and control step (fraction of the limit), seeded."""

    def __init__(self, seed: int, amplitude: float = 1.0) -> None:
        self.seed = seed
        self.amplitude = amplitude
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([self.seed, seed])

    def __call__(self, out: Any) -> np.ndarray:
        return self.rng.uniform(-self.amplitude, self.amplitude, 2)


class AdversarialTorque(Controller):
    """Full limit against the user's hip moment of the previous step: -sign(human_hip_torque)."""

    def __call__(self, out: Any) -> np.ndarray:
        return -np.sign(out.human_hip_torque)


class PhaseTorque(Controller):
    """Torque (Nm) as a function of each leg's current gait phase, commanded as a fraction of the limit."""

    def __init__(self, torque_nm: Callable[[int, float], float], limit_nm: float) -> None:
        self.torque_nm = torque_nm
        self.limit_nm = limit_nm

    def __call__(self, out: Any) -> np.ndarray:
        tau = [self.torque_nm(side, float(out.gait_phase[side])) for side in (0, 1)]
        return np.clip(np.array(tau) / self.limit_nm, -1.0, 1.0)


def make_controller(spec: dict[str, Any], mass_kg: float, limit_nm: float) -> Controller:
    """Build a controller from its JSON-able spec (so that tasks can be pickled to spawned workers).

    Kinds: ``zero``; ``random`` (``seed``, optional ``amplitude``, fraction of the limit, default 1);
    ``adversarial``; ``table`` (``table_nm``: (2, 50) torque in Nm
    per side and phase bin); ``timing`` (``onset``, ``peak``, ``end`` as cycle fractions and the signed
    peak as either ``peak_fraction`` of the limit or ``peak_nm_per_kg``, applied to both legs at their
    own phase).
    """
    kind = spec["kind"]
    if kind == "zero":
        return ZeroTorque()
    if kind == "random":
        return RandomTorque(int(spec["seed"]), float(spec.get("amplitude", 1.0)))
    if kind == "adversarial":
        return AdversarialTorque()
    if kind == "table":
        table = np.asarray(spec["table_nm"], dtype=float)
        if table.shape != (2, N_BINS) or not np.isfinite(table).all():
            raise ValueError(f"table_nm must be a finite (2, {N_BINS}) array; got shape {table.shape}")
        return PhaseTorque(lambda side, ph: periodic_interp(table[side], ph), limit_nm)
    if kind == "timing":
        given = [k for k in PEAK_KEY.values() if k in spec]
        if len(given) != 1:
            raise ValueError(f"a timing controller needs exactly one of {', '.join(PEAK_KEY.values())}; "
                             f"got {given or 'neither'}")
        peak_nm = (spec[given[0]] * limit_nm if given[0] == PEAK_KEY["limit"]
                   else spec[given[0]] * mass_kg)
        args = (spec["onset"], spec["peak"], spec["end"], peak_nm)
        timing_profile(np.zeros(1), *args)  # validates the timing once
        return PhaseTorque(lambda side, ph: float(timing_profile(np.array([ph]), *args)[0]), limit_nm)
    raise ValueError(f"unknown controller kind {kind!r}; valid: zero, random, adversarial, table, timing")


# ---------------------------------------------------------------------------- rollout
RECORDED = {
    "phase": (2,), "joint_angle": (2, 3), "joint_angle_ref": (2, 3), "hip_torque": (2,), "exo_torque": (2,),
    "guide": (3,), "com_x": (), "metabolic": (), "emg": (), "guide_power": (), "episode": (),
}
"""Per-step series a recorded rollout keeps: gait phase (1); the hip, knee and ankle angles of each leg,
measured and the gait planner's set-points (rad; flexion, flexion, dorsiflexion positive); human and exo
hip torque (Nm), guide force (N, N, Nm), CoM x (m), gross metabolic rate (W/kg), mean of the 8 EMG
channels (MVC), guide power (W) and the index of the session (it changes after a fall). With
``record_loads`` also ``foot_load`` (2,): the normal contact force under each foot (N,
``olive_bench.sim.gait_events.FootLoads``)."""


@dataclasses.dataclass
class Rollout:
    """What one task's walking produced. ``series`` arrays are shaped (recorded steps, ...)."""

    user: str
    terrain: str
    sim_s: float
    sessions: int
    falls: int
    nans: int
    warnings: dict[str, int]
    safety: dict[str, int]
    mass_kg: float
    limit_nm: float
    fatigue_end: list[float]
    series: dict[str, np.ndarray]
    window_speeds: list[float]
    """Mean forward CoM speed (m/s) of each complete ``STALL_WINDOW_S`` window within one session."""

    @property
    def warning_total(self) -> int:
        return int(sum(self.warnings.values()))


def warning_counts(data: Any) -> dict[str, int]:
    """MuJoCo's warning counters of ``data`` by name (``mujoco.mjtWarning``), non-zero ones only."""
    counts = {}
    for name, member in mujoco.mjtWarning.__members__.items():
        if name == "mjNWARNING":
            continue
        n = int(data.warning[int(member)].number)
        if n:
            counts[name] = n
    return counts


def output_is_finite(out: Any) -> bool:
    """True when every numeric field of a ``StepOutput`` is finite."""
    for f in dataclasses.fields(out):
        v = getattr(out, f.name)
        if isinstance(v, np.ndarray):
            if v.dtype.kind == "f" and not np.isfinite(v).all():
                return False
        elif isinstance(v, float) and not math.isfinite(v):
            return False
    return True


def _add_counts(total: dict[str, int], more: dict[str, int]) -> None:
    for k, v in more.items():
        total[k] = total.get(k, 0) + v


def rollout(user: str, terrain: str, controller_spec: dict[str, Any], seconds: float, seed: int,
            record_from_s: float | None = None, record_loads: bool = False) -> Rollout:
    """Walk ``seconds`` of simulated time under a controller; restart from a new seed after a fall or a NaN.

    Args:
        user, terrain: suite names.
        controller_spec: see ``make_controller``.
        seconds: simulated time to use up (s); the steps of a restart's first measurement are not counted.
        seed: seed of the first session; session ``i`` uses ``[seed, i]``.
        record_from_s: keep per-step series (``RECORDED``) from this simulated time on; None keeps none.
        record_loads: also keep ``foot_load`` (each foot's contact force, for the contact cycle); it is
            left out otherwise, because summing the contacts every step costs time no other task needs.
    """
    from olive_bench.sim.simulator import CONTROL_PERIOD_S, ExoSimulator

    sim = ExoSimulator(user, terrain)
    foot_loads = FootLoads(sim.model, sim.h.foot_bodies.tolist()) if record_loads else None
    mass, limit = float(sim.user.mass_kg), float(sim.device.torque_limit_nm)
    ctrl = make_controller(controller_spec, mass, limit)
    n = steps_for(seconds)
    first_rec = n if record_from_s is None else min(n, steps_for(record_from_s))
    shapes = RECORDED | ({"foot_load": (2,)} if record_loads else {})
    series = {k: np.empty((n - first_rec, *shape)) for k, shape in shapes.items()}
    warnings: dict[str, int] = {}
    safety: dict[str, int] = {}
    falls = nans = 0
    session = 0
    speeds: list[float] = []

    def start(i: int) -> Any:
        ctrl.reset(i)
        return sim.reset(np.random.default_rng([seed, i]))

    out = start(session)
    track = [float(out.com[0])]  # this session's CoM x, one sample per control step, for its stall windows
    for k in range(n):
        out = sim.step(ctrl(out))
        finite = output_is_finite(out)
        if finite:
            track.append(float(out.com[0]))
        if k >= first_rec:
            r = k - first_rec
            series["phase"][r] = out.gait_phase
            series["hip_torque"][r] = out.human_hip_torque
            series["exo_torque"][r] = out.exo_torque
            series["guide"][r] = out.guide_force
            series["com_x"][r] = out.com[0]
            series["metabolic"][r] = out.metabolic_rate
            series["emg"][r] = float(np.mean(out.emg))
            series["guide_power"][r] = out.guide_power
            series["episode"][r] = session
            series["joint_angle"][r] = out.joint_angle
            series["joint_angle_ref"][r] = out.joint_angle_ref
            if foot_loads is not None:
                series["foot_load"][r] = foot_loads(sim.data)
        if out.fall or not finite:
            falls += int(finite)
            nans += int(not finite)
            _add_counts(warnings, warning_counts(sim.data))
            _add_counts(safety, sim.safety.as_dict())
            speeds.extend(window_speeds(np.array(track), CONTROL_PERIOD_S, STALL_WINDOW_S).tolist())
            session += 1
            out = start(session)
            track = [float(out.com[0])]
    speeds.extend(window_speeds(np.array(track), CONTROL_PERIOD_S, STALL_WINDOW_S).tolist())
    _add_counts(warnings, warning_counts(sim.data))
    _add_counts(safety, sim.safety.as_dict())
    return Rollout(user=user, terrain=terrain, sim_s=n * CONTROL_PERIOD_S, sessions=session + 1, falls=falls,
                   nans=nans, warnings=warnings, safety=safety, mass_kg=mass, limit_nm=limit,
                   fatigue_end=[float(x) for x in sim.effort.fatigue], series=series,
                   window_speeds=speeds)


def mean_speed(com_x: np.ndarray, episode: np.ndarray, dt: float) -> float:
    """Mean forward speed (m/s): CoM x displacement within each session, summed, over the recorded time."""
    dist = 0.0
    for e in np.unique(episode):
        x = com_x[episode == e]
        dist += float(x[-1] - x[0])
    return dist / (len(com_x) * dt) if len(com_x) else math.nan


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _counts(r: Rollout) -> dict[str, Any]:
    return {"sim_s": r.sim_s, "sessions": r.sessions, "falls": r.falls, "nans": r.nans,
            "warnings": r.warning_total, "warning_kinds": r.warnings, "safety": r.safety,
            "windows": len(r.window_speeds),
            "slowest_window_mps": min(r.window_speeds) if r.window_speeds else math.nan,
            "stalled_windows": sum(v < MIN_WINDOW_SPEED_MPS for v in r.window_speeds)}


# ---------------------------------------------------------------------------- tasks (run in workers)
def task_gait(t: dict[str, Any]) -> dict[str, Any]:
    """Unassisted walking of one user on one terrain: speed, phase-averaged hip angle and moment, RMS figures.

    Returns profiles as lists of 50 bins on the planner's gait clock: ``hip_angle_deg`` (2 sides + mean),
    ``hip_moment_nm`` (per side, Nm, flexion positive; section 3's source, whose controller reads that
    clock) and ``hip_moment_nm_per_kg`` (mean of the sides); and under ``contact_cycle`` the angle and
    moment profiles on the gait lab's cycle from foot contact (``contact_clock``), section 1's source.
    """
    from olive_bench.sim.physiology import BASAL_W_PER_KG
    from olive_bench.sim.simulator import CONTROL_PERIOD_S

    r = rollout(t["user"], t["terrain"], {"kind": "zero"}, SETTLE_S + GAIT_RECORD_S, t["seed"], SETTLE_S,
                record_loads=True)
    s = r.series
    angle_prof = leg_profiles(np.degrees(s["joint_angle"][:, :, 0]), s["phase"])  # hips
    moment_prof = leg_profiles(s["hip_torque"], s["phase"])
    clock = contact_clock(s["foot_load"], s["episode"], s["phase"], CONTROL_PERIOD_S)
    contact_angle = leg_profiles(np.degrees(s["joint_angle"][:, :, 0]), clock["phase"])
    contact_moment = leg_profiles(s["hip_torque"], clock["phase"])
    weight_n = r.mass_kg * GRAVITY_MPS2
    return {
        **_counts(r),
        "mass_kg": r.mass_kg,
        "body_weight_n": weight_n,
        "speed_mps": mean_speed(s["com_x"], s["episode"], CONTROL_PERIOD_S),
        "hip_angle_deg": {"left": angle_prof[0].tolist(), "right": angle_prof[1].tolist(),
                          "mean": np.nanmean(angle_prof, axis=0).tolist()},
        "hip_moment_nm": moment_prof.tolist(),
        "hip_moment_nm_per_kg": (np.nanmean(moment_prof, axis=0) / r.mass_kg).tolist(),
        "hip_torque_rms_nm_per_kg": rms(s["hip_torque"]) / r.mass_kg,
        "guide_rms_n": [rms(s["guide"][:, 0]), rms(s["guide"][:, 1])],
        "guide_pitch_rms_nm": rms(s["guide"][:, 2]),
        "guide_vertical_rms_bw": rms(s["guide"][:, 1]) / weight_n,
        "guide_mean_power_w": float(np.mean(s["guide_power"])),
        "net_metabolic_w_per_kg": float(np.mean(s["metabolic"])) - BASAL_W_PER_KG,
        "contact_cycle": {
            "hip_angle_deg": {"left": contact_angle[0].tolist(), "right": contact_angle[1].tolist(),
                              "mean": np.nanmean(contact_angle, axis=0).tolist()},
            "hip_moment_nm_per_kg": (np.nanmean(contact_moment, axis=0) / r.mass_kg).tolist(),
            "cycles": clock["cycles"], "stance_fraction": clock["stance_fraction"],
            "planner_phase_at_contact": clock["planner_phase_at_contact"],
        },
    }


def task_robust(t: dict[str, Any]) -> dict[str, Any]:
    """One user x terrain x condition walking ``seconds``: falls, NaNs and MuJoCo warnings."""
    spec = {"kind": t["condition"]}
    if t["condition"] == "random":
        spec["seed"] = t["seed"]
    return _counts(rollout(t["user"], t["terrain"], spec, t["seconds"], t["seed"]))


def user_with_gait(user: str, gait: dict[str, float] | None) -> Any:
    """The suite user ``user``'s spec with the gait traits of ``gait`` replaced (``GaitTraits`` fields);
    the name itself where ``gait`` is empty or None."""
    if not gait:
        return user
    from olive_bench.specs import load_user

    spec = load_user(user)
    return dataclasses.replace(spec, gait=dataclasses.replace(spec.gait, **gait))


def task_controlled(t: dict[str, Any]) -> dict[str, Any]:
    """One controller for ``seconds``; means over the last ``window_s``: net metabolic rate (W/kg), mean
    EMG (MVC), mean |human hip torque| (Nm) and exo torque RMS (Nm). An optional ``gait`` ({trait: value})
    walks a variant of the user (``benchmarks/trait_sensitivity.py``)."""
    from olive_bench.sim.physiology import BASAL_W_PER_KG
    from olive_bench.sim.simulator import CONTROL_PERIOD_S

    record_from = t["seconds"] - t["window_s"]
    user = user_with_gait(t["user"], t.get("gait"))
    r = rollout(user, t["terrain"], t["controller"], t["seconds"], t["seed"], record_from)
    s = r.series
    return {
        **_counts(r),
        "mass_kg": r.mass_kg,
        "net_metabolic_w_per_kg": float(np.mean(s["metabolic"])) - BASAL_W_PER_KG,
        "emg_mvc": float(np.mean(s["emg"])),
        "hip_torque_abs_nm": float(np.mean(np.abs(s["hip_torque"]))),
        "exo_torque_rms_nm": rms(s["exo_torque"]),
        "speed_mps": mean_speed(s["com_x"], s["episode"], CONTROL_PERIOD_S),
    }


def task_fatigue(t: dict[str, Any]) -> dict[str, Any]:
    """Zero torque for ``seconds``; mean EMG (MVC), mean |hip torque| (Nm) and net metabolic rate (W/kg)
    in the first and the last ``window_s``."""
    from olive_bench.sim.physiology import BASAL_W_PER_KG

    r = rollout(t["user"], t["terrain"], {"kind": "zero"}, t["seconds"], t["seed"], 0.0)
    s = r.series
    w = steps_for(t["window_s"])
    windows = {"first": slice(0, w), "last": slice(len(s["emg"]) - w, None)}
    out: dict[str, Any] = {**_counts(r), "fatigue_end": r.fatigue_end}
    for label, sl in windows.items():
        out[label] = {"emg_mvc": float(np.mean(s["emg"][sl])),
                      "hip_torque_abs_nm": float(np.mean(np.abs(s["hip_torque"][sl]))),
                      "net_metabolic_w_per_kg": float(np.mean(s["metabolic"][sl])) - BASAL_W_PER_KG}
    return out


TASK_KINDS: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
    "gait": task_gait, "robust": task_robust, "controlled": task_controlled, "fatigue": task_fatigue,
}


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Worker entry point: run one task; an exception becomes an ``error`` entry, never a crash."""
    t0 = time.perf_counter()
    try:
        result = {"ok": True, **TASK_KINDS[task["kind"]](task)}
    except Exception as exc:  # noqa: BLE001 - reported, not swallowed
        result = {"ok": False, "error": error_summary(exc), "traceback": traceback.format_exc()}
    result["wall_s"] = time.perf_counter() - t0
    return result


def error_summary(exc: BaseException) -> str:
    """The exception and the last two frames of its traceback, on one line."""
    frames = traceback.extract_tb(exc.__traceback__)[-2:]
    where = " <- ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in reversed(frames))
    return f"{type(exc).__name__}: {exc} (at {where})" if where else f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------- task plan
SECTIONS = ("1", "2", "3", "4", "5")


def sections_needing(key: str) -> set[str]:
    """The sections whose figures use the task ``key`` (section 3's follow-up runs are planned by it)."""
    kind, rest = key.split("/", 1)
    if kind == "gait":
        return {"1", "3"} if rest == f"{REFERENCE_USER}/flat" else {"1"}
    if kind == "robust":
        return {"2"}
    if kind == "fatigue":
        return {"5"}
    if kind == "sweep":
        if rest.startswith("stairs/"):
            return {"5"}
        return {"4", "5"} if rest.startswith(f"flat/{REFERENCE_USER}/") else {"4"}
    raise ValueError(f"unknown task key {key!r}")


def sweep_run_tasks(terrain: str, user: str, grid: list[dict[str, Any]], user_seed: int, prefix: str = "",
                    gait: dict[str, float] | None = None) -> list[dict[str, Any]]:
    """Section 4's zero-torque run and one run of each timing profile of ``grid`` for ``user`` on ``terrain``
    (``SWEEP_RUN_S`` s from ``user_seed``), keyed ``<prefix>sweep/<terrain>/<user>/<profile>``; with
    ``gait``, the user's gait traits changed (``user_with_gait``)."""
    tasks = []
    for name, spec in [("zero", {"kind": "zero"})] + [(p["name"], {"kind": "timing", **p}) for p in grid]:
        task = {"key": f"{prefix}sweep/{terrain}/{user}/{name}", "kind": "controlled", "user": user,
                "terrain": terrain, "controller": spec, "profile": name, "seconds": SWEEP_RUN_S,
                "window_s": SWEEP_WINDOW_S, "seed": user_seed}
        if gait:
            task["gait"] = gait
        tasks.append(task)
    return tasks


def plan_tasks(args: argparse.Namespace, robust_users: tuple[str, ...], terrains: tuple[str, ...]
               ) -> list[dict[str, Any]]:
    """Every task that does not depend on another task's result, longest first within each section."""
    seed = args.seed
    tasks: list[dict[str, Any]] = []
    for terrain in terrains:
        tasks.append({"key": f"gait/{REFERENCE_USER}/{terrain}", "kind": "gait", "user": REFERENCE_USER,
                      "terrain": terrain, "seed": task_seed(seed, f"gait/{terrain}")})
    tasks.append({"key": "fatigue/P1/flat", "kind": "fatigue", "user": REFERENCE_USER, "terrain": "flat",
                  "seconds": FATIGUE_SESSION_FACTOR * args.minutes * 60.0, "window_s": FATIGUE_WINDOW_S,
                  "seed": task_seed(seed, "fatigue")})
    grid = sweep_grid(args.sweep_torque)
    for terrain, users in (("flat", SWEEP_USERS), ("stairs", (REFERENCE_USER,))):
        for user in users:
            user_seed = task_seed(seed, f"sweep/{terrain}/{user}")
            tasks.extend(sweep_run_tasks(terrain, user, grid, user_seed))
            tasks.append({"key": f"sweep/{terrain}/{user}/{DITHER}", "kind": "controlled", "user": user,
                          "terrain": terrain, "profile": DITHER, "seconds": SWEEP_RUN_S,
                          "controller": {"kind": "random", "seed": user_seed, "amplitude": DITHER_FRACTION},
                          "window_s": SWEEP_WINDOW_S, "seed": user_seed})
    for user in robust_users:
        for terrain in terrains:
            for cond in CONDITIONS:
                key = f"robust/{user}/{terrain}/{cond}"
                tasks.append({"key": key, "kind": "robust", "user": user, "terrain": terrain,
                              "condition": cond, "seconds": args.minutes * 60.0,
                              "seed": task_seed(seed, key)})
    wanted = set(args.sections)
    return [t for t in tasks if sections_needing(t["key"]) & wanted]


def assist_gain(gait_flat: dict[str, Any], harmonics: int | None = ASSIST_HARMONICS
                ) -> tuple[np.ndarray, float]:
    """The unassisted hip-moment profile (2, 50) in Nm and the gain k that makes its peak 0.2 Nm/kg.

    ``harmonics``: keep the profile's mean and first ``harmonics`` harmonics (None: the raw bins).
    """
    bio = np.asarray(gait_flat["hip_moment_nm"], dtype=float)
    if bio.shape != (2, N_BINS) or not np.isfinite(bio).all():
        raise ValueError(f"the unassisted hip-moment profile must be a finite (2, {N_BINS}) array (empty "
                         f"phase bins?); got shape {bio.shape}")
    if harmonics is not None:
        bio = periodic_harmonics(bio, harmonics)
    return bio, ASSIST_PEAK_NM_PER_KG * gait_flat["mass_kg"] / float(np.abs(bio).max())


def assist_tasks(gait_flat: dict[str, Any], seed: int) -> list[dict[str, Any]]:
    """Section 3's runs, built from the unassisted flat profile: zero torque, the profile and its negation
    (checked), and the raw-bin profile and its negation at the same peak (reported)."""
    bio, k = assist_gain(gait_flat)
    raw, k_raw = assist_gain(gait_flat, harmonics=None)
    specs = {"zero": {"kind": "zero"}, "profile": {"kind": "table", "table_nm": (k * bio).tolist()},
             "negated": {"kind": "table", "table_nm": (-k * bio).tolist()},
             "raw_profile": {"kind": "table", "table_nm": (k_raw * raw).tolist()},
             "raw_negated": {"kind": "table", "table_nm": (-k_raw * raw).tolist()}}
    run_seed = task_seed(seed, "assist")
    return [{"key": f"assist/P1/flat/{name}", "kind": "controlled", "user": REFERENCE_USER, "terrain": "flat",
             "controller": spec, "condition": name, "gain": k, "seconds": ASSIST_RUN_S,
             "window_s": ASSIST_WINDOW_S, "seed": run_seed} for name, spec in specs.items()]


def progress_text(task: dict[str, Any], res: dict[str, Any]) -> str:
    """One line about a finished task."""
    if not res.get("ok"):
        return f"ERROR {res.get('error', 'no result')}"
    base = (f"{res['sim_s']:.0f} s sim in {res['wall_s']:.1f} s wall; falls {res['falls']}, "
            f"NaN {res['nans']}, warnings {res['warnings']}")
    if task["kind"] == "gait":
        return f"{base}; speed {res['speed_mps']:.2f} m/s"
    if task["kind"] == "controlled":
        return f"{base}; net metabolic {res['net_metabolic_w_per_kg']:.3f} W/kg"
    return base


def follow_up_tasks(task: dict[str, Any], res: dict[str, Any], seed: int,
                    results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Tasks that become possible once ``task`` is done: section 3's runs after the flat gait.

    When they cannot be built, their results are recorded as errors in ``results`` instead.
    """
    if task["key"] != f"gait/{REFERENCE_USER}/flat":
        return []
    reason = "no unassisted flat profile (its run failed)"
    if res.get("ok"):
        try:
            return assist_tasks(res, seed)
        except Exception as exc:  # noqa: BLE001 - reported as the runs' error
            reason = f"cannot build section 3's runs: {error_summary(exc)}"
    for name in ASSIST_CONDITIONS:
        results[f"assist/P1/flat/{name}"] = {"ok": False, "error": reason, "wall_s": 0.0}
    print(f"      {reason}", flush=True)
    return []


def run_pool(queue: list[dict[str, Any]], workers: int, seed: int, results: dict[str, dict[str, Any]],
             attempts: dict[str, int], total: int, checkpoint: TaskCheckpoint | None = None
             ) -> list[dict[str, Any]]:
    """Run ``queue`` (and its follow-up tasks) in one spawned pool, filling ``results`` and ``attempts``
    and appending each finished task to ``checkpoint``.

    Returns the tasks to retry because a worker process died while they were pending.
    """
    retry: list[dict[str, Any]] = []
    pending: dict[Future[dict[str, Any]], dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:

        def submit(t: dict[str, Any]) -> None:
            attempts[t["key"]] = attempts.get(t["key"], 0) + 1
            try:
                pending[pool.submit(run_task, t)] = t
            except BrokenProcessPool:
                retry.append(t)

        for t in queue:
            submit(t)
        while pending:
            try:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
            except KeyboardInterrupt:  # stop the workers now instead of waiting for their tasks to end
                for proc in getattr(pool, "_processes", {}).values():
                    proc.terminate()
                raise
            for fut in done:
                task = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenProcessPool as exc:
                    if attempts[task["key"]] < MAX_ATTEMPTS:
                        retry.append(task)
                        continue
                    res = {"ok": False, "error": error_summary(exc), "wall_s": math.nan}
                except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be unpickled
                    res = {"ok": False, "error": error_summary(exc), "wall_s": math.nan}
                res["attempts"] = attempts[task["key"]]
                results[task["key"]] = res
                if checkpoint is not None:
                    checkpoint.add(task, res)
                print(f"[{len(results):3d}/{total}] {task['key']:<40} {progress_text(task, res)}", flush=True)
                for t in follow_up_tasks(task, res, seed, results):
                    submit(t)
    return retry


def task_total(tasks: list[dict[str, Any]]) -> int:
    """Number of tasks a run will finish: ``tasks``, and section 3's follow-ups when the flat gait is
    among them."""
    follow = any(t["key"] == f"gait/{REFERENCE_USER}/flat" for t in tasks)
    return len(tasks) + (len(ASSIST_CONDITIONS) if follow else 0)


CHECKPOINT_SUFFIX = ".tasks.jsonl"
"""The checkpoint of a run sits next to its ``--json`` file, with this suffix added to the name."""


def checkpoint_path(json_path: Path) -> Path:
    return json_path.with_name(json_path.name + CHECKPOINT_SUFFIX)


def code_fingerprint() -> str:
    """Hash of what a task's result depends on besides its parameters: the ``olive_bench`` package
    (sources, shipped motor memories), the suite specs, this script, and the Python, NumPy, MuJoCo and
    Gymnasium versions."""
    import olive_bench
    from olive_bench.specs import suite_dir

    h = hashlib.sha256()
    pkg, suite = Path(olive_bench.__file__).resolve().parent, suite_dir().resolve()
    files = [(pkg, f) for f in sorted(pkg.rglob("*")) if f.suffix in (".py", ".npz", ".toml")]
    files += [(suite, f) for f in sorted(suite.rglob("*.toml"))]
    files.append((Path(__file__).resolve().parent, Path(__file__).resolve()))
    for root, f in files:
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    vers = versions()
    h.update(repr([vers[k] for k in ("python", "numpy", "mujoco", "gymnasium")]).encode())
    return h.hexdigest()[:16]


def task_digest(task: dict[str, Any]) -> str:
    """Hash of a task's parameters (key, user, terrain, controller, durations, seed, ...)."""
    return hashlib.sha256(json.dumps(to_jsonable(task), sort_keys=True).encode()).hexdigest()[:16]


class TaskCheckpoint:
    """Finished task results on disk, one JSON line per task, appended as each task finishes.

    An interrupted or crashed run therefore loses no finished task, and the same command run again
    continues from them. The simulation is deterministic, so a stored result is the one a new run
    would compute: a line is reused only when its code fingerprint (``code_fingerprint``) and its
    task's parameters (``task_digest``) equal the current ones, and only if the task succeeded.
    Lines of other code, other sections or other seeds are kept in the file (never reused by this
    code): a run never deletes another run's finished results. Only lines cut short by a crash are
    dropped.
    """

    def __init__(self, path: Path, fingerprint: str) -> None:
        self.path = path
        self.fingerprint = fingerprint
        self._file: Any = None
        self._read: list[dict[str, Any]] | None = None
        """The lines ``load()`` read, kept for ``open()`` so that start-up parses the file once."""

    def records(self) -> list[dict[str, Any]]:
        """Every readable line of the file, of any code (a write cut short by a crash is skipped)."""
        if not self.path.is_file():
            return []
        found = []
        for line in self.path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and {"fingerprint", "key", "task", "result"} <= rec.keys():
                found.append(rec)
        return found

    def load(self) -> dict[str, tuple[str, dict[str, Any]]]:
        """``{task digest: (key, result)}`` of the reusable lines: successful tasks of this code."""
        found: dict[str, tuple[str, dict[str, Any]]] = {}
        self._read = self.records()
        for rec in self._read:
            result = rec["result"]
            if rec["fingerprint"] == self.fingerprint and isinstance(result, dict) and result.get("ok"):
                found[rec["task"]] = (rec["key"], result)
        return found

    def open(self) -> None:
        """Rewrite the file with its readable lines (atomically, so a torn last line goes), then append.
        Uses the lines ``load()`` read, if it ran (nothing writes the file in between)."""
        read, self._read = (self.records() if self._read is None else self._read), None
        lines = "".join(json.dumps(rec, allow_nan=False) + "\n" for rec in read)
        write_text_atomically(self.path, lines)
        self._file = self.path.open("a")

    def add(self, task: dict[str, Any], result: dict[str, Any]) -> None:
        """Append a finished task and flush it to disk."""
        if self._file is None or not result.get("ok"):
            return
        self._file.write(self._line(task["key"], task_digest(task), result))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _line(self, key: str, digest: str, result: dict[str, Any]) -> str:
        rec = {"fingerprint": self.fingerprint, "key": key, "task": digest, "result": to_jsonable(result)}
        return json.dumps(rec, allow_nan=False) + "\n"


def reused_results(tasks: list[dict[str, Any]], stored: dict[str, tuple[str, dict[str, Any]]], seed: int
                   ) -> tuple[dict[str, dict[str, Any]], list[dict[str, Any]]]:
    """Split ``tasks`` (with the follow-ups of reused ones) into stored results that can be reused
    (``{key: result}``, each marked ``reused``) and the tasks still to run."""
    results: dict[str, dict[str, Any]] = {}
    to_run: list[dict[str, Any]] = []
    todo = list(tasks)
    while todo:
        task = todo.pop(0)
        hit = stored.get(task_digest(task))
        if hit is None or hit[0] != task["key"]:
            to_run.append(task)
            continue
        results[task["key"]] = {**hit[1], "reused": True}
        todo.extend(follow_up_tasks(task, hit[1], seed, results))
    return results, to_run


def run_all(tasks: list[dict[str, Any]], workers: int, seed: int,
            checkpoint: TaskCheckpoint | None = None,
            reused: dict[str, dict[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """Run every task in spawned process pools, adding section 3's tasks once the flat gait is known.

    A task that raises comes back with ``ok`` False and an ``error``. When a worker process dies (the
    pool breaks), every unfinished task is retried in a new pool after ``RETRY_WAIT_S``, up to
    ``MAX_ATTEMPTS`` attempts in all; after that it is recorded as an error. ``reused``: results of
    earlier runs (``reused_results``) that are not run again; each new result is appended to
    ``checkpoint`` as it arrives. Returns ``{key: result}``.
    """
    results: dict[str, dict[str, Any]] = dict(reused or {})
    attempts: dict[str, int] = {}
    total = len(results) + task_total(tasks)
    queue = list(tasks)
    while queue:
        retry = run_pool(queue, workers, seed, results, attempts, total, checkpoint)
        queue = [t for t in retry if t["key"] not in results]
        if queue:
            print(f"      a worker process died; retrying {len(queue)} unfinished tasks in a new pool in "
                  f"{RETRY_WAIT_S:.0f} s", flush=True)
            time.sleep(RETRY_WAIT_S)
    return results


# ---------------------------------------------------------------------------- checks and analysis
@dataclasses.dataclass
class Check:
    """One figure against its bound. ``passed`` is None where the figure could not be measured."""

    section: str
    name: str
    value: str
    bound: str
    passed: bool | None

    @property
    def status(self) -> str:
        return "ERROR" if self.passed is None else ("PASS" if self.passed else "FAIL")


class MissingResult(RuntimeError):
    """A task a figure needs failed or did not run."""


def need(results: dict[str, dict[str, Any]], key: str) -> dict[str, Any]:
    res = results.get(key)
    if res is None or not res.get("ok"):
        raise MissingResult(f"{key}: {res.get('error') if res else 'did not run'}")
    return res


def in_band(x: float, lo: float, hi: float, tol: float = 0.0) -> bool:
    return lo - tol <= x <= hi + tol


def phase_in_band(ph: float, lo: float, hi: float, tol: float) -> bool:
    """Whether a phase lies in [lo - tol, hi + tol] around the cycle (wraps through 0)."""
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo) + tol
    d = abs((ph - centre + 0.5) % 1.0 - 0.5)
    return d <= half + 1e-9


def peak(profile: list[float], largest: bool, window: tuple[float, float] = (0.0, 1.0)
         ) -> tuple[float, float]:
    """(value, phase at the bin centre) of a profile's maximum (``largest``) or minimum, searched over the
    bins whose centres lie in ``window`` (fractions of the gait cycle)."""
    p = np.asarray(profile, dtype=float)
    centres = (np.arange(len(p)) + 0.5) / len(p)
    inside = np.flatnonzero((centres >= window[0]) & (centres <= window[1]))
    i = int(inside[np.nanargmax(p[inside]) if largest else np.nanargmin(p[inside])])
    return float(p[i]), (i + 0.5) / len(p)


def section_gait(results: dict[str, dict[str, Any]], terrains: tuple[str, ...]
                 ) -> tuple[dict[str, Any], list[Check]]:
    """Section 1's figures and checks from the unassisted gait runs."""
    g = need(results, f"gait/{REFERENCE_USER}/flat")
    lab = g["contact_cycle"]  # normative curves put 0 % at the foot's contact, not at a planned strike
    fig: dict[str, Any] = {"speed_mps": g["speed_mps"], "falls": g["falls"], "cycle": "foot contact",
                           "hip_angle_profile_deg": lab["hip_angle_deg"],
                           "hip_moment_profile_nm_per_kg": lab["hip_moment_nm_per_kg"],
                           "contact_cycles": lab["cycles"], "stance_fraction": lab["stance_fraction"],
                           "planner_phase_at_contact": lab["planner_phase_at_contact"],
                           "planner_clock": {"hip_angle_profile_deg": g["hip_angle_deg"],
                                             "hip_moment_profile_nm_per_kg": g["hip_moment_nm_per_kg"]}}
    checks: list[Check] = []
    ext, ext_ph = peak(lab["hip_angle_deg"]["mean"], largest=False)
    flx, flx_ph = peak(lab["hip_angle_deg"]["mean"], largest=True)
    fig.update(hip_extension_deg=ext, hip_extension_phase=ext_ph, hip_flexion_deg=flx,
               hip_flexion_phase=flx_ph)
    fig["planner_clock"].update(
        hip_extension_phase=peak(g["hip_angle_deg"]["mean"], largest=False)[1],
        hip_flexion_phase=peak(g["hip_angle_deg"]["mean"], largest=True)[1])
    for label, value, band in (("hip peak extension", ext, HIP_EXTENSION_DEG),
                               ("hip peak flexion", flx, HIP_FLEXION_DEG)):
        checks.append(Check("1", f"{label} (deg)", f"{value:+.1f} deg",
                            f"{band[0]:+.0f} to {band[1]:+.0f} deg +/- {ANGLE_TOLERANCE_DEG:.0f}",
                            in_band(value, *band, ANGLE_TOLERANCE_DEG)))
    for label, ph, band in (("hip peak extension timing", ext_ph, HIP_EXTENSION_PHASE),
                            ("hip peak flexion timing", flx_ph, HIP_FLEXION_PHASE)):
        checks.append(Check("1", label, f"{100 * ph:.0f} %",
                            f"{100 * band[0]:.0f}-{100 * band[1]:.0f} % +/- {100 * PHASE_TOLERANCE:.0f}",
                            phase_in_band(ph, *band, PHASE_TOLERANCE)))
    moment = circular_moving_average(np.asarray(lab["hip_moment_nm_per_kg"]), MOMENT_SMOOTHING_BINS).tolist()
    m_ext, m_ext_ph = peak(moment, largest=False, window=EXTENSOR_WINDOW)
    m_flx, m_flx_ph = peak(moment, largest=True, window=FLEXOR_WINDOW)
    raw_ext = peak(lab["hip_moment_nm_per_kg"], largest=False, window=EXTENSOR_WINDOW)
    raw_flx = peak(lab["hip_moment_nm_per_kg"], largest=True, window=FLEXOR_WINDOW)
    fig.update(extensor_peak_nm_per_kg=m_ext, extensor_peak_phase=m_ext_ph,
               flexor_peak_nm_per_kg=m_flx, flexor_peak_phase=m_flx_ph,
               moment_smoothing_bins=MOMENT_SMOOTHING_BINS,
               raw_extensor_peak_nm_per_kg=raw_ext[0], raw_extensor_peak_phase=raw_ext[1],
               raw_flexor_peak_nm_per_kg=raw_flx[0], raw_flexor_peak_phase=raw_flx[1])
    lo, hi = MOMENT_PEAK_NM_PER_KG
    (ext_lo, ext_hi), (flx_lo, flx_hi) = EXTENSOR_WINDOW, FLEXOR_WINDOW
    checks.append(Check("1", f"hip extensor moment peak |min| in {ext_lo:.0%}-{ext_hi:.0%}",
                        f"{m_ext:+.2f} Nm/kg @ {100 * m_ext_ph:.0f} %", f"{lo}-{hi} Nm/kg",
                        in_band(abs(m_ext), lo, hi)))
    checks.append(Check("1", f"hip flexor moment peak max in {flx_lo:.0%}-{flx_hi:.0%}",
                        f"{m_flx:+.2f} Nm/kg @ {100 * m_flx_ph:.0f} %", f"{lo}-{hi} Nm/kg",
                        in_band(abs(m_flx), lo, hi)))
    fig["hip_torque_rms_nm_per_kg"] = g["hip_torque_rms_nm_per_kg"]
    checks.append(Check("1", "human hip torque RMS", f"{g['hip_torque_rms_nm_per_kg']:.3f} Nm/kg",
                        f"< {HIP_TORQUE_RMS_MAX_NM_PER_KG} Nm/kg",
                        g["hip_torque_rms_nm_per_kg"] < HIP_TORQUE_RMS_MAX_NM_PER_KG))
    fig["guide"] = {}
    guide_bound = f"< {100 * GUIDE_VERTICAL_MAX_FRACTION:.0f} % BW"
    for terrain in terrains:
        name = f"guide vertical RMS, {terrain}"
        try:
            gt = need(results, f"gait/{REFERENCE_USER}/{terrain}")
        except MissingResult as exc:
            fig["guide"][terrain] = {"error": str(exc)}
            if terrain in GUIDE_BOUNDED_TERRAINS:
                checks.append(Check("1", name, "not measured", guide_bound, None))
            continue
        frac = gt["guide_vertical_rms_bw"]
        fig["guide"][terrain] = {"vertical_rms_bw": frac, "vertical_rms_n": gt["guide_rms_n"][1],
                                 "forward_rms_n": gt["guide_rms_n"][0],
                                 "pitch_rms_nm": gt["guide_pitch_rms_nm"],
                                 "mean_power_w": gt["guide_mean_power_w"], "falls": gt["falls"],
                                 "bounded": terrain in GUIDE_BOUNDED_TERRAINS}
        if terrain in GUIDE_BOUNDED_TERRAINS:
            checks.append(Check("1", name, f"{100 * frac:.1f} % BW ({gt['guide_rms_n'][1]:.1f} N)",
                                guide_bound, frac < GUIDE_VERTICAL_MAX_FRACTION))
    return fig, checks


def print_gait(results: dict[str, dict[str, Any]], fig: dict[str, Any], terrains: tuple[str, ...]) -> None:
    g = results[f"gait/{REFERENCE_USER}/flat"]
    print(f"  P1 unassisted on flat, {SETTLE_S:.0f} s settling then {GAIT_RECORD_S:.0f} s recorded "
          f"(mass {g['mass_kg']:.1f} kg, body weight {g['body_weight_n']:.0f} N, falls {g['falls']})")
    print(f"  mean speed from CoM x: {fig['speed_mps']:.3f} m/s (nominal {NOMINAL_SPEED_MPS} m/s)")
    print(f"  gait cycle from foot contact (> {CONTACT_THRESHOLD_N:.0f} N): {fig['contact_cycles']} cycles "
          f"(left, right), foot-off at {100 * fig['stance_fraction']:.1f} %; the foot lands at "
          f"{100 * fig['planner_phase_at_contact']:+.1f} % of the planner's cycle")
    for side in ("left", "right", "mean"):
        prof = g["contact_cycle"]["hip_angle_deg"][side]
        (lo, lo_ph), (hi, hi_ph) = peak(prof, False), peak(prof, True)
        print(f"  hip angle {side:<5}: min {lo:+6.1f} deg @ {100 * lo_ph:3.0f} %, "
              f"max {hi:+6.1f} deg @ {100 * hi_ph:3.0f} %")
    planned = fig["planner_clock"]
    print(f"  on the planner's clock instead: hip min @ {100 * planned['hip_extension_phase']:.0f} %, "
          f"max @ {100 * planned['hip_flexion_phase']:.0f} % (reported, not checked)")
    print(f"  hip moment (mean of sides, {fig['moment_smoothing_bins']}-bin moving average): extensor "
          f"peak {fig['extensor_peak_nm_per_kg']:+.3f} Nm/kg @ {100 * fig['extensor_peak_phase']:.0f} %, "
          f"flexor peak {fig['flexor_peak_nm_per_kg']:+.3f} Nm/kg @ {100 * fig['flexor_peak_phase']:.0f} % (DOMAIN.md: "
          f"extensor 2-12 %, flexor 50-56 %); unsmoothed {fig['raw_extensor_peak_nm_per_kg']:+.3f} @ "
          f"{100 * fig['raw_extensor_peak_phase']:.0f} % and {fig['raw_flexor_peak_nm_per_kg']:+.3f} @ "
          f"{100 * fig['raw_flexor_peak_phase']:.0f} % (reported)")
    print(f"  human hip torque RMS: {fig['hip_torque_rms_nm_per_kg']:.3f} Nm/kg; "
          f"net metabolic rate {g['net_metabolic_w_per_kg']:.3f} W/kg")
    print(f"  {'terrain':<8} {'vert RMS %BW':>12} {'vert RMS N':>10} {'fwd RMS N':>9} {'pitch RMS Nm':>12} "
          f"{'power W':>8} {'falls':>5}  bound")
    for terrain in terrains:
        row = fig["guide"].get(terrain, {})
        if "error" in row or not row:
            print(f"  {terrain:<8} ERROR {row.get('error', 'not run')}")
            continue
        bound = f"< {100 * GUIDE_VERTICAL_MAX_FRACTION:.0f} %" if row["bounded"] else "reported, no bound"
        print(f"  {terrain:<8} {100 * row['vertical_rms_bw']:12.2f} {row['vertical_rms_n']:10.1f} "
              f"{row['forward_rms_n']:9.1f} {row['pitch_rms_nm']:12.2f} {row['mean_power_w']:8.2f} "
              f"{row['falls']:5d}  {bound}")


def section_robust(results: dict[str, dict[str, Any]], users: tuple[str, ...], terrains: tuple[str, ...]
                   ) -> tuple[dict[str, Any], list[Check]]:
    """Section 2's table (user -> terrain -> condition -> counts) and its two checks: no fall, NaN or
    warning, and no stall (a ``STALL_WINDOW_S`` window slower than ``MIN_WINDOW_SPEED_MPS``)."""
    table: dict[str, Any] = {}
    totals = {"falls": 0, "nans": 0, "warnings": 0, "errors": 0, "sim_s": 0.0, "windows": 0,
              "stalled_windows": 0}
    stalled: list[str] = []
    slowest = (math.inf, "")
    for user in users:
        for terrain in terrains:
            for cond in CONDITIONS:
                res = results.get(f"robust/{user}/{terrain}/{cond}")
                cell: dict[str, Any]
                if res is None or not res.get("ok"):
                    cell = {"error": res.get("error") if res else "did not run"}
                    totals["errors"] += 1
                else:
                    cell = {k: res[k] for k in ("falls", "nans", "warnings", "warning_kinds", "sessions",
                                                "sim_s", "safety", "windows", "slowest_window_mps",
                                                "stalled_windows")}
                    for k in ("falls", "nans", "warnings", "sim_s", "windows", "stalled_windows"):
                        totals[k] += res[k]
                    name = f"{user}/{terrain}/{cond}"
                    if res["stalled_windows"]:
                        stalled.append(name)
                    if res["slowest_window_mps"] < slowest[0]:
                        slowest = (res["slowest_window_mps"], name)
                table.setdefault(user, {}).setdefault(terrain, {})[cond] = cell
    bad = totals["falls"] + totals["nans"] + totals["warnings"]
    value = f"{totals['falls']} falls, {totals['nans']} NaN, {totals['warnings']} warnings"
    if totals["errors"]:
        value += f", {totals['errors']} tasks errored"
    passed = None if totals["errors"] else bad == 0
    check = Check("2", "robustness: falls + NaN + warnings", value, "0", passed)
    if totals["windows"]:
        stall_value = (f"{totals['stalled_windows']} of {totals['windows']} windows in {len(stalled)} cells; "
                       f"slowest {slowest[0]:.2f} m/s ({slowest[1]})")
        stall_passed = None if totals["errors"] else totals["stalled_windows"] == 0
    else:
        stall_value, stall_passed = f"no complete {STALL_WINDOW_S:g} s window", None
    stall_check = Check("2", f"robustness: stalls ({STALL_WINDOW_S:g} s windows below "
                             f"{MIN_WINDOW_SPEED_MPS:g} m/s)", stall_value, "0", stall_passed)
    return {"table": table, "totals": totals, "stalled_cells": stalled,
            "slowest_window": {"mps": slowest[0], "cell": slowest[1]}}, [check, stall_check]


def print_robust(fig: dict[str, Any], users: tuple[str, ...], terrains: tuple[str, ...],
                 minutes: float) -> None:
    print(f"  {minutes:g} simulated min per cell; cell = falls/NaN/warnings, E = task error")
    for cond in CONDITIONS:
        print(f"  condition: {cond}")
        print("    " + f"{'user':<12}" + "".join(f"{t:>10}" for t in terrains))
        for user in users:
            cells = []
            for terrain in terrains:
                c = fig["table"][user][terrain][cond]
                cells.append("E" if "error" in c else f"{c['falls']}/{c['nans']}/{c['warnings']}")
            print("    " + f"{user:<12}" + "".join(f"{c:>10}" for c in cells))
    t = fig["totals"]
    print(f"  total: {t['falls']} falls, {t['nans']} NaN, {t['warnings']} MuJoCo warnings over "
          f"{t['sim_s'] / 60.0:.0f} simulated min; {t['errors']} tasks errored")
    for user, by_t in fig["table"].items():
        for terrain, by_c in by_t.items():
            for cond, c in by_c.items():
                if "error" in c:
                    print(f"    error {user}/{terrain}/{cond}: {c['error']}")
                elif c["warning_kinds"]:
                    print(f"    warnings {user}/{terrain}/{cond}: {c['warning_kinds']}")
    for name in fig["stalled_cells"]:
        user, terrain, cond = name.split("/")
        c = fig["table"][user][terrain][cond]
        print(f"    stalls {name}: {c['stalled_windows']} of {c['windows']} windows below "
              f"{MIN_WINDOW_SPEED_MPS:g} m/s, slowest {c['slowest_window_mps']:.2f} m/s")


def reduction_pct(c_ref: float, c: float) -> float:
    """100 (C_ref - C) / C_ref (%), NaN when the reference is not positive."""
    return 100.0 * (c_ref - c) / c_ref if c_ref > 0 else math.nan


def section_assist(results: dict[str, dict[str, Any]]) -> tuple[dict[str, Any], list[Check]]:
    """Section 3: assistance with the user's own profile and with its negation against zero torque."""
    runs = {name: need(results, f"assist/P1/flat/{name}") for name in ASSIST_CONDITIONS}
    c0, e0 = runs["zero"]["net_metabolic_w_per_kg"], runs["zero"]["emg_mvc"]
    gait = need(results, f"gait/{REFERENCE_USER}/flat")
    _, k = assist_gain(gait)
    _, k_raw = assist_gain(gait, harmonics=None)
    fig: dict[str, Any] = {"gain": k, "raw_gain": k_raw, "harmonics": ASSIST_HARMONICS,
                           "peak_nm": ASSIST_PEAK_NM_PER_KG * gait["mass_kg"],
                           "bio_hip_moment_nm": gait["hip_moment_nm"]}
    for name, r in runs.items():
        fig[name] = {"net_metabolic_w_per_kg": r["net_metabolic_w_per_kg"], "emg_mvc": r["emg_mvc"],
                     "reduction_pct": reduction_pct(c0, r["net_metabolic_w_per_kg"]),
                     "emg_change_pct": 100.0 * (r["emg_mvc"] - e0) / e0 if e0 > 0 else math.nan,
                     "hip_torque_abs_nm": r["hip_torque_abs_nm"], "exo_torque_rms_nm": r["exo_torque_rms_nm"],
                     "falls": r["falls"], "nans": r["nans"], "warnings": r["warnings"]}
    red_a, red_n = fig["profile"]["reduction_pct"], fig["negated"]["reduction_pct"]
    emg_ok = runs["profile"]["emg_mvc"] < e0 < runs["negated"]["emg_mvc"]
    fig["emg_direction_matches"] = emg_ok
    checks = [
        Check("3", "assistance: metabolic reduction", f"profile {red_a:+.1f} %, negated {red_n:+.1f} %",
              f"profile >= {ASSIST_MIN_REDUCTION_PCT:.0f} %, negated < 0 %",
              bool(red_a >= ASSIST_MIN_REDUCTION_PCT and red_n < 0.0)),
        Check("3", "assistance: EMG direction", f"profile {fig['profile']['emg_change_pct']:+.1f} %, negated "
              f"{fig['negated']['emg_change_pct']:+.1f} %", "profile < zero < negated", bool(emg_ok)),
    ]
    return fig, checks


def print_assist(fig: dict[str, Any]) -> None:
    print(f"  P1 flat, {ASSIST_RUN_S:.0f} s per condition from the same seed; means over the last "
          f"{ASSIST_WINDOW_S:.0f} s; profile = k * unassisted hip moment (mean + {fig['harmonics']} "
          f"harmonics), k = {fig['gain']:.4f}; raw_* = k_raw * the raw 50-bin moment, k_raw = "
          f"{fig['raw_gain']:.4f} (reported, not checked); every peak {ASSIST_PEAK_NM_PER_KG} Nm/kg = "
          f"{fig['peak_nm']:.2f} Nm")
    print(f"  {'condition':<11} {'net met W/kg':>12} {'reduction %':>11} {'EMG MVC':>9} {'EMG chg %':>9} "
          f"{'|hip tau| Nm':>12} {'exo RMS Nm':>10} {'falls':>5}")
    for name in ASSIST_CONDITIONS:
        r = fig[name]
        print(f"  {name:<11} {r['net_metabolic_w_per_kg']:12.4f} {r['reduction_pct']:11.2f} "
              f"{r['emg_mvc']:9.4f} {r['emg_change_pct']:9.2f} {r['hip_torque_abs_nm']:12.2f} "
              f"{r['exo_torque_rms_nm']:10.2f} {r['falls']:5d}")
    print(f"  EMG direction matches (lower with assistance, higher with the negated profile): "
          f"{'yes' if fig['emg_direction_matches'] else 'no'}")


def sweep_table(results: dict[str, dict[str, Any]], terrain: str, users: tuple[str, ...],
                grid: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """{profile name: {user: % net metabolic reduction against zero torque}}; NaN where a run failed."""
    table: dict[str, dict[str, float]] = {}
    for p in grid:
        table[p["name"]] = {}
        for user in users:
            zero = results.get(f"sweep/{terrain}/{user}/zero", {})
            run = results.get(f"sweep/{terrain}/{user}/{p['name']}", {})
            ok = zero.get("ok") and run.get("ok")
            table[p["name"]][user] = (reduction_pct(zero["net_metabolic_w_per_kg"],
                                                    run["net_metabolic_w_per_kg"]) if ok else math.nan)
    return table


def speed_tables(results: dict[str, dict[str, Any]], terrain: str, users: tuple[str, ...],
                 grid: list[dict[str, Any]]) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """Two {profile name: {user: %}} tables against the same user's zero-torque run: the change of mean
    speed over the averaging window, and the reduction of net cost of transport (net metabolic rate over
    mean speed, J/(kg m)). NaN where a run failed or does not record its speed (files written before 9bfd824)."""
    change: dict[str, dict[str, float]] = {}
    cot: dict[str, dict[str, float]] = {}
    for p in grid:
        change[p["name"]], cot[p["name"]] = {}, {}
        for user in users:
            zero = results.get(f"sweep/{terrain}/{user}/zero", {})
            run = results.get(f"sweep/{terrain}/{user}/{p['name']}", {})
            v0, v = zero.get("speed_mps", math.nan), run.get("speed_mps", math.nan)
            ok = bool(zero.get("ok") and run.get("ok")) and v0 > 0 and v > 0  # False for NaN
            change[p["name"]][user] = 100.0 * (v / v0 - 1.0) if ok else math.nan
            cot[p["name"]][user] = (reduction_pct(zero["net_metabolic_w_per_kg"] / v0,
                                                  run["net_metabolic_w_per_kg"] / v) if ok else math.nan)
    return change, cot


def has_nan(table: dict[str, dict[str, float]]) -> bool:
    """Whether any cell of a {profile: {user: value}} table is NaN (a failed or unrecorded run)."""
    return any(math.isnan(v) for row in table.values() for v in row.values())


def speed_changed_runs(change: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    """The cells of a speed-change table beyond +/- ``SPEED_CHANGE_FLAG_PCT``: profile, user, change (%)."""
    return [{"profile": p, "user": u, "speed_change_pct": v} for p, row in change.items()
            for u, v in row.items() if abs(v) > SPEED_CHANGE_FLAG_PCT]


def best_profiles(table: dict[str, dict[str, float]], users: tuple[str, ...]) -> dict[str, tuple[str, float]]:
    """Each user's best profile and its reduction (%)."""
    best = {}
    for user in users:
        name = max(table, key=lambda p: -math.inf if math.isnan(table[p][user]) else table[p][user])
        best[user] = (name, table[name][user])
    return best


def bests_record(best: dict[str, tuple[str, float]]) -> dict[str, dict[str, Any]]:
    """``best_profiles``'s result as the JSON figures hold it: {user: {"profile", "reduction_pct"}}."""
    return {u: {"profile": b[0], "reduction_pct": b[1]} for u, b in best.items()}


def format_bests(bests: dict[str, dict[str, Any]]) -> str:
    """One line of a ``bests_record``: each user's best profile and its reduction (%)."""
    return ", ".join(f"{u} {b['profile']} ({b['reduction_pct']:+.2f} %)" for u, b in bests.items())


def closest_to_universal(table: dict[str, dict[str, float]], users: tuple[str, ...]
                         ) -> tuple[str, dict[str, tuple[str, float]], dict[str, float]]:
    """The profile whose largest shortfall from a user's own best is smallest; the users' bests; and
    every profile's largest shortfall (percentage points)."""
    best = best_profiles(table, users)
    shortfall = {p: max(best[u][1] - row[u] for u in users) for p, row in table.items()}
    return min(shortfall, key=shortfall.get), best, shortfall


def noise_reference(results: dict[str, dict[str, Any]], terrain: str, users: tuple[str, ...]
                    ) -> dict[str, float]:
    """Apparent % reduction of the dither run (``DITHER_FRACTION``) against the sweep's zero run, per user
    (NaN where a run failed): how large a difference the sweep's single runs show without real assistance."""
    out = {}
    for user in users:
        a = results.get(f"sweep/{terrain}/{user}/zero", {})
        b = results.get(f"sweep/{terrain}/{user}/{DITHER}", {})
        out[user] = (reduction_pct(a["net_metabolic_w_per_kg"], b["net_metabolic_w_per_kg"])
                     if a.get("ok") and b.get("ok") else math.nan)
    return out


def slowed_runs(results: dict[str, dict[str, Any]], terrain: str, users: tuple[str, ...],
                grid: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The sweep runs whose slowest window is below ``SLOWED_RUN_FRACTION`` of their zero run's: profile,
    user, both slowest windows (m/s) and their ratio. Runs without the windows are skipped."""
    out = []
    for user in users:
        zero = results.get(f"sweep/{terrain}/{user}/zero", {})
        ref = zero.get("slowest_window_mps", math.nan) if zero.get("ok") else math.nan
        for p in grid:
            run = results.get(f"sweep/{terrain}/{user}/{p['name']}", {})
            v = run.get("slowest_window_mps", math.nan) if run.get("ok") else math.nan
            if v < SLOWED_RUN_FRACTION * ref:  # False when either is NaN
                out.append({"profile": p["name"], "user": user, "slowest_window_mps": v,
                            "zero_slowest_window_mps": ref, "ratio": v / ref})
    return out


def section_sweep(results: dict[str, dict[str, Any]], unit: str) -> tuple[dict[str, Any], list[Check]]:
    """Section 4: the personalisation sweep on P1-P6, flat, on the grid of torque ``unit``."""
    grid = sweep_grid(unit)
    for user in SWEEP_USERS:
        need(results, f"sweep/flat/{user}/zero")
    table = sweep_table(results, "flat", SWEEP_USERS, grid)
    failed = [f"{p}/{u}" for p, row in table.items() for u, v in row.items() if math.isnan(v)]
    if failed:
        raise MissingResult(f"{len(failed)} sweep runs failed, e.g. {failed[:3]}")
    universal, best, shortfall = closest_to_universal(table, SWEEP_USERS)
    fig = {"torque_unit": unit, "grid": grid, "reduction_pct": table,
           "best": bests_record(best),
           "largest_shortfall_pp": shortfall, "most_universal": universal,
           "noise_reference_pct": noise_reference(results, "flat", SWEEP_USERS),
           "falls": {u: sum(results[f"sweep/flat/{u}/{p}"]["falls"] for p in table) for u in SWEEP_USERS},
           "slowed_runs": slowed_runs(results, "flat", SWEEP_USERS, grid)}
    change, cot = speed_tables(results, "flat", SWEEP_USERS, grid)
    fig["speed_change_pct"] = change
    fig["speed_changed_runs"] = speed_changed_runs(change)
    fig["cost_of_transport_reduction_pct"] = cot
    if not has_nan(cot):
        cot_universal, cot_best, cot_shortfall = closest_to_universal(cot, SWEEP_USERS)
        fig["cost_of_transport"] = {
            "best": bests_record(cot_best),
            "most_universal": cot_universal, "largest_shortfall_pp": cot_shortfall[cot_universal]}
    check = Check("4", "personalisation: best single profile's shortfall",
                  f"{shortfall[universal]:.2f} pp ({universal})", f"> {PERSONALISATION_MARGIN_PP:.0f} pp",
                  shortfall[universal] > PERSONALISATION_MARGIN_PP)
    return fig, [check]


def print_sweep(fig: dict[str, Any]) -> None:
    users = SWEEP_USERS
    print(f"  flat, {SWEEP_RUN_S:.0f} s per run, net metabolic reduction (%) over the last "
          f"{SWEEP_WINDOW_S:.0f} s against zero torque, same user and seed; "
          f"profile = family, peak torque ({TORQUE_UNIT_TEXT[fig['torque_unit']]}), onset-peak-end %")
    print("  " + f"{'profile':<20}" + "".join(f"{u:>7}" for u in users) + f"{'max shortfall pp':>18}")
    for name, row in fig["reduction_pct"].items():
        print("  " + f"{name:<20}" + "".join(f"{row[u]:7.2f}" for u in users)
              + f"{fig['largest_shortfall_pp'][name]:18.2f}")
    print("  best: " + format_bests(fig["best"]))
    print(f"  closest to universal: {fig['most_universal']} (largest shortfall "
          f"{fig['largest_shortfall_pp'][fig['most_universal']]:.2f} pp); falls per user over the sweep: "
          + ", ".join(f"{u} {n}" for u, n in fig["falls"].items()))
    print(f"  noise reference (random dither within +/-{100 * DITHER_FRACTION:.0f} % of the limit, apparent "
          "reduction %): "
          + ", ".join(f"{u} {v:+.2f}" for u, v in fig["noise_reference_pct"].items()))
    print(f"  {format_slowed(fig.get('slowed_runs'), fig['reduction_pct'])}")
    print_speed_change(fig)


def print_speed_change(fig: dict[str, Any]) -> None:
    """Section 4's speed figures: runs whose mean speed changed, and the sweep read as cost of transport."""
    if "speed_changed_runs" not in fig:
        print("  speed of the sweep runs: not recorded in this file")
        return
    runs = fig["speed_changed_runs"]
    print(f"  speed changed (mean speed over the window more than {SPEED_CHANGE_FLAG_PCT:g} % from the user's "
          "zero-torque run; kept in the table): "
          + ("; ".join(f"{r['user']} {r['profile']} {r['speed_change_pct']:+.1f} %" for r in runs) or "none"))
    change = [abs(v) for row in fig["speed_change_pct"].values() for v in row.values() if not math.isnan(v)]
    if change:
        print(f"  |speed change| over the {len(change)} runs: median {np.median(change):.2f} %, "
              f"largest {max(change):.2f} %")
    cot = fig.get("cost_of_transport")
    if cot:
        print("  read as net cost of transport (J/(kg m), reported, not checked): best "
              + format_bests(cot["best"])
              + f"; closest to universal {cot['most_universal']} (largest shortfall "
              f"{cot['largest_shortfall_pp']:.2f} pp)")


def format_slowed(slowed: list[dict[str, Any]] | None, table: dict[str, dict[str, float]],
                  explain: bool = True) -> str:
    """One line on the slowed runs (``SLOWED_RUN_FRACTION``) of a sweep, with the criterion if ``explain``;
    ``slowed`` None: an older file without them."""
    head = "slowed runs" + (f" (slowest {STALL_WINDOW_S:g} s window below {SLOWED_RUN_FRACTION:g} of the "
                            "user's zero-torque run; kept in the table)" if explain else "")
    if slowed is None:
        return f"{head}: not recorded in this file"
    if not slowed:
        return f"{head}: none"
    return f"{head}: " + "; ".join(
        f"{r['user']} {r['profile']} {r['slowest_window_mps']:.2f} of {r['zero_slowest_window_mps']:.2f} m/s "
        f"({table[r['profile']][r['user']]:+.1f} %)" for r in slowed)


def section_fatigue(results: dict[str, dict[str, Any]]) -> tuple[dict[str, Any], list[Check]]:
    """Section 5a: EMG and hip torque early and late in a long zero-torque session."""
    r = need(results, "fatigue/P1/flat")
    first, last = r["first"], r["last"]
    fig = {"session_s": r["sim_s"], "first": first, "last": last, "fatigue_end": r["fatigue_end"],
           "falls": r["falls"],
           "emg_change_pct": 100.0 * (last["emg_mvc"] - first["emg_mvc"]) / first["emg_mvc"],
           "hip_torque_change_pct": 100.0 * (last["hip_torque_abs_nm"] - first["hip_torque_abs_nm"])
           / first["hip_torque_abs_nm"]}
    check = Check("5a", "fatigue raises EMG", f"{first['emg_mvc']:.4f} -> {last['emg_mvc']:.4f} MVC "
                  f"({fig['emg_change_pct']:+.1f} %)", "last 60 s > first 60 s",
                  last["emg_mvc"] > first["emg_mvc"])
    return fig, [check]


def print_fatigue(fig: dict[str, Any]) -> None:
    f, l_ = fig["first"], fig["last"]
    print(f"  P1 flat, zero torque, {fig['session_s'] / 60.0:.1f} simulated min (falls {fig['falls']}); "
          f"fatigue at the end {fig['fatigue_end'][0]:.4f} / {fig['fatigue_end'][1]:.4f} (left / right)")
    print(f"  {'window':<12} {'EMG MVC':>9} {'|hip tau| Nm':>12} {'net met W/kg':>12}")
    for label, w in (("first 60 s", f), ("last 60 s", l_)):
        print(f"  {label:<12} {w['emg_mvc']:9.4f} {w['hip_torque_abs_nm']:12.2f} "
              f"{w['net_metabolic_w_per_kg']:12.4f}")
    print(f"  EMG {fig['emg_change_pct']:+.2f} %, |hip torque| {fig['hip_torque_change_pct']:+.2f} %")


def section_stairs(results: dict[str, dict[str, Any]], unit: str) -> tuple[dict[str, Any], list[Check]]:
    """Section 5b: P1's best profile on stairs against its best on flat (grid of torque ``unit``)."""
    grid = sweep_grid(unit)
    need(results, f"sweep/stairs/{REFERENCE_USER}/zero")
    need(results, f"sweep/flat/{REFERENCE_USER}/zero")
    stairs = sweep_table(results, "stairs", (REFERENCE_USER,), grid)
    flat = sweep_table(results, "flat", (REFERENCE_USER,), grid)
    if any(math.isnan(row[REFERENCE_USER]) for tab in (stairs, flat) for row in tab.values()):
        raise MissingResult("some P1 sweep runs on flat or stairs failed")
    b_st = best_profiles(stairs, (REFERENCE_USER,))[REFERENCE_USER]
    b_fl = best_profiles(flat, (REFERENCE_USER,))[REFERENCE_USER]
    fig = {"reduction_pct": {p: row[REFERENCE_USER] for p, row in stairs.items()},
           "flat_reduction_pct": {p: row[REFERENCE_USER] for p, row in flat.items()},
           "best_stairs": {"profile": b_st[0], "reduction_pct": b_st[1]},
           "best_flat": {"profile": b_fl[0], "reduction_pct": b_fl[1]},
           "flat_best_on_stairs_pct": stairs[b_fl[0]][REFERENCE_USER],
           "noise_reference_pct": noise_reference(results, "stairs", (REFERENCE_USER,))[REFERENCE_USER],
           "falls": sum(results[f"sweep/stairs/{REFERENCE_USER}/{p}"]["falls"] for p in stairs),
           "torque_unit": unit}
    check = Check("5b", "terrain changes P1's best profile", f"flat {b_fl[0]}, stairs {b_st[0]}", "different",
                  b_st[0] != b_fl[0])
    return fig, [check]


def print_stairs(fig: dict[str, Any]) -> None:
    print(f"  P1 stairs, same grid ({fig['torque_unit']}) and timing as section 4 "
          f"(falls over the sweep {fig['falls']})")
    items = list(fig["reduction_pct"].items())
    for i in range(0, len(items), 4):
        print("  " + "   ".join(f"{n:<20}{v:+7.2f}" for n, v in items[i:i + 4]))
    st, fl = fig["best_stairs"], fig["best_flat"]
    print(f"  best on stairs: {st['profile']} ({st['reduction_pct']:+.2f} %); "
          f"best on flat: {fl['profile']} ({fl['reduction_pct']:+.2f} %), "
          f"which gives {fig['flat_best_on_stairs_pct']:+.2f} % on stairs")
    print(f"  noise reference (random dither within +/-{100 * DITHER_FRACTION:.0f} % of the limit, apparent "
          "reduction): "
          f"{fig['noise_reference_pct']:+.2f} %")


# ---------------------------------------------------------------------------- output
def git_commit() -> str:
    """The checkout's commit (``git describe --always --dirty``: short hash, ``-dirty`` with uncommitted
    changes to tracked files), or ``unknown`` outside a git checkout or without git."""
    import subprocess

    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=7"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def versions() -> dict[str, str]:
    import gymnasium

    import olive_bench

    return {"python": sys.version.split()[0], "numpy": np.__version__, "mujoco": mujoco.__version__,
            "gymnasium": gymnasium.__version__, "olive_bench": getattr(olive_bench, "__version__", "unknown"),
            "commit": git_commit(), "platform": platform.platform(), "cpus": str(os.cpu_count())}


def to_jsonable(x: Any) -> Any:
    """Numpy scalars and arrays to Python; NaN and infinities to None (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Write atomically (temporary file, then rename), creating the folder."""
    write_text_atomically(path, json.dumps(to_jsonable(payload), indent=1, allow_nan=False) + "\n")


def header(title: str) -> None:
    print(f"\n=== {title} " + "=" * max(0, 96 - len(title)), flush=True)


def report(name: str, title: str, analyse: Callable[[], tuple[dict[str, Any], list[Check]]],
           show: Callable[[dict[str, Any]], None], figures: dict[str, Any], checks: list[Check],
           fallback: list[Check]) -> dict[str, Any] | None:
    """Analyse and print one section; a missing run or an analysis error becomes ERROR checks, not a crash."""
    header(title)
    try:
        fig, new = analyse()
        show(fig)
    except Exception as exc:  # noqa: BLE001 - reported, the other sections still run
        print(f"  ERROR {error_summary(exc)}")
        figures[name] = {"error": error_summary(exc)}
        checks.extend(dataclasses.replace(c, value="not measured") for c in fallback)
        return None
    figures[name] = fig
    checks.extend(new)
    for c in new:
        print(f"  {c.status:<5} {c.name}: {c.value} (bound {c.bound})")
    return fig


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=None,
                        help=f"simulated minutes per robustness task (default {DEFAULT_MINUTES:g}, "
                             f"{QUICK_MINUTES:g} with --quick); the fatigue session lasts twice as long")
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run: {QUICK_MINUTES * 60:.0f} s robustness tasks, "
                             f"users {', '.join(QUICK_USERS)} only")
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON, help="where to write the figures "
                        f"(default {DEFAULT_JSON.relative_to(REPO_ROOT)})")
    parser.add_argument("--seed", type=int, default=0, help="base seed of every run (default 0)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--sweep-torque", default="limit", choices=SWEEP_TORQUE_UNITS,
                        help="unit of the sweep grid's peak torques: 'limit' (default, fractions of the "
                             "device's torque limit, the same Nm for every user) or 'per-kg' (Nm/kg, the "
                             "same for every user; capped by the heaviest user's limit)")
    parser.add_argument("--fresh", action="store_true",
                        help="run every task again instead of reusing the finished tasks of an earlier "
                             f"run of the same code (kept in the --json file's name + {CHECKPOINT_SUFFIX!r})")
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help="comma-separated sections to run and check (default all: 1,2,3,4,5)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a --json file that holds the figures of a run with other "
                             f"{', '.join('--' + a.replace('_', '-') for a in RUN_ARGUMENTS)}")
    args = parser.parse_args(argv)
    chosen = [x.strip() for x in args.sections.split(",") if x.strip()]
    bad = [x for x in chosen if x not in SECTIONS]
    if bad or not chosen:
        parser.error(f"--sections: unknown section(s) {', '.join(bad) or '(none given)'}; "
                     f"valid choices: {', '.join(SECTIONS)}")
    args.sections = tuple(x for x in SECTIONS if x in chosen)
    if args.minutes is None:
        args.minutes = QUICK_MINUTES if args.quick else DEFAULT_MINUTES
    if not args.minutes * 60.0 * FATIGUE_SESSION_FACTOR >= 2 * FATIGUE_WINDOW_S:
        parser.error(f"--minutes must be at least {FATIGUE_WINDOW_S / 60.0:g} so that the fatigue session "
                     f"holds two {FATIGUE_WINDOW_S:.0f} s windows; got {args.minutes}")
    if args.workers < 1:
        parser.error(f"--workers must be at least 1; got {args.workers}")
    clash = json_target_clash(args)
    if clash and not args.overwrite:
        parser.error(f"--json {args.json} {clash}; choose another --json, or pass --overwrite to replace it")
    return args


RUN_ARGUMENTS = ("sections", "seed", "quick", "minutes", "sweep_torque")
"""The arguments that define what a run measures; a --json file of a run with others is not replaced
unless --overwrite is given (its tasks stay in the checkpoint either way)."""


def json_target_clash(args: argparse.Namespace) -> str | None:
    """Why writing ``args.json`` would replace another run's figures, or None when it would not (no
    file yet, or a file of a run with the same ``RUN_ARGUMENTS``: the same command run again)."""
    if not args.json.exists():
        return None
    try:
        stored = json.loads(args.json.read_text())["arguments"]
    except (OSError, ValueError, KeyError, TypeError):
        return "exists and is not a figures file of this script"
    if not isinstance(stored, dict):
        return "exists and is not a figures file of this script"
    here = stored_arguments(args)
    differ = [f"--{k.replace('_', '-')} {_shown(stored.get(k, '(unset)'))} there, {_shown(here[k])} here"
              for k in RUN_ARGUMENTS if stored.get(k) != here[k]]
    if differ:
        return "holds the figures of another run (" + "; ".join(differ) + ")"
    return None


def stored_arguments(args: argparse.Namespace) -> dict[str, str]:
    """The arguments as the figures file records them (``"arguments"``): each value as ``str``."""
    return {k: str(v) for k, v in vars(args).items()}


def _shown(stored: Any) -> str:
    """An argument as the figures file stores it (``str`` of the value) in command-line form: a tuple
    of sections as ``1,3``, anything else as it is."""
    try:
        value = ast.literal_eval(stored)
    except (ValueError, SyntaxError, TypeError):
        return str(stored)
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(stored)


def main(argv: list[str] | None = None) -> int:
    from olive_bench.specs import terrain_names, user_names

    args = parse_args(argv)
    t_start = time.perf_counter()
    command = shlex.join([sys.executable, *(sys.argv if argv is None else [sys.argv[0], *argv])])
    vers = versions()
    print(f"command: {command}")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()))
    terrains = tuple(terrain_names())
    robust_users = QUICK_USERS if args.quick else tuple(user_names())
    tasks = plan_tasks(args, robust_users, terrains)
    print(f"sections {', '.join(args.sections)}: {task_total(tasks)} tasks on {args.workers} spawned workers"
          + (f"; robustness {args.minutes:g} simulated min per task for {', '.join(robust_users)}"
             if "2" in args.sections else "")
          + (f"; fatigue session {FATIGUE_SESSION_FACTOR * args.minutes:g} min"
             if "5" in args.sections else ""),
          flush=True)
    checkpoint = TaskCheckpoint(checkpoint_path(args.json), code_fingerprint())
    stored = {} if args.fresh else checkpoint.load()
    reused, tasks = reused_results(tasks, stored, args.seed)
    if reused:
        print(f"reusing {len(reused)} finished tasks of an earlier run of the same code from "
              f"{checkpoint.path} (--fresh runs them again)", flush=True)
    checkpoint.open()  # keeps every line: of this code, of other --sections or --seed, of other code
    # SIGTERM (kill, a batch system's stop) ends the run like Ctrl-C: the workers are stopped with it
    # instead of computing on as orphans
    previous_term = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    try:
        results = run_all(tasks, args.workers, args.seed, checkpoint, reused)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished tasks are kept in {checkpoint.path}; the same command "
              "continues from them", flush=True)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        checkpoint.close()

    figures: dict[str, Any] = {}
    checks: list[Check] = []
    gait_fallback = [Check("1", n, "", b, None) for n, b in (
        ("hip peak extension (deg)", "band"), ("hip peak flexion (deg)", "band"),
        ("hip moment peaks", "0.5-1.2 Nm/kg"), ("human hip torque RMS", "< 0.6 Nm/kg"))]
    if "1" in args.sections:
        report("1_gait", "1. Unassisted gait (P1)", lambda: section_gait(results, terrains),
               lambda f: print_gait(results, f, terrains), figures, checks, gait_fallback)
    if "2" in args.sections:
        report("2_robustness", "2. Robustness", lambda: section_robust(results, robust_users, terrains),
               lambda f: print_robust(f, robust_users, terrains, args.minutes), figures, checks,
               [Check("2", "robustness: falls + NaN + warnings", "", "0", None),
                Check("2", "robustness: stalls", "", "0", None)])
    if "3" in args.sections:
        report("3_assistance", "3. Assistance signal (P1, flat)", lambda: section_assist(results),
               print_assist, figures, checks,
               [Check("3", "assistance: metabolic reduction", "", ">= 8 %, negated < 0", None),
                Check("3", "assistance: EMG direction", "", "profile < zero < negated", None)])
    if "4" in args.sections:
        report("4_personalisation", "4. Personalisation sweep (P1-P6, flat)",
               lambda: section_sweep(results, args.sweep_torque),
               print_sweep, figures, checks,
               [Check("4", "personalisation: best single profile's shortfall", "", "> 2 pp", None)])
    if "5" in args.sections:
        report("5a_fatigue", "5a. Fatigue (P1, flat, zero torque)", lambda: section_fatigue(results),
               print_fatigue, figures, checks,
               [Check("5a", "fatigue raises EMG", "", "last 60 s > first 60 s", None)])
        report("5b_stairs", "5b. Terrain-dependent best profile (P1, stairs)",
               lambda: section_stairs(results, args.sweep_torque), print_stairs, figures, checks,
               [Check("5b", "terrain changes P1's best profile", "", "different", None)])

    wall = time.perf_counter() - t_start
    errors = {k: r["error"] for k, r in results.items() if not r.get("ok")}
    header("Summary")
    for k, e in errors.items():
        print(f"  task error {k}: {e}")
    for c in checks:
        print(f"  {c.status:<5} [{c.section}] {c.name}: {c.value} (bound {c.bound})")
    n_pass = sum(c.passed is True for c in checks)
    n_reused = sum(bool(r.get("reused")) for r in results.values())
    print(f"  {n_pass}/{len(checks)} PASS, {sum(c.passed is False for c in checks)} FAIL, "
          f"{sum(c.passed is None for c in checks)} ERROR; {len(errors)} task errors; wall time {wall:.0f} s"
          + (f" ({n_reused} of {len(results)} tasks reused from {checkpoint.path})" if n_reused else ""))
    payload = {
        "command": command, "versions": vers, "arguments": stored_arguments(args),
        "wall_s": wall, "checks": [dataclasses.asdict(c) | {"status": c.status} for c in checks],
        "figures": figures, "task_errors": errors,
        "tasks": results,
    }
    try:
        write_json(args.json, payload)
        print(f"  figures written to {args.json}")
    except OSError as exc:
        print(f"  could not write {args.json}: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
