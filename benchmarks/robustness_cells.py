"""Re-run chosen robustness cells of ``validate_sim.py`` (same rollout, seeds and 10 simulated minutes).

Each cell is ``user/terrain/condition`` (condition: zero, random, adversarial); the default list is
every cobblestone cell plus the stair, course and slope cells that have failed before. Prints the falls,
NaN steps, MuJoCo warnings, slowest 30 s window of forward speed and stalled windows (section 2's two
checks) of each cell; two worker processes.

    MUJOCO_GL=egl python benchmarks/robustness_cells.py                        # the default cells
    MUJOCO_GL=egl python benchmarks/robustness_cells.py P2/uneven/zero P4/course/zero
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from olive_bench.gl_backend import choose_gl_backend  # imports no MuJoCo: choose the backend first

choose_gl_backend()
sys.path.insert(0, str(Path(__file__).resolve().parent))
from validate_sim import CONDITIONS

MINUTES = 10.0
USERS = ("HeavyTall", "Hemiparetic", "Older", "P1", "P2", "P3", "P4", "P5", "P6")
DEFAULT_CELLS = ([(u, "uneven", c) for u in USERS for c in CONDITIONS]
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


def parse_cell(text: str) -> tuple[str, str, str]:
    """``user/terrain/condition`` as a tuple; errors name the valid users, terrains and conditions."""
    from olive_bench.specs import terrain_names, user_names

    parts = tuple(text.split("/"))
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"a cell is user/terrain/condition, got {text!r}")
    user, terrain, condition = parts
    for value, valid, what in ((user, user_names(), "user"), (terrain, terrain_names(), "terrain"),
                               (condition, CONDITIONS, "condition")):
        if value not in valid:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {value!r} in {text!r}; valid: {', '.join(valid)}")
    return user, terrain, condition


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("cells", nargs="*", type=parse_cell, metavar="user/terrain/condition",
                        help=f"cells to run (default: {len(DEFAULT_CELLS)} cells, every cobblestone cell and the "
                             "stair, course and slope cells that have failed before)")
    cells = parser.parse_args(argv).cells or DEFAULT_CELLS
    with ProcessPoolExecutor(2) as pool:
        total = stalled = 0
        slowest = math.inf
        for key, counts, wall in pool.map(cell, cells):
            total += counts["falls"] + counts["nans"] + counts["warnings"]
            stalled += counts["stalled_windows"]
            slowest = min(slowest, counts["slowest_window_mps"])
            print(f"{key:40s} falls {counts['falls']:3d}  NaN {counts['nans']}  warnings {counts['warnings']}  "
                  f"slowest 30 s {counts['slowest_window_mps']:.2f} m/s  stalled {counts['stalled_windows']}"
                  f"  ({wall:.0f} s wall)", flush=True)
    print(f"{len(cells)} cells, {total} falls + NaN + warnings in all; {stalled} stalled windows, "
          f"slowest {slowest:.2f} m/s")


if __name__ == "__main__":
    main()
