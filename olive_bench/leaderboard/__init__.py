"""Leaderboard entries: schema, build, validation and rendering.

Public functions (imported lazily, so importing the package does no work):
    * :func:`load_results`, :func:`build_entry`, :func:`build_leaderboard` (``build``);
    * :func:`validate` (``validation``);
    * ``olive_bench.leaderboard.render.render`` (not re-exported: the name is its module's);
    * :func:`load_references` (``references``);
    * :class:`LeaderboardError` (``errors``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "LeaderboardError",
    "build_entry",
    "build_leaderboard",
    "load_references",
    "load_results",
    "validate",
]

_WHERE = {
    "LeaderboardError": "olive_bench.leaderboard.errors",
    "build_entry": "olive_bench.leaderboard.build",
    "build_leaderboard": "olive_bench.leaderboard.build",
    "load_results": "olive_bench.leaderboard.build",
    "validate": "olive_bench.leaderboard.validation",
    "load_references": "olive_bench.leaderboard.references",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
