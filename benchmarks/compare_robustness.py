#!/usr/bin/env python
"""Compare the robustness sections (section 2) of two ``validate_sim.py --json`` files, cell by cell.

A cell is one user, terrain and torque condition (zero, random, adversarial), walked for ``--minutes``
simulated minutes. For each file this prints the falls, NaNs, MuJoCo warnings and stalled 30 s windows
summed over the cells, the slowest 30 s window of forward speed and where it was; then the mean of the
cells' slowest windows per condition in both files, and every cell whose slowest window moved by more
than ``--threshold`` m/s, largest loss first. Reads only; runs nothing. Example::

    python benchmarks/validate_sim.py --sections 2 --json before.json
    (change the simulator)
    python benchmarks/validate_sim.py --sections 2 --json after.json
    python benchmarks/compare_robustness.py before.json after.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

Cell = tuple[str, str, str]
"""(user, terrain, condition)."""
CONDITIONS = ("zero", "random", "adversarial")


def load_cells(path: Path) -> dict[Cell, dict]:
    """The robustness cells of one figures file: (user, terrain, condition) -> the cell's figures
    (``falls``, ``nans``, ``warnings``, ``stalled_windows``, ``slowest_window_mps`` in m/s, ...)."""
    try:
        table = json.loads(path.read_text())["figures"]["2_robustness"]["table"]
        cells = {(u, t, c): fig for u, terrains in table.items() for t, conds in terrains.items()
                 for c, fig in conds.items()}
        for fig in cells.values():
            for key in ("falls", "nans", "warnings", "slowest_window_mps"):
                float(fig[key])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SystemExit(f"{path}: not a validate_sim.py --json file with section 2's figures ({exc!r})")
    if not cells:
        raise SystemExit(f"{path}: section 2's table is empty")
    return cells


def name(cell: Cell) -> str:
    return "/".join(cell)


def summary(cells: dict[Cell, dict]) -> tuple[int, int, Cell, float]:
    """Falls + NaNs + warnings and stalled windows summed over ``cells``, the slowest cell and its
    slowest 30 s window (m/s)."""
    failures = sum(int(f["falls"]) + int(f["nans"]) + int(f["warnings"]) for f in cells.values())
    stalls = sum(int(f.get("stalled_windows", 0)) for f in cells.values())
    slowest = min(cells, key=lambda c: cells[c]["slowest_window_mps"])
    return failures, stalls, slowest, float(cells[slowest]["slowest_window_mps"])


def condition_means(cells: dict[Cell, dict], keys: list[Cell]) -> dict[str, float]:
    """Mean slowest window (m/s) per torque condition over the cells ``keys``."""
    out = {}
    for cond in CONDITIONS:
        values = [float(cells[k]["slowest_window_mps"]) for k in keys if k[2] == cond]
        if values:
            out[cond] = sum(values) / len(values)
    return out


def moved(old: dict[Cell, dict], new: dict[Cell, dict], keys: list[Cell], threshold: float
          ) -> list[tuple[Cell, float, float]]:
    """Cells whose slowest window changed by more than ``threshold`` (m/s): (cell, old, new), the
    largest loss first."""
    pairs = [(k, float(old[k]["slowest_window_mps"]), float(new[k]["slowest_window_mps"])) for k in keys]
    return sorted((p for p in pairs if abs(p[2] - p[1]) > threshold), key=lambda p: p[2] - p[1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path, help="validate_sim.py --json file with section 2 (the reference)")
    ap.add_argument("new", type=Path, help="validate_sim.py --json file with section 2 (the one compared)")
    ap.add_argument("--threshold", type=float, default=0.05,
                    help="list cells whose slowest 30 s window moved by more than this (m/s; default 0.05)")
    args = ap.parse_args(argv)
    if args.threshold < 0:
        ap.error(f"--threshold must be >= 0 m/s; got {args.threshold}")
    old, new = load_cells(args.old), load_cells(args.new)
    keys = sorted(set(old) & set(new))
    print(f"robustness cells: {len(keys)} in both files ({len(set(old) - set(new))} only in {args.old.name}, "
          f"{len(set(new) - set(old))} only in {args.new.name})")
    if not keys:
        raise SystemExit("the two files share no cell: nothing to compare")
    for label, cells in ((args.old.name, old), (args.new.name, new)):
        failures, stalls, slowest, speed = summary({k: cells[k] for k in keys})
        print(f"  {label}: falls + NaN + warnings {failures}, stalled 30 s windows {stalls}, "
              f"slowest window {speed:.2f} m/s ({name(slowest)})")
    before, after = condition_means(old, keys), condition_means(new, keys)
    print("mean slowest 30 s window per condition (m/s): "
          + ", ".join(f"{c} {before[c]:.3f} -> {after[c]:.3f}" for c in before))
    changes = moved(old, new, keys, args.threshold)
    print(f"cells whose slowest window moved by more than {args.threshold:.2f} m/s: {len(changes)}")
    for cell, a, b in changes:
        print(f"  {name(cell):32s} {a:5.2f} -> {b:5.2f} m/s ({b - a:+.2f})")


if __name__ == "__main__":
    main()
