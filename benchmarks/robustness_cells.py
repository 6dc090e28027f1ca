"""Re-run chosen robustness cells of ``validate_sim.py`` (same rollout, seeds and 10 simulated minutes).

Each cell is ``user/terrain/condition`` (condition: zero, random, adversarial); the default list is
every cobblestone cell plus the stair and course cells that have failed before. Prints the falls,
NaN steps and MuJoCo warnings of each cell; two worker processes.

    MUJOCO_GL=egl python benchmarks/robustness_cells.py                        # the default cells
    MUJOCO_GL=egl python benchmarks/robustness_cells.py P2/uneven/zero P4/course/zero
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent))

MINUTES = 10.0
USERS = ("HeavyTall", "Hemiparetic", "Older", "P1", "P2", "P3", "P4", "P5", "P6")
DEFAULT_CELLS = ([(u, "uneven", c) for u in USERS for c in ("zero", "random", "adversarial")]
                 + [("P2", "course", "adversarial"), ("P2", "slope", "adversarial"), ("HeavyTall", "stairs", "zero"),
                    ("HeavyTall", "course", "zero"), ("P4", "course", "zero"), ("Older", "stairs", "zero"),
                    ("P2", "stairs", "adversarial"), ("HeavyTall", "stairs", "adversarial"),
                    ("P1", "course", "adversarial")])


def cell(args: tuple[str, str, str]) -> tuple[str, dict, float]:
    import validate_sim as V

    user, terrain, condition = args
    key = f"robust/{user}/{terrain}/{condition}"
    start = time.time()
    counts = V.task_robust({"user": user, "terrain": terrain, "condition": condition, "seconds": MINUTES * 60.0,
                            "seed": V.task_seed(0, key)})
    return key, counts, time.time() - start


def main() -> None:
    cells = [tuple(c.split("/")) for c in sys.argv[1:]] or DEFAULT_CELLS
    for c in cells:
        if len(c) != 3 or c[2] not in ("zero", "random", "adversarial"):
            raise SystemExit(f"a cell is user/terrain/condition with condition zero, random or adversarial; got {c}")
    with ProcessPoolExecutor(2) as pool:
        total = 0
        for key, counts, wall in pool.map(cell, cells):
            total += counts["falls"] + counts["nans"] + counts["warnings"]
            print(f"{key:40s} falls {counts['falls']:3d}  NaN {counts['nans']}  warnings {counts['warnings']}  "
                  f"({wall:.0f} s wall)", flush=True)
    print(f"{len(cells)} cells, {total} falls + NaN + warnings in all")


if __name__ == "__main__":
    main()
