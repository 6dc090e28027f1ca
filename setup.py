"""The compiled parts of the simulator; everything else about the package is in pyproject.toml.

Both parts are optional: where one cannot be built, the install goes on and its reference runs
instead, slower, with the same results (README, "Installation").

- ``olive_bench.sim._kernels`` (``_kernels.c``, Python's C API, and MuJoCo's headers where the build
  environment has them): the per-period arithmetic of the effort model, the sensors and the reward, the
  physics loop and the contact scans; the NumPy and Python references stay in place
  (``olive_bench/sim/kernels.py``).
- ``olive_bench.native.NATIVE_MODULES`` compiled with mypyc, from the same source files: the gait
  planner and the control step's scalar Python (``olive_bench/native.py``). The SHA-256 of each
  source as compiled goes into ``olive_bench/sim/_native_sources.json``, so that an edited source is
  not shadowed by a stale build.

``-ffp-contract=off`` keeps the C compiler from fusing a multiply and an add into one rounding, which
neither the NumPy references nor the Python interpreter do (x86-64 has no fused multiply-add without
``-march`` flags; other targets do).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
SIM = HERE / "olive_bench" / "sim"
NO_FUSED_MULTIPLY_ADD = ["-ffp-contract=off"]
# the names in olive_bench/native.py's NATIVE_MODULES (that module imports the package, so it is
# not imported here); tests/test_native.py checks that the two lists agree
NATIVE_MODULES = ("sim.terrain", "sim.gait_events", "sim.physiology", "sim.sensors", "sim.human", "sim.simulator",
                  "sim.progress", "envs.reward", "envs.step_core")
NATIVE_GROUP = "olive_bench.sim._native"
# The other olive_bench modules and the third-party packages are not type-checked here (their types
# are taken as Any), so that what is compiled depends on these sources only, not on what the
# build environment happens to hold.
MYPY_FLAGS = ["--ignore-missing-imports", "--follow-imports=skip", "--no-warn-unused-ignores"]


def mujoco_include() -> str | None:
    """The folder of MuJoCo's C headers in the build environment (the ``mujoco-core`` package, a build
    requirement in pyproject.toml; found without importing MuJoCo), or None."""
    spec = importlib.util.find_spec("mujoco")
    for folder in (spec.submodule_search_locations or []) if spec is not None else []:
        include = Path(folder) / "include"
        if (include / "mujoco" / "mujoco.h").is_file():
            return str(include)
    return None


def numpy_include() -> str | None:
    """The folder of NumPy's C headers in the build environment (``numpy``, a build requirement in
    pyproject.toml), or None."""
    try:
        import numpy
    except ImportError:
        return None
    return numpy.get_include()


def kernel_extensions() -> list[Extension]:
    """The C kernels; with MuJoCo's headers where the build has them (the contact scans, ``_kernels.c``),
    and NumPy's (arrays read without the buffer protocol)."""
    include_dirs, macros = [], []
    for include, macro, without in (
            (mujoco_include(), "OLIVE_BENCH_MUJOCO_HEADERS", "MuJoCo's C headers were not found: the kernels are "
             "built without the contact scans (the foot loads run in Python, with the same results)"),
            (numpy_include(), "OLIVE_BENCH_NUMPY_HEADERS", "NumPy's C headers were not found: the kernels read "
             "arrays through the buffer protocol (slower, the same results)")):
        if include is None:
            print(f"olive-bench: {without}", file=sys.stderr)
        else:
            include_dirs.append(include)
            macros.append((macro, "1"))
    return [Extension("olive_bench.sim._kernels", ["olive_bench/sim/_kernels.c"], optional=True,
                      extra_compile_args=NO_FUSED_MULTIPLY_ADD, include_dirs=include_dirs, define_macros=macros)]


def native_extensions() -> list[Extension]:
    """mypyc's extensions for NATIVE_MODULES, or none (with a message) where mypyc cannot compile them."""
    if os.environ.get("OLIVE_BENCH_BUILD_NATIVE", "1") == "0":
        print("olive-bench: OLIVE_BENCH_BUILD_NATIVE=0: the simulator's Python modules are not compiled",
              file=sys.stderr)
        return []
    try:
        from mypyc.build import mypycify
    except ImportError as exc:
        print(f"olive-bench: mypyc is not available ({exc}): the simulator's Python modules are not compiled",
              file=sys.stderr)
        return []
    paths = [f"olive_bench/{name.replace('.', '/')}.py" for name in NATIVE_MODULES]
    try:
        extensions = mypycify(MYPY_FLAGS + paths, opt_level="3", group_name=NATIVE_GROUP)
    except (Exception, SystemExit) as exc:  # mypyc reports type errors by exiting
        print(f"olive-bench: mypyc could not compile the simulator's modules ({exc!r}); the Python sources "
              "will run", file=sys.stderr)
        return []
    for ext in extensions:
        ext.optional = True
        ext.extra_compile_args = list(ext.extra_compile_args) + NO_FUSED_MULTIPLY_ADD
    digests = {name: hashlib.sha256((HERE / path).read_bytes()).hexdigest() for name, path in zip(NATIVE_MODULES, paths)}
    (SIM / "_native_sources.json").write_text(json.dumps({"sources": digests}, indent=1, sort_keys=True) + "\n")
    return extensions


class BuildExt(build_ext):
    """build_ext that first removes every extension module an earlier build left in the source tree (an
    editable install builds in place): one that this build fails to make, or no longer makes (a module
    taken off NATIVE_MODULES), must not shadow its source."""

    def run(self) -> None:
        for pattern in ("*.so", "*.pyd"):
            for old in (HERE / "olive_bench").rglob(pattern):
                old.unlink()
        super().run()


setup(ext_modules=kernel_extensions() + native_extensions(), cmdclass={"build_ext": BuildExt})
