"""Access to ``schema.json``: the leaderboard file, its entries and the raw run records.

``schema.json`` (JSON Schema draft 2020-12) describes a leaderboard FILE at its top level; entries,
raw runs and intervals are its ``$defs`` (``entry``, ``run``, ``interval``, ...). Validation uses
``jsonschema.Draft202012Validator`` and reports every error with its JSON path.
"""

from __future__ import annotations

import functools
import json
from importlib import resources
from typing import Any

from olive_bench.leaderboard.errors import LeaderboardError

__all__ = [
    "DEFINITIONS",
    "ENTRY_SCHEMA_VERSION",
    "FILE_SCHEMA_VERSION",
    "RUN_FORMAT",
    "load_schema",
    "schema_errors",
]

RUN_FORMAT = "olive-bench-run/1"
"""Value of the ``"format"`` key of every run result file."""
ENTRY_SCHEMA_VERSION = "olive-bench-leaderboard-entry/1"
"""``schema_version`` of a leaderboard entry."""
FILE_SCHEMA_VERSION = "olive-bench-leaderboard/1"
"""``schema_version`` of a leaderboard file."""
SCHEMA_FILE = "schema.json"
DEFINITIONS = ("file", "entry", "run", "interval", "session")
"""Valid ``definition`` names of :func:`schema_errors`; ``"file"`` is the top-level schema."""
MAX_REPORTED_ERRORS = 50
"""Most schema errors listed for one document."""


@functools.cache
def _schema_text() -> str:
    return resources.files("olive_bench.leaderboard").joinpath(SCHEMA_FILE).read_text(encoding="utf-8")


def load_schema() -> dict[str, Any]:
    """The leaderboard JSON Schema (a fresh copy each call).

    Returns:
        The parsed ``schema.json``.
    """
    return json.loads(_schema_text())


@functools.cache
def _validator(definition: str) -> Any:
    from jsonschema import Draft202012Validator

    schema = load_schema()
    if definition != "file":
        schema = {"$schema": schema["$schema"], "$defs": schema["$defs"], "$ref": f"#/$defs/{definition}"}
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def schema_errors(document: Any, definition: str = "file") -> list[str]:
    """Every schema violation of a document, each as ``"<json path>: <message>"``.

    Args:
        document: Parsed JSON to check.
        definition: One of :data:`DEFINITIONS`.

    Returns:
        Sorted messages (empty when valid), at most :data:`MAX_REPORTED_ERRORS` plus a count line.

    Raises:
        LeaderboardError: If ``definition`` is unknown.
    """
    if definition not in DEFINITIONS:
        raise LeaderboardError(
            f"unknown schema definition {definition!r}; valid choices: {', '.join(DEFINITIONS)}"
        )
    errors = sorted(
        _validator(definition).iter_errors(document), key=lambda e: list(map(str, e.absolute_path))
    )
    messages = [f"{e.json_path}: {_short(e.message)}" for e in errors[:MAX_REPORTED_ERRORS]]
    if len(errors) > MAX_REPORTED_ERRORS:
        messages.append(f"... and {len(errors) - MAX_REPORTED_ERRORS} more schema errors")
    return messages


MAX_MESSAGE_CHARS = 300


def _short(message: str) -> str:
    """Truncate a jsonschema message (they can quote a whole sub-document)."""
    return message if len(message) <= MAX_MESSAGE_CHARS else message[:MAX_MESSAGE_CHARS] + " ..."
