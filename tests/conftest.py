"""Shared test settings: no display, one thread per worker; a runner for scripts in a child process."""

import os
import subprocess
import sys
from collections.abc import Callable

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before NumPy is imported

from olive_bench.gl_backend import choose_gl_backend  # the package's choice: EGL where libEGL loads

choose_gl_backend()


@pytest.fixture
def run_python() -> Callable[..., subprocess.CompletedProcess]:
    """``run_python(*args, timeout=300)``: this interpreter with ``args`` in a child process, output captured.

    For benchmark scripts that pin their process to one CPU when imported, which a test must not do to
    the test process itself."""

    def run(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "disable")}
        return subprocess.run([sys.executable, *args], check=False, capture_output=True, text=True, env=env,
                              timeout=timeout)

    return run
