"""Validation of a leaderboard file: its schema and its meaning.

:func:`validate` checks, and reports every problem at once:

* the JSON Schema (``schema.json``);
* the references: the embedded document matches its SHA-256, is well formed, and equals the
  committed reference file of the same version when that file is found;
* the task set: every ``env_id x seed_index x session`` of the protocol's task list is present,
  once, for every agent, and nothing else is;
* intervals are ordered (``low <= point <= high``) and score aggregates lie on ``[0, 1]``;
* every derived number (per-session scores, aggregates and their intervals, learning curves,
  latency, safety totals, probabilities of improvement) equals a recomputation from the raw runs
  with the recorded bootstrap settings, within :data:`TOLERANCE`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from olive_bench.leaderboard.build import derive, probability_of_improvement_table, read_json
from olive_bench.leaderboard.errors import LeaderboardError
from olive_bench.leaderboard.references import (
    DIMENSIONS,
    check_references,
    load_references,
    references_dir,
    references_sha256,
)
from olive_bench.leaderboard.schema import schema_errors

__all__ = ["TOLERANCE", "document_problems", "validate"]

TOLERANCE = 1e-9
"""Absolute and relative tolerance when a stored number is compared with its recomputation."""
DERIVED_KEYS = ("env_ids", "seeds", "sessions", "aggregates", "learning_curve", "latency", "safety")
"""Entry keys recomputed from the raw runs by :func:`olive_bench.leaderboard.build.derive`."""
MAX_DIFFERENCES = 20
"""Most recomputation differences listed per entry."""


def _differences(stored: Any, recomputed: Any, path: str) -> list[str]:
    """Paths where two JSON values differ (numbers within :data:`TOLERANCE` are equal)."""
    if isinstance(stored, Mapping) and isinstance(recomputed, Mapping):
        out = []
        for key in sorted(set(stored) | set(recomputed), key=str):
            if key not in recomputed:
                out.append(f"{path}.{key}: stored but not recomputed")
            elif key not in stored:
                out.append(f"{path}.{key}: missing (recomputation has {recomputed[key]!r})")
            else:
                out.extend(_differences(stored[key], recomputed[key], f"{path}.{key}"))
        return out
    if isinstance(stored, list) and isinstance(recomputed, list):
        if len(stored) != len(recomputed):
            return [f"{path}: stored {len(stored)} items, recomputed {len(recomputed)}"]
        out = []
        for i, (a, b) in enumerate(zip(stored, recomputed, strict=True)):
            out.extend(_differences(a, b, f"{path}[{i}]"))
        return out
    numbers = (int, float)
    if (
        isinstance(stored, numbers)
        and isinstance(recomputed, numbers)
        and not isinstance(stored, bool)
        and not isinstance(recomputed, bool)
    ):
        if math.isclose(float(stored), float(recomputed), rel_tol=TOLERANCE, abs_tol=TOLERANCE):
            return []
        return [f"{path}: stored {stored!r}, recomputed from the raw runs {recomputed!r}"]
    if type(stored) is not type(recomputed) or stored != recomputed:
        return [f"{path}: stored {stored!r}, recomputed from the raw runs {recomputed!r}"]
    return []


def _interval_problems(value: Any, path: str) -> list[str]:
    """Every interval (a mapping with point, low and high) that is not ordered low <= point <= high."""
    out: list[str] = []
    if isinstance(value, Mapping):
        if {"point", "low", "high"} <= set(value):
            low, point, high = value["low"], value["point"], value["high"]
            if not low <= point <= high:
                out.append(
                    f"{path}: interval not ordered: low {low}, point {point}, high {high}; "
                    "expected low <= point <= high"
                )
        for key, item in value.items():
            out.extend(_interval_problems(item, f"{path}.{key}"))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.extend(_interval_problems(item, f"{path}[{i}]"))
    return out


def _reference_problems(
    document: Mapping[str, Any], references_folder: str | os.PathLike[str] | None
) -> list[str]:
    block = document["references"]
    refs = block["document"]
    problems = [f"references.document: {p}" for p in check_references(refs)]
    if block["version"] != refs.get("version"):
        problems.append(
            f"references.version is {block['version']!r} but the embedded document says "
            f"{refs.get('version')!r}"
        )
    digest = references_sha256(refs)
    if block["sha256"] != digest:
        problems.append(
            f"references.sha256 is {block['sha256']} but the embedded document hashes to {digest}"
        )
    committed = references_dir(references_folder) / f"{block['version']}.json"
    if committed.is_file():
        try:
            if references_sha256(load_references(str(committed))) != digest:
                problems.append(
                    f"the embedded references {block['version']} differ from {committed}; a reference "
                    "version must never change: publish a new version instead"
                )
        except LeaderboardError as exc:
            problems.extend(exc.problems)
    return problems


def _entry_problems(
    entry: Mapping[str, Any],
    reference_entry: Mapping[str, Any] | None,
    document: Mapping[str, Any],
) -> list[str]:
    name = entry["agent"]["name"]
    where = f"entry {name!r}"
    protocol = document["protocol"]
    problems: list[str] = []
    if entry["protocol"] != protocol["name"]:
        problems.append(f"{where}: protocol {entry['protocol']!r}, expected {protocol['name']!r}")
    if entry["references"] != {k: document["references"][k] for k in ("version", "sha256")}:
        problems.append(
            f"{where}: scored with references {entry['references']}, but the file uses "
            f"version {document['references']['version']} sha256 {document['references']['sha256']}"
        )
    for run in entry["runs"]:
        label = run.get("source_file") or run["spec_hash"]
        if run["spec"]["agent"] != name or run["agent"]["name"] != name:
            problems.append(f"{where}: run {label} belongs to agent {run['spec']['agent']!r}")
        if run["spec"]["protocol"] != protocol["name"]:
            problems.append(f"{where}: run {label} is of protocol {run['spec']['protocol']!r}")
        if run["agent"]["config_hash"] != entry["agent"]["config_hash"]:
            problems.append(
                f"{where}: run {label} has config_hash {run['agent']['config_hash']}, the entry "
                f"{entry['agent']['config_hash']}"
            )
        if run["agent"].get("privileged"):
            problems.append(
                f"{where}: run {label} is privileged; privileged agents cannot enter a leaderboard"
            )
    expected = {(t["env_id"], t["seed_index"], t["session"]) for t in protocol["tasks"]}
    found: dict[tuple[str, int, int], int] = {}
    for run in entry["runs"]:
        for session in run["sessions"]:
            key = (run["spec"]["env_id"], int(run["spec"]["seed_index"]), int(session["session"]))
            found[key] = found.get(key, 0) + 1
    for env, seed, session in sorted(expected - set(found)):
        problems.append(f"{where}: missing run for env_id={env} seed_index={seed} session={session}")
    for env, seed, session in sorted(set(found) - expected):
        problems.append(
            f"{where}: run for env_id={env} seed_index={seed} session={session} is not a task of "
            f"protocol {protocol['name']!r}"
        )
    for (env, seed, session), count in sorted(found.items()):
        if count > 1:
            problems.append(
                f"{where}: {count} runs for env_id={env} seed_index={seed} session={session}; expected one"
            )
    for dim in DIMENSIONS:
        for metric, interval in entry["aggregates"]["scores"][dim].items():
            if metric == "shape":
                continue
            for bound in ("low", "point", "high"):
                if not 0.0 <= interval[bound] <= 1.0:
                    problems.append(
                        f"{where}: aggregates.scores.{dim}.{metric}.{bound} = {interval[bound]} is "
                        "outside [0, 1]"
                    )
    problems.extend(f"{where}: {p}" for p in _interval_problems(entry["aggregates"], "aggregates"))
    if reference_entry is None:
        return problems
    try:
        derived = derive(
            entry["runs"],
            reference_entry["runs"],
            document["references"]["document"],
            document["provenance"]["bootstrap"],
        )
    except LeaderboardError as exc:
        return [*problems, *(f"{where}: cannot recompute from the raw runs: {p}" for p in exc.problems)]
    differences: list[str] = []
    for key in DERIVED_KEYS:
        differences.extend(_differences(entry[key], derived[key], key))
    if len(differences) > MAX_DIFFERENCES:
        extra = len(differences) - MAX_DIFFERENCES
        differences = [*differences[:MAX_DIFFERENCES], f"... and {extra} more differences"]
    problems.extend(f"{where}: {d}" for d in differences)
    return problems


def _protocol_problems(protocol: Mapping[str, Any]) -> list[str]:
    env_ids = [e["id"] for e in protocol["env_ids"]]
    product = {
        (env, seed, session)
        for env in env_ids
        for seed in protocol["seed_indices"]
        for session in range(protocol["sessions"])
    }
    listed = [(t["env_id"], t["seed_index"], t["session"]) for t in protocol["tasks"]]
    problems = []
    if len(set(listed)) != len(listed):
        problems.append("protocol.tasks lists a task more than once")
    if set(listed) != product:
        problems.append(
            "protocol.tasks is not env_ids x seed_indices x sessions "
            f"({len(set(listed))} tasks listed, {len(product)} expected)"
        )
    return problems


def document_problems(document: Any, references_folder: str | os.PathLike[str] | None = None) -> list[str]:
    """Every problem of a parsed leaderboard document (empty when valid).

    Args:
        document: Parsed leaderboard JSON.
        references_folder: Folder of committed reference files to compare with (default: the repo's).

    Returns:
        Problem messages; schema problems alone when the schema fails (the rest needs a valid shape).
    """
    errors = schema_errors(document, "file")
    if errors:
        return [f"schema: {e}" for e in errors]
    problems = _reference_problems(document, references_folder)
    problems += _protocol_problems(document["protocol"])
    reference_name = document["references"]["document"]["reference_agent"]
    names = [e["agent"]["name"] for e in document["entries"]]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        problems.append(f"agents with more than one entry: {', '.join(duplicates)}")
    reference_entry = next((e for e in document["entries"] if e["agent"]["name"] == reference_name), None)
    if reference_entry is None:
        problems.append(
            f"no entry for the reference agent {reference_name!r}; every score is paired with its "
            f"runs (entries: {', '.join(names)})"
        )
    for entry in document["entries"]:
        if entry["is_reference"] != (entry["agent"]["name"] == reference_name):
            problems.append(
                f"entry {entry['agent']['name']!r}: is_reference is {entry['is_reference']}, expected "
                f"{entry['agent']['name'] == reference_name} (reference agent {reference_name!r})"
            )
        problems.extend(_entry_problems(entry, reference_entry, document))
    stored = document["comparisons"]["probability_of_improvement"]
    problems.extend(_interval_problems(stored, "comparisons.probability_of_improvement"))
    try:
        recomputed = probability_of_improvement_table(
            document["entries"], document["provenance"]["bootstrap"]
        )
        problems.extend(_differences(stored, recomputed, "comparisons.probability_of_improvement"))
    except (LeaderboardError, ValueError, KeyError) as exc:
        problems.append(f"comparisons.probability_of_improvement cannot be recomputed: {exc}")
    return problems


def validate(
    path: str | os.PathLike[str], references_folder: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """Validate a leaderboard file against the schema and its meaning.

    Args:
        path: Leaderboard JSON file.
        references_folder: Folder of committed reference files (default: the repo's).

    Returns:
        The parsed, valid document.

    Raises:
        LeaderboardError: Listing every problem (``.problems``), headed by the file name.
    """
    file = Path(path)
    document = read_json(file)
    problems = document_problems(document, references_folder)
    if problems:
        raise LeaderboardError(problems, context=f"leaderboard {file}")
    return document
