"""Which implementation of the per-period arithmetic runs: the compiled kernels or the NumPy references.

The compiled module ``olive_bench.sim._kernels`` (``_kernels.c``) does the arithmetic of
``EffortModel.step``, ``EmgSynthesizer.excitation`` and ``.step``, ``DeviceSensors.vibration`` and the
reward's IMU statistics, in the order of operations of their NumPy code, which stays in place as the
reference; it also runs the period's physics steps and, where it was built with MuJoCo's C headers of the
loaded MuJoCo's version (``contact_force_function``), the contact scans of the foot loads and the fall
check, whose Python loops stay in place likewise. The install builds it where a C compiler is found;
the environment variable ``OLIVE_BENCH_KERNELS`` chooses, read once at import:

- unset or ``auto``: the compiled kernels where built, else the NumPy references, with a warning;
- ``compiled``: the compiled kernels, or an ImportError that says how to build them;
- ``numpy``: the NumPy references.

Both give the same results to about 1e-12 (``tests/test_kernels.py``); on this project's machines, the
same bits (``benchmarks/kernel_exactness.py``).
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
import warnings
from types import ModuleType

KERNELS_ENV = "OLIVE_BENCH_KERNELS"
KERNEL_CHOICES = ("auto", "compiled", "numpy")


def _load(choice: str) -> ModuleType | None:
    if choice not in KERNEL_CHOICES:
        raise ValueError(f"{KERNELS_ENV}={choice!r} is not a valid choice; valid: {', '.join(KERNEL_CHOICES)}")
    if choice == "numpy":
        return None
    try:
        from olive_bench.sim import _kernels
    except ImportError as exc:
        if choice == "compiled":
            raise ImportError(
                f"{KERNELS_ENV}=compiled, but olive_bench.sim._kernels is not built ({exc}); reinstall with a C "
                "compiler present (`python -m pip install -e .`), or set "
                f"{KERNELS_ENV}=numpy to run the NumPy references") from exc
        warnings.warn("olive_bench.sim._kernels is not built (no C compiler at install?): the NumPy references "
                      "run instead, with the same results but a slower simulator", RuntimeWarning, stacklevel=2)
        return None
    return _kernels


kernels = _load(os.environ.get(KERNELS_ENV, "auto") or "auto")
"""The compiled kernels module, or None where the NumPy references run."""
KERNEL_BACKEND = "numpy" if kernels is None else "compiled"
"""Which implementation runs: ``"compiled"`` or ``"numpy"``."""


MUJOCO_FUNCTIONS = ("mj_step", "_mjPRIVATE_setTlsLogHandler", "_mjPRIVATE_getGlobalLogHandler")
"""The functions of MuJoCo's C library that ``kernels.physics_period`` calls: the physics step, and the
two of MuJoCo 4.0's log API with which the Python bindings, too, trap MuJoCo's errors."""


@functools.cache
def mujoco_library() -> ctypes.CDLL | None:
    """The MuJoCo C library that the ``mujoco`` package loaded (opened again from the same file, so the same
    handle and globals), or None where it is not found."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(folder, "libmujoco.so*")) + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(folder, "mujoco.dll")))
    try:
        return ctypes.CDLL(found[0]) if found else None
    except OSError:
        return None


@functools.cache
def mujoco_functions() -> tuple[int, int, int] | None:
    """The addresses of ``MUJOCO_FUNCTIONS`` in ``mujoco_library()``, or None where the kernels are not built
    or the library or a function is not found (the simulator then steps the physics through
    ``mujoco.mj_step``)."""
    library = mujoco_library() if kernels is not None else None
    if library is None:
        return None
    try:
        addresses = tuple(ctypes.cast(getattr(library, name), ctypes.c_void_p).value for name in MUJOCO_FUNCTIONS)
    except AttributeError:
        return None
    if not all(addresses):
        return None
    return addresses  # type: ignore[return-value]


@functools.cache
def contact_force_function() -> int | None:
    """The address of MuJoCo's ``mj_contactForce`` where the kernels' contact scans (``kernels.foot_loads``,
    ``kernels.any_contact``) can run: the kernels were built with MuJoCo's C headers, of the version of the
    MuJoCo library loaded here (they read MuJoCo's structs directly, whose layout changes between
    versions). Else None: the scans then run in Python, with the same results."""
    if kernels is None or not hasattr(kernels, "foot_loads"):
        return None
    import mujoco

    library = mujoco_library()
    if library is None or getattr(kernels, "MUJOCO_HEADER_VERSION", None) != mujoco.mj_version():
        return None
    try:
        return ctypes.cast(library.mj_contactForce, ctypes.c_void_p).value
    except AttributeError:
        return None

