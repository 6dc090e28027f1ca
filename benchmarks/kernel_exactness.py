"""Do the compiled kernels give the NumPy references' bits? Counts exact matches over whole rollouts.

Runs the same seeded rollouts twice, in child processes, once with ``OLIVE_BENCH_KERNELS=compiled`` and
once with ``OLIVE_BENCH_KERNELS=numpy`` (``olive_bench/sim/kernels.py``), and compares, field by field,
the observation, the reward, its terms and every numeric ``info`` field. It prints, per field, how many
values were compared, how many are equal to the bit (the sign of zero included), and the largest
absolute difference. ``tests/test_kernels.py`` checks agreement to 1e-12; this script tells whether a
machine's NumPy and BLAS sum in the orders the kernels reproduce (``_kernels.c``, its header).

    python benchmarks/kernel_exactness.py                       # 3 rollouts of 1,500 steps (11 s here)
    python benchmarks/kernel_exactness.py --steps 300 --cases Uneven-P2-random

Exit status 0 when every value is equal to the bit, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

DEFAULT_CASES = ("Flat-P1-zero", "Uneven-P2-random", "Slope-P5-adversarial")
POLICIES = ("zero", "random", "adversarial")

_CHILD = r"""
import json, sys
import numpy as np
from olive_bench.gl_backend import choose_gl_backend
choose_gl_backend()
import gymnasium as gym
import olive_bench
from olive_bench.sim.kernels import KERNEL_BACKEND
cases, steps, out = json.loads(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
record = {}
for case in cases:
    terrain, user, policy = case.split("-")
    env = gym.make(f"olive_bench/HipExo-{terrain}-{user}-v0")
    obs, info = env.reset(seed=3)
    rng = np.random.default_rng(7)
    rows = {}
    def keep(key, value):
        rows.setdefault(key, []).append(np.asarray(value, dtype=float).ravel())
    for _ in range(steps):
        if policy == "zero":
            action = np.zeros(2, np.float32)
        elif policy == "random":
            action = rng.uniform(-1.2, 1.2, 2).astype(np.float32)
        else:  # full torque against the user's own hip moment
            action = -np.sign(info["human_hip_torque"]).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        keep("obs", obs)
        keep("reward", reward)
        for key, value in info.items():
            if key == "reward_terms":
                for term, x in value.items():
                    keep("reward_terms." + term, x)
            elif isinstance(value, (float, int, np.ndarray)) and not isinstance(value, bool):
                keep(key, value)
        if terminated or truncated:
            obs, info = env.reset()
    for key, values in rows.items():
        record[f"{case}/{key}"] = np.array(values)
np.savez(out, backend=KERNEL_BACKEND, **record)
"""


def _case(text: str) -> str:
    parts = text.split("-")
    if len(parts) != 3 or parts[2] not in POLICIES:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a case is TERRAIN-USER-POLICY, for example Flat-P1-zero; policies: {', '.join(POLICIES)}")
    return text


def _rollouts(backend: str, cases: list[str], steps: int, folder: str) -> dict[str, np.ndarray]:
    out = os.path.join(folder, f"{backend}.npz")
    env = dict(os.environ, OLIVE_BENCH_KERNELS=backend)
    done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(cases), str(steps), out], env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"the {backend} rollouts failed:\n{done.stderr.strip()}")
    with np.load(out) as data:
        if str(data["backend"]) != backend:
            sys.exit(f"asked for {backend} kernels, the child ran {data['backend']}")
        return {k: data[k] for k in data.files if k != "backend"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=_case, nargs="+", default=list(DEFAULT_CASES),
                        help=f"TERRAIN-USER-POLICY rollouts (default: {' '.join(DEFAULT_CASES)})")
    parser.add_argument("--steps", type=int, default=1500, help="control steps per rollout (default 1500)")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be at least 1")
    with tempfile.TemporaryDirectory() as folder:
        compiled = _rollouts("compiled", args.cases, args.steps, folder)
        reference = _rollouts("numpy", args.cases, args.steps, folder)
    total = exact = 0
    print(f"{'field':<48} {'values':>8} {'bit-equal':>10} {'max |diff|':>11}")
    for key in sorted(reference):
        a, b = compiled[key], reference[key]
        if a.shape != b.shape:
            print(f"{key:<48} shapes differ: {a.shape} against {b.shape}")
            total += b.size
            continue
        same = (a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))
        diff = np.abs(a - b)
        largest = float(np.nanmax(diff)) if diff.size and not np.isnan(diff).all() else 0.0
        total += a.size
        exact += int(same.sum())
        print(f"{key:<48} {a.size:>8} {int(same.sum()):>10} {largest:>11.3g}")
    print(f"\n{exact} of {total} values equal to the bit ({len(reference)} fields, {len(args.cases)} rollouts of "
          f"{args.steps} steps)")
    return 0 if exact == total else 1


if __name__ == "__main__":
    raise SystemExit(main())
