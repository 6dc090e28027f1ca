"""Gait events from ground contact, detected the way a gait lab detects them on force plates.

The simulated user's gait planner keeps its own clock (``StepOutput.gait_phase``: 0 at the planned
heel strike, 1 at the next one). A gait lab has no such clock: it marks initial contact and foot-off
where the ground reaction force under a foot crosses a small threshold, and normative curves
(DOMAIN.md section 1: 0 % = heel strike) are expressed on that cycle. A foot that lands a little
before or after its planned strike shifts every timing read on the planner's clock, so comparisons
with normative timing use the contact cycle built here.

The event detection here only reads the physics. ``FootLoads`` is also what the simulated user feels:
its gait planner ends a step when the swing foot carries weight early in terminal swing
(``olive_bench.sim.human.EARLY_STRIKE_LOAD_FRACTION``), so this file is part of the motor memories'
fingerprint. The module also holds the two steps that turn a series into a gait-lab curve: the mean
per phase bin, and the circular moving average by which such curves are low-pass filtered.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise
from typing import Final

import mujoco
import numpy as np
from mypy_extensions import mypyc_attr

from olive_bench.sim.kernels import contact_force_function, kernels

CONTACT_THRESHOLD_N: Final = 20.0
"""Normal force (N) above which a foot counts as loaded. Force-plate event detection uses thresholds
of about 10-50 N (unverified typical values); 20 N is about 3 % of the lightest user's weight."""
MIN_UNLOADED_S: Final = 0.25
"""A foot must have been unloaded this long (s) before a load starts a new cycle. Shorter unloaded
spells are the rebound of a landing, not a swing. Measured on flat ground (``benchmarks/contact_spells.py``:
nine users, zero torque, 25 s after 5 s, seed 0): rebounds last at most 0.15 s (the hemiparetic user's
paretic foot; 0.19 s before the motor memory change of 2026-12-16), swings at least 0.36 s. On stairs
and the course rebounds reach 0.29 s and swings can be as short as 0.30 s, so there no threshold
cleanly separates the two."""


@mypyc_attr(serializable=True)
class FootLoads:
    """Sum of the normal contact forces (N) on each foot's geoms, left then right; with
    ``loads_and_heights``, also where each foot touches the ground."""

    def __init__(self, model: mujoco.MjModel, foot_bodies: Sequence[int]) -> None:
        body_of = np.asarray(model.geom_bodyid)
        self._side_of_geom = {int(g): side for side, b in enumerate(foot_bodies)
                              for g in np.flatnonzero(body_of == b)}
        codes = bytearray(model.ngeom)
        for g, side in self._side_of_geom.items():
            codes[g] = side + 1
        self._foot_side = bytes(codes)
        """Per geom: 1 for the left foot's, 2 for the right foot's, else 0 (``kernels.foot_loads``)."""
        self._model = model
        self._force = np.zeros(6)

    def __call__(self, data: mujoco.MjData) -> tuple[float, float]:
        return self.loads_and_heights(data)[0]

    def loads_and_heights(self, data: mujoco.MjData) -> tuple[tuple[float, float], tuple[float, float]]:
        """Each foot's load (N) and the height (m, world z) of its contacts, weighted by their normal
        forces; the height is NaN for a foot without load."""
        force_function = contact_force_function()
        if force_function is not None:  # the same loop in C, reading MuJoCo's structs
            assert kernels is not None
            return kernels.foot_loads(force_function, self._model._address, data._address, self._foot_side)
        return self._loads_and_heights_reference(data)

    def _loads_and_heights_reference(self, data: mujoco.MjData) -> tuple[tuple[float, float], tuple[float, float]]:
        """``loads_and_heights`` in Python: the reference that the compiled scan reproduces."""
        load, moment = [0.0, 0.0], [0.0, 0.0]
        n = data.ncon
        if not n:
            return (0.0, 0.0), (math.nan, math.nan)
        side_of, f = self._side_of_geom, self._force
        contact = data.contact
        # the geom pairs and heights of all contacts in one read (a per-contact data.contact[i] costs
        # about 1 us each)
        heights_all = contact.pos[:n, 2].tolist()
        for i, (geom1, geom2) in enumerate(contact.geom[:n].tolist()):
            side = side_of.get(geom1, side_of.get(geom2))
            if side is not None:
                mujoco.mj_contactForce(self._model, data, i, f)
                fn = float(f[0])
                load[side] += fn
                moment[side] += fn * heights_all[i]
        return (load[0], load[1]), (moment[0] / load[0] if load[0] > 0.0 else math.nan,
                                    moment[1] / load[1] if load[1] > 0.0 else math.nan)


def contact_events(loaded: np.ndarray, min_unloaded_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial contacts and foot-offs of one foot from its per-step contact state.

    Args:
        loaded: (n,) bool, whether the foot's load exceeds the threshold at each step.
        min_unloaded_steps: unloaded steps needed before a load counts as a new initial contact; an
            unloaded spell shorter than this (a landing's rebound) neither ends a stance nor starts one.

    Returns:
        (initial_contacts, foot_offs): step indices; an initial contact is the first loaded step after
        an unloaded spell of at least ``min_unloaded_steps``, a foot-off the first step of such a spell.
        A spell that runs into the series' start counts as long enough only if it has the length.
    """
    loaded = np.asarray(loaded, dtype=bool)
    starts, offs = [], []
    unloaded_run = 0
    stance_open = False
    last_loaded = -1
    for k, on in enumerate(loaded.tolist()):
        if on:
            if unloaded_run >= min_unloaded_steps:
                if stance_open:
                    offs.append(last_loaded + 1)
                starts.append(k)
                stance_open = True
            unloaded_run = 0
            last_loaded = k
        else:
            unloaded_run += 1
    if stance_open and unloaded_run >= min_unloaded_steps:
        offs.append(last_loaded + 1)
    return np.array(starts, dtype=int), np.array(offs, dtype=int)


def landing_steps(loaded: np.ndarray, first: int, airborne_steps: int, hold_steps: int
                  ) -> list[tuple[int, bool]]:
    """Every landing of either foot: (step, whether it lifted off again), foot by foot in step order.

    Args:
        loaded: (n, 2) bool, whether each foot's load exceeds ``CONTACT_THRESHOLD_N`` at each step.
        first: first step at which a landing is counted.
        airborne_steps: unloaded steps needed just before a loaded step for it to be a landing.
        hold_steps: a landing whose foot is unloaded at any of its first ``hold_steps`` steps (the
            landing step included) lifted off again.
    """
    out = []
    for side in range(loaded.shape[1]):
        col = loaded[:, side]
        for k in range(max(first, airborne_steps), len(col) - hold_steps):
            if col[k] and not col[k - airborne_steps:k].any():
                out.append((k, not col[k:k + hold_steps].all()))
    return out


def landings_and_relifts(loaded: np.ndarray, first: int, airborne_steps: int, hold_steps: int
                         ) -> tuple[int, int]:
    """The number of landings of both feet and of those that lifted off again (``landing_steps``)."""
    steps = landing_steps(loaded, first, airborne_steps, hold_steps)
    return len(steps), sum(lifted for _, lifted in steps)


def cycle_phase(n: int, initial_contacts: np.ndarray) -> np.ndarray:
    """Phase (n,) in [0, 1) of each step on the contact cycle: 0 at an initial contact, rising linearly
    to the next one; NaN before the first and from the last initial contact on (incomplete cycles)."""
    phase = np.full(n, np.nan)
    for a, b in pairwise(initial_contacts):
        phase[a:b] = (np.arange(a, b) - a) / (b - a)
    return phase


def stance_fractions(initial_contacts: np.ndarray, foot_offs: np.ndarray) -> np.ndarray:
    """Foot-off time as a fraction of each complete cycle (one value per cycle with a foot-off inside)."""
    out = []
    for a, b in pairwise(initial_contacts):
        inside = foot_offs[(foot_offs > a) & (foot_offs < b)]
        if inside.size:
            out.append((inside[0] - a) / (b - a))
    return np.array(out)


def phase_binned_mean(values: np.ndarray, phase: np.ndarray, bins: int) -> np.ndarray:
    """Mean of ``values`` (n,) in ``bins`` equal bins of ``phase`` (n,) in [0, 1); NaN in an empty bin."""
    idx = np.clip((np.asarray(phase) * bins).astype(int), 0, bins - 1)
    total = np.bincount(idx, weights=np.asarray(values, dtype=float), minlength=bins)
    count = np.bincount(idx, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def circular_moving_average(profile: np.ndarray, width: int) -> np.ndarray:
    """Moving average over ``width`` (odd) bins along the last axis of a periodic profile (..., bins):
    the first bin's window wraps round to the last bins, as a gait cycle does."""
    if width < 1 or width % 2 == 0:
        raise ValueError(f"width must be a positive odd number of bins, got {width}")
    p = np.asarray(profile, dtype=float)
    half = width // 2
    total: np.ndarray = sum(np.roll(p, k, axis=-1) for k in range(-half, half + 1))  # type: ignore[assignment]
    return total / width
