"""Shipped motor memories: the simulated users' practised torque patterns, one file per user and terrain.

Practising takes one lap of walking per user and terrain (seconds of compute), so the results ship
with the package in ``olive_bench/sim/motor_memory/`` and load instantly. Each file records a
fingerprint of the simulator's source and of the specs it was computed from; a file whose
fingerprint does not match is ignored and the memory is recomputed (and the test suite fails, so a
change to the simulator cannot ship stale memories). Regenerate all files with::

    python -m olive_bench.sim.memory_store
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

from olive_bench.specs import DeviceSpec, TerrainSpec, UserSpec

_SOURCES = ("human.py", "simulator.py", "model.py", "terrain.py", "physiology.py", "gait_events.py",
            "trunk_balance.py", "_kernels.c")
FIELDS = ("base", "push", "lift")
"""The memory's arrays."""
SCALARS = ("warmup_falls", "reference_activation", "reference_net_power_w", "pace_step", "pace_push")
"""Its scalars: falls while practising, the practice walk's mean muscle activation and mean net joint
power (W), and the pace regulator's step-length multiple and push (N) at the end of it."""


def store_dir() -> Path:
    """Folder of the shipped memory files."""
    return Path(str(resources.files("olive_bench.sim"))) / "motor_memory"


def fingerprint(user: UserSpec, device: DeviceSpec, terrain: TerrainSpec) -> str:
    """Hash of the simulator's source files and of the three specs."""
    h = hashlib.sha256()
    sim_dir = Path(__file__).parent
    for name in _SOURCES:
        h.update((sim_dir / name).read_bytes())
    h.update(repr((user, device, terrain)).encode())
    return h.hexdigest()[:16]


def path_for(user: UserSpec, device: DeviceSpec, terrain: TerrainSpec) -> Path:
    return store_dir() / f"{user.name}__{terrain.name}__{device.name}.npz"


def load(user: UserSpec, device: DeviceSpec, terrain: TerrainSpec) -> dict[str, np.ndarray] | None:
    """The stored arrays, or None when there is no file or it is stale."""
    path = path_for(user, device, terrain)
    if not path.is_file():
        return None
    with np.load(path) as f:
        if str(f["fingerprint"]) != fingerprint(user, device, terrain):
            return None
        if any(k not in f for k in (*FIELDS, *SCALARS)):
            return None  # written by an older version of the store
        return {k: f[k].copy() for k in (*FIELDS, *SCALARS)}


def save(user: UserSpec, device: DeviceSpec, terrain: TerrainSpec, arrays: dict[str, np.ndarray]) -> Path:
    """Write atomically (temporary file, then rename)."""
    path = path_for(user, device, terrain)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    os.close(fd)
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, fingerprint=np.array(fingerprint(user, device, terrain)), **arrays)
    os.replace(tmp, path)
    return path


def _regenerate(pair: tuple[str, str]) -> str:
    from olive_bench.sim.simulator import practise_memory
    from olive_bench.specs import load_device, load_terrain, load_user

    user, terrain = load_user(pair[0]), load_terrain(pair[1])
    device = load_device()
    mem = practise_memory(user, device, terrain)
    save(user, device, terrain, {k: np.asarray(getattr(mem, k)) for k in (*FIELDS, *SCALARS)})
    return f"{pair[0]:12s} {pair[1]:8s} falls while practising: {mem.warmup_falls}"


def main(argv: list[str] | None = None) -> int:
    """Regenerate every (or the named) user x terrain memory file, two processes at a time."""
    import multiprocessing

    from olive_bench.specs import terrain_names, user_names

    args = argv if argv is not None else sys.argv[1:]
    users = [a for a in args if a in user_names()] or list(user_names())
    terrains = [a for a in args if a in terrain_names()] or list(terrain_names())
    pairs = [(u, t) for u in users for t in terrains]
    with multiprocessing.get_context("spawn").Pool(min(2, os.cpu_count() or 1)) as pool:
        for line in pool.imap_unordered(_regenerate, pairs):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
