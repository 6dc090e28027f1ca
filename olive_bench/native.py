"""Which form of the simulator's Python modules runs: compiled with mypyc, or their Python sources.

The modules in ``NATIVE_MODULES`` run every control period, mostly Python arithmetic on scalars: the
terrain queries, the foot loads, the effort model's and the sensors' Python around their C kernels,
the gait planner and motor memory, the simulator's control step, and the environment's shaped
reward. Where the install had mypyc and a C compiler (``setup.py``), it compiled them, from the same
source files, into C extensions; the step then runs faster (README, "Speed") with the same results,
to the bit (``tests/test_native.py``). The environment variable ``OLIVE_BENCH_NATIVE`` chooses, read
once, when ``olive_bench`` is first imported:

- unset or ``auto``: the compiled modules where they were built from the current sources, else the
  Python sources, with a warning that says why;
- ``compiled``: the compiled modules, or an ImportError that says how to build them;
- ``python``: the Python sources, always. Code that wraps the planner's or the simulator's methods
  from outside needs them (``benchmarks/step_budget.py`` timing the parts of a step): compiled code
  calls its own methods directly. ``GaitPlanner.reanchor_observer``, ``ExoSimulator.last_targets`` and
  ``EffortModel.net_work_rate`` expose what tests and measurements used to record by wrapping methods.

Module-level constants in these modules are declared ``Final`` where they can be: compiled code then
reads them as C constants, not by a lookup in the module's dictionary at every use. Two kinds stay
plain: tuples of floats (mypyc 2.5 raises ``NameError: value for final name ... was not set`` when
compiled code reads a ``Final`` one), and the constants that tests change with ``monkeypatch`` (compiled
code would not see the change of a ``Final``).

A compiled module is current when its source file still has the SHA-256 that ``setup.py`` recorded in
``sim/_native_sources.json`` when it compiled it: an editable install keeps the compiled modules of its
last build, so an edited source runs as Python (with the warning) until the next
``python -m pip install -e .``. The choice is made before any of the modules is imported, by a finder
placed first on ``sys.meta_path`` that loads their ``.py`` files; child processes (``make_vec``'s async
workers) make the same choice from the same environment.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import warnings
from pathlib import Path
from types import ModuleType

NATIVE_ENV = "OLIVE_BENCH_NATIVE"
NATIVE_CHOICES = ("auto", "compiled", "python")
NATIVE_MODULES = ("sim.terrain", "sim.gait_events", "sim.physiology", "sim.sensors", "sim.human", "sim.simulator",
                  "sim.progress", "envs.reward", "envs.step_core")
"""The modules of ``olive_bench`` that ``setup.py`` compiles (dotted names within the package)."""
SOURCES_FILE = "sim/_native_sources.json"
"""Written by ``setup.py``: ``{"sources": {module: sha256 of its .py}}`` (path within the package)."""
GROUP_MODULE = "sim._native__mypyc"
"""The shared library that holds the compiled code of all the modules (mypyc's group)."""

_HERE = Path(__file__).resolve().parent
"""The ``olive_bench`` package's folder."""
_PACKAGE = "olive_bench"


def _path(module: str, suffix: str = ".py") -> Path:
    """The file of ``olive_bench.<module>`` with ``suffix``."""
    return _HERE.joinpath(*module.split(".")).with_name(module.rpartition(".")[2] + suffix)


def source_digest(module: str) -> str:
    """SHA-256 (hex) of the source file of ``olive_bench.<module>``."""
    return hashlib.sha256(_path(module).read_bytes()).hexdigest()


def compiled_status() -> str:
    """``"current"`` where every module in ``NATIVE_MODULES`` is compiled from its present source, else
    why not (a sentence naming the modules concerned)."""
    suffixes = importlib.machinery.EXTENSION_SUFFIXES
    built = {m for m in NATIVE_MODULES if any(_path(m, s).exists() for s in suffixes)}
    has_group = any(_path(GROUP_MODULE, s).exists() for s in suffixes)
    if not built and not has_group:
        return "the simulator's modules are not compiled (the install found no mypyc or no C compiler)"
    if built != set(NATIVE_MODULES) or not has_group:
        missing = sorted(set(NATIVE_MODULES) - built) or [GROUP_MODULE]
        return f"the compiled simulator modules are incomplete (missing: {', '.join(missing)})"
    try:
        recorded = json.loads(_HERE.joinpath(SOURCES_FILE).read_text())["sources"]
    except (OSError, ValueError, KeyError, TypeError):
        return f"the compiled simulator modules have no readable {SOURCES_FILE} (rebuild them)"
    stale = [m for m in NATIVE_MODULES if recorded.get(m) != source_digest(m)]
    if stale:
        return ("the compiled simulator modules are older than their sources ("
                + ", ".join(f"olive_bench/{m.replace('.', '/')}.py" for m in stale) + " changed since the build)")
    return "current"


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Finds the ``NATIVE_MODULES`` as their ``.py`` files, ahead of any compiled extension."""

    def __init__(self) -> None:
        self.names = {f"{_PACKAGE}.{m}": _path(m) for m in NATIVE_MODULES}

    def find_spec(self, fullname: str, path: object = None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        source = self.names.get(fullname)
        if source is None:
            return None
        return importlib.util.spec_from_file_location(fullname, source)


def _choose(choice: str) -> str:
    if choice not in NATIVE_CHOICES:
        raise ValueError(f"{NATIVE_ENV}={choice!r} is not a valid choice; valid: {', '.join(NATIVE_CHOICES)}")
    if choice == "python":
        return "python"
    status = compiled_status()
    if status == "current":
        return "compiled"
    if choice == "compiled":
        raise ImportError(f"{NATIVE_ENV}=compiled, but {status}; reinstall with a C compiler present "
                          f"(`python -m pip install -e .`), or set {NATIVE_ENV}=python to run the Python sources")
    warnings.warn(f"{status}: the Python sources run instead, with the same results but a slower simulator "
                  f"(rebuild with `python -m pip install -e .`; {NATIVE_ENV}=python silences this)",
                  RuntimeWarning, stacklevel=3)
    return "python"


NATIVE_BACKEND = _choose(os.environ.get(NATIVE_ENV, "auto") or "auto")
"""Which form runs: ``"compiled"`` or ``"python"``."""
if NATIVE_BACKEND == "python" and not any(isinstance(f, _SourceFinder) for f in sys.meta_path):
    sys.meta_path.insert(0, _SourceFinder())
