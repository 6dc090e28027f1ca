"""Gymnasium (and PettingZoo) front-ends over ``olive_bench.sim``.

Attributes load lazily, so ``import olive_bench`` (which registers the IDs) stays light and does not
import MuJoCo or dm_control until an environment is made.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "HipExoEnv": "olive_bench.envs.hip_exo",
    "OBSERVATION_NAMES": "olive_bench.envs.hip_exo",
    "OBSERVATION_SLICES": "olive_bench.envs.hip_exo",
    "env_id": "olive_bench.envs.registration",
    "register_all": "olive_bench.envs.registration",
    "suite": "olive_bench.envs.registration",
    "suites": "olive_bench.envs.registration",
}
__all__ = ["OBSERVATION_NAMES", "OBSERVATION_SLICES", "HipExoEnv", "env_id", "register_all", "suite", "suites"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'olive_bench.envs' has no attribute {name!r}")
