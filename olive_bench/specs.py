"""Declarative suite content: users, terrains and the device, read from TOML files.

The files live in the top-level ``envs/`` folder of the repository (``users/``, ``terrains/``,
``devices/``) and ship inside the wheel as ``olive_bench/suite_data``. A user may point the suite at
a folder of their own with the ``OLIVE_BENCH_SUITE_DIR`` environment variable or the ``suite_dir``
argument of the loaders; that folder must have the same three sub-folders.

Every loader validates what it reads and raises :class:`SpecError` naming the file, the key, what
was expected and the valid choices.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

SEGMENT_KINDS = ("flat", "slope", "stairs", "cobbles")
SPLITS = ("train", "heldout")
SEXES = ("female", "male")


class SpecError(ValueError):
    """A suite file is missing, malformed, or holds a value out of range."""


@dataclasses.dataclass(frozen=True)
class GaitTraits:
    """How a user walks on level ground."""

    speed_mps: float
    """Preferred level walking speed (m/s)."""
    cadence_spm: float
    """Steps per minute on level ground."""
    stance_fraction: float
    """Foot-off as a fraction of the stride (normative about 0.59)."""
    step_asymmetry: float
    """(right - left) / mean step time; positive: the right step takes longer."""
    swing_timing: float
    """Shift of the swing knee's flexion peak (fraction of the gait cycle; normative 0): people differ in
    when they pull the leg through, and so in when assistance helps them most. The swing hip's peak is
    the same for everyone (``olive_bench.sim.human.HIP_PEAK_PHASE``)."""
    step_length_cv: float
    """Stride-to-stride variability: coefficient of variation of the wanted step length off stairs, drawn
    per step from the session's seed (healthy adults about 0.02 including timing; see GaitPlanner)."""


@dataclasses.dataclass(frozen=True)
class PhysiologyTraits:
    """Strength, fatigue and adaptation of a user."""

    strength_left: float
    """Joint torque capacity of the left leg relative to a healthy adult of the same build."""
    strength_right: float
    """Joint torque capacity of the right leg, same scale."""
    fatigue_rate_per_hour: float
    """Fatigue accrued per hour of walking at unassisted level-walking effort (0-1 scale); it raises EMG
    amplitude for the same force and lowers torque capacity (``olive_bench.sim.physiology``)."""
    adaptation_rate: float
    """Fraction of a steady assistance pattern the user absorbs into their own feedforward per stride."""


@dataclasses.dataclass(frozen=True)
class SensorTraits:
    """Per-user sensor nuisance levels."""

    imu_noise: float
    """Multiplier of the device's IMU noise density."""
    emg_noise: float
    """Multiplier of the EMG noise floor."""
    emg_gain_sd: float
    """Standard deviation of the log of the per-session electrode gain."""
    emg_drift_per_min: float
    """Standard deviation of the slow relative EMG amplitude drift per minute."""


@dataclasses.dataclass(frozen=True)
class UserSpec:
    """One simulated person."""

    name: str
    split: str
    description: str
    sex: str
    age_years: float
    height_m: float
    mass_kg: float
    gait: GaitTraits
    physiology: PhysiologyTraits
    sensors: SensorTraits


@dataclasses.dataclass(frozen=True)
class Segment:
    """One piece of a terrain lap.

    ``flat``: ``length_m``. ``slope``: ``length_m`` (horizontal) and ``angle_deg`` (positive uphill).
    ``stairs``: ``steps``, ``rise_m`` (negative for a descent) and ``tread_m``. ``cobbles``:
    ``length_m``, ``stone_min_m``, ``stone_max_m``, ``stone_size_m``.
    """

    kind: str
    length_m: float = 0.0
    angle_deg: float = 0.0
    steps: int = 0
    rise_m: float = 0.0
    tread_m: float = 0.0
    stone_min_m: float = 0.0
    stone_max_m: float = 0.0
    stone_size_m: float = 0.0

    @property
    def horizontal_length_m(self) -> float:
        """Horizontal extent of the segment (m)."""
        return self.steps * self.tread_m if self.kind == "stairs" else self.length_m


@dataclasses.dataclass(frozen=True)
class TerrainSpec:
    """A lap of segments that repeats without end."""

    name: str
    description: str
    segments: tuple[Segment, ...]


@dataclasses.dataclass(frozen=True)
class DeviceSpec:
    """The bilateral hip exoskeleton."""

    name: str
    description: str
    pelvis_mass_kg: float
    thigh_cuff_mass_kg: float
    torque_limit_nm: float
    bandwidth_hz: float
    rate_limit_nm_per_s: float
    rom_flexion_limit_deg: float
    rom_extension_limit_deg: float


def suite_dir(override: str | os.PathLike[str] | None = None) -> Path:
    """The folder holding ``users/``, ``terrains/`` and ``devices/``.

    Order: the argument, then ``OLIVE_BENCH_SUITE_DIR``, then the copy shipped in the package.
    """
    chosen = override if override is not None else os.environ.get("OLIVE_BENCH_SUITE_DIR")
    if chosen is not None:
        path = Path(chosen)
        if not (path / "users").is_dir():
            raise SpecError(f"suite folder {path} has no users/ sub-folder; expected users/, terrains/, devices/")
        return path
    return Path(str(resources.files("olive_bench.suite_data")))


def _names(kind: str, folder: str | os.PathLike[str] | None) -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in (suite_dir(folder) / kind).glob("*.toml")))


def user_names(folder: str | os.PathLike[str] | None = None) -> tuple[str, ...]:
    """Names of every user in the suite, sorted."""
    return _names("users", folder)


def terrain_names(folder: str | os.PathLike[str] | None = None) -> tuple[str, ...]:
    """Names of every terrain in the suite, sorted."""
    return _names("terrains", folder)


def _read(kind: str, name: str, folder: str | os.PathLike[str] | None) -> tuple[Path, dict[str, Any]]:
    path = suite_dir(folder) / kind / f"{name}.toml"
    if not path.is_file():
        valid = ", ".join(_names(kind, folder))
        raise SpecError(f"unknown {kind[:-1]} {name!r}; valid choices: {valid}")
    try:
        with path.open("rb") as fh:
            return path, tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from exc


def _take(path: Path, table: dict[str, Any], key: str, lo: float, hi: float) -> float:
    if key not in table:
        raise SpecError(f"{path}: missing key {key!r}")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{path}: {key!r} must be a number, got {value!r}")
    if not lo <= value <= hi:
        raise SpecError(f"{path}: {key!r} = {value} is outside [{lo}, {hi}]")
    return float(value)


def _choice(path: Path, table: dict[str, Any], key: str, choices: tuple[str, ...]) -> str:
    value = table.get(key)
    if value not in choices:
        raise SpecError(f"{path}: {key!r} = {value!r}; valid choices: {', '.join(choices)}")
    return str(value)


def _section(path: Path, table: dict[str, Any], key: str) -> dict[str, Any]:
    section = table.get(key)
    if not isinstance(section, dict):
        raise SpecError(f"{path}: missing table [{key}]")
    return section


@functools.cache
def _load_user(name: str, folder: str | None) -> UserSpec:
    path, t = _read("users", name, folder)
    g, p, s = (_section(path, t, k) for k in ("gait", "physiology", "sensors"))
    return UserSpec(
        name=str(t.get("name", name)),
        split=_choice(path, t, "split", SPLITS),
        description=str(t.get("description", "")),
        sex=_choice(path, t, "sex", SEXES),
        age_years=_take(path, t, "age_years", 5, 110),
        height_m=_take(path, t, "height_m", 1.2, 2.2),
        mass_kg=_take(path, t, "mass_kg", 30, 180),
        gait=GaitTraits(
            speed_mps=_take(path, g, "speed_mps", 0.3, 2.0),
            cadence_spm=_take(path, g, "cadence_spm", 60, 150),
            stance_fraction=_take(path, g, "stance_fraction", 0.52, 0.72),
            step_asymmetry=_take(path, g, "step_asymmetry", -0.25, 0.25),
            swing_timing=_take(path, g, "swing_timing", -0.06, 0.06),
            step_length_cv=_take(path, g, "step_length_cv", 0.0, 0.05),
        ),
        physiology=PhysiologyTraits(
            strength_left=_take(path, p, "strength_left", 0.2, 2.0),
            strength_right=_take(path, p, "strength_right", 0.2, 2.0),
            fatigue_rate_per_hour=_take(path, p, "fatigue_rate_per_hour", 0.0, 1.0),
            adaptation_rate=_take(path, p, "adaptation_rate", 0.0, 1.0),
        ),
        sensors=SensorTraits(
            imu_noise=_take(path, s, "imu_noise", 0.0, 10.0),
            emg_noise=_take(path, s, "emg_noise", 0.0, 10.0),
            emg_gain_sd=_take(path, s, "emg_gain_sd", 0.0, 1.0),
            emg_drift_per_min=_take(path, s, "emg_drift_per_min", 0.0, 0.1),
        ),
    )


def load_user(name: str, folder: str | os.PathLike[str] | None = None) -> UserSpec:
    """Read ``users/<name>.toml``."""
    return _load_user(name, None if folder is None else str(folder))


def _segment(path: Path, i: int, raw: Any) -> Segment:
    if not isinstance(raw, dict):
        raise SpecError(f"{path}: segment {i} must be a table, got {raw!r}")
    kind = _choice(path, raw, "kind", SEGMENT_KINDS)
    where = Path(f"{path} segment {i}")
    if kind == "flat":
        return Segment(kind, length_m=_take(where, raw, "length_m", 0.5, 500))
    if kind == "slope":
        return Segment(
            kind,
            length_m=_take(where, raw, "length_m", 1.0, 500),
            angle_deg=_take(where, raw, "angle_deg", -15, 15),
        )
    if kind == "stairs":
        steps = _take(where, raw, "steps", 1, 40)
        if steps != int(steps):
            raise SpecError(f"{where}: 'steps' must be a whole number, got {steps}")
        return Segment(
            kind,
            steps=int(steps),
            rise_m=_take(where, raw, "rise_m", -0.2, 0.2),
            tread_m=_take(where, raw, "tread_m", 0.24, 0.4),
        )
    lo = _take(where, raw, "stone_min_m", 0.0, 0.05)
    hi = _take(where, raw, "stone_max_m", lo, 0.05)
    return Segment(
        kind,
        length_m=_take(where, raw, "length_m", 1.0, 500),
        stone_min_m=lo,
        stone_max_m=hi,
        stone_size_m=_take(where, raw, "stone_size_m", 0.04, 0.3),
    )


@functools.cache
def _load_terrain(name: str, folder: str | None) -> TerrainSpec:
    path, t = _read("terrains", name, folder)
    raw = t.get("segments")
    if not isinstance(raw, list) or not raw:
        raise SpecError(f"{path}: 'segments' must be a non-empty array of tables")
    segments = tuple(_segment(path, i, s) for i, s in enumerate(raw))
    if segments[0].kind != "flat":
        raise SpecError(f"{path}: the first segment must be 'flat' (the walker starts on level ground)")
    return TerrainSpec(name=str(t.get("name", name)), description=str(t.get("description", "")), segments=segments)


def load_terrain(name: str, folder: str | os.PathLike[str] | None = None) -> TerrainSpec:
    """Read ``terrains/<name>.toml``."""
    return _load_terrain(name, None if folder is None else str(folder))


@functools.cache
def _load_device(name: str, folder: str | None) -> DeviceSpec:
    path, t = _read("devices", name, folder)
    return DeviceSpec(
        name=str(t.get("name", name)),
        description=str(t.get("description", "")),
        pelvis_mass_kg=_take(path, t, "pelvis_mass_kg", 0.0, 20.0),
        thigh_cuff_mass_kg=_take(path, t, "thigh_cuff_mass_kg", 0.0, 5.0),
        torque_limit_nm=_take(path, t, "torque_limit_nm", 0.1, 100.0),
        bandwidth_hz=_take(path, t, "bandwidth_hz", 1.0, 200.0),
        rate_limit_nm_per_s=_take(path, t, "rate_limit_nm_per_s", 1.0, 1e5),
        rom_flexion_limit_deg=_take(path, t, "rom_flexion_limit_deg", 30.0, 140.0),
        rom_extension_limit_deg=_take(path, t, "rom_extension_limit_deg", -60.0, 0.0),
    )


def load_device(name: str = "hip_exo", folder: str | os.PathLike[str] | None = None) -> DeviceSpec:
    """Read ``devices/<name>.toml``."""
    return _load_device(name, None if folder is None else str(folder))
