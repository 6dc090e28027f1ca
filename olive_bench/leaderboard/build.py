"""From run result files to leaderboard entries and a leaderboard file.

Flow: :func:`load_results` reads every ``*.json`` run file of a results folder (format
``olive-bench-run/1``) and checks it; :func:`build_entry` pairs one agent's sessions with the
unassisted agent's sessions (same protocol, environment ID, seed index and session index), scores
them against fixed references (:mod:`olive_bench.leaderboard.references`) and aggregates them;
:func:`build_leaderboard` does this for every agent of a protocol, adds the probability of
improvement between every pair of non-reference agents, validates the result and writes it
atomically.

Aggregation arrays are shaped ``(runs, tasks)``: a task is an environment ID (one simulated user on
one terrain), a run is one ``(seed_index, session)`` pair, both sorted. Aggregates are the IQM, the
median and the mean of :mod:`olive_bench.harness.stats` with 95 % stratified-bootstrap percentile
intervals (fixed repetitions and random state, recorded with every interval). Everything derived is
computed by :func:`derive`, a pure function of the raw runs, the references and the bootstrap
settings, so a leaderboard can always be recomputed and checked (:mod:`olive_bench.leaderboard.validate`).
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from olive_bench.harness import stats
from olive_bench.harness.files import write_text_atomically
from olive_bench.leaderboard.errors import LeaderboardError
from olive_bench.leaderboard.references import (
    DEFAULT_VERSION,
    DIMENSIONS,
    load_references,
    references_sha256,
    score_session,
)
from olive_bench.leaderboard.schema import (
    ENTRY_SCHEMA_VERSION,
    FILE_SCHEMA_VERSION,
    RUN_FORMAT,
    schema_errors,
)

__all__ = [
    "AGGREGATE_METRICS",
    "DEFAULT_BOOTSTRAP",
    "RAW_METRICS",
    "build_entry",
    "build_leaderboard",
    "derive",
    "load_results",
    "probability_of_improvement_table",
    "read_json",
    "write_json_atomic",
]

AGGREGATE_METRICS = stats.METRICS
"""Aggregates computed for every quantity: ``("iqm", "median", "mean")``."""
BOOTSTRAP_REPETITIONS = 2000
"""Bootstrap replicates of every interval."""
BOOTSTRAP_LEVEL = 0.95
"""Coverage of every interval."""
BOOTSTRAP_RANDOM_STATE = 20261212
"""Seed of ``np.random.default_rng`` for every interval (the same for each, recorded with each)."""
DEFAULT_BOOTSTRAP: dict[str, Any] = {
    "repetitions": BOOTSTRAP_REPETITIONS,
    "level": BOOTSTRAP_LEVEL,
    "random_state": BOOTSTRAP_RANDOM_STATE,
}
"""Bootstrap settings used by :func:`build_leaderboard` unless told otherwise."""
SINGLE_RUN_METHOD = "single_run"
"""Interval ``method`` when a task has fewer than two runs: no bootstrap, ``low = high = point``."""
RAW_METRICS = (
    "effort_reduction_pct",
    "metabolic_rate_w_per_kg",
    "ldlj",
    "sparc",
    "jerk_rms_m_per_s3",
    "com_variance_m2",
    "margin_of_stability_m",
)
"""Raw per-session quantities aggregated besides the scores (``effort_reduction_pct`` is paired)."""
PERCENT = 100.0
SPEC_PAIRING_KEYS = ("user", "terrain", "sessions", "session_walking_steps", "carry_over", "base_seed")
"""Spec fields that must agree between an agent's run and its paired unassisted run."""
PROTOCOL_KEYS = ("sessions", "session_walking_steps", "carry_over", "base_seed")
"""Spec fields that must agree between every run of a protocol."""
JSON_INDENT = 1
BUILDER = "olive_bench.leaderboard.build.build_leaderboard"

TaskKey = tuple[str, int, int]
"""``(env_id, seed_index, session)``."""


# ==================================================================================================
# Reading and writing
# ==================================================================================================
def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not valid JSON (numbers must be finite)")


def read_json(path: str | os.PathLike[str]) -> Any:
    """Parse a strict JSON file (``NaN`` and ``Infinity`` are refused).

    Args:
        path: File to read.

    Returns:
        The parsed document.

    Raises:
        LeaderboardError: Naming the file and what is wrong with it.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LeaderboardError(f"{file}: cannot be read: {exc}") from exc
    if not text.strip():
        raise LeaderboardError(f"{file}: the file is empty; expected a JSON object")
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        raise LeaderboardError(f"{file}: not valid JSON: {exc}") from exc


def write_json_atomic(document: Any, out_path: str | os.PathLike[str]) -> Path:
    """Write JSON atomically: a temporary file in the same folder, then ``os.replace``.

    Args:
        document: JSON-serialisable document (finite numbers only).
        out_path: Destination file; its folder is created if needed.

    Returns:
        The destination path.
    """
    text = json.dumps(document, indent=JSON_INDENT, allow_nan=False) + "\n"
    return write_text_atomically(out_path, text)


def _session_index_problems(run: Mapping[str, Any]) -> list[str]:
    """Sessions of a run must be numbered ``0 .. spec.sessions - 1``, each once."""
    expected = list(range(int(run["spec"]["sessions"])))
    found = [int(s["session"]) for s in run["sessions"]]
    if sorted(found) != expected:
        return [f"sessions are numbered {found}; expected {expected} (spec.sessions = {len(expected)})"]
    return []


def load_results(folder: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read and check every run result file (``*.json``, format ``olive-bench-run/1``) of a folder.

    Hidden files (names starting with ``.``, e.g. a runner's temporary files) are skipped. Each run
    returned carries ``"source_file"``: the name of the file it came from.

    Args:
        folder: The results folder the runner wrote.

    Returns:
        The runs, sorted by file name.

    Raises:
        LeaderboardError: If the folder is missing or holds no result file, or listing every file that
            is not JSON, has an unknown format or does not match the run schema (file name and problem).
    """
    root = Path(folder)
    if not root.is_dir():
        raise LeaderboardError(f"results folder {root} does not exist or is not a folder")
    files = sorted(p for p in root.glob("*.json") if not p.name.startswith("."))
    if not files:
        raise LeaderboardError(f"results folder {root} holds no *.json result files")
    runs: list[dict[str, Any]] = []
    problems: list[str] = []
    for file in files:
        try:
            run = read_json(file)
        except LeaderboardError as exc:
            problems.extend(exc.problems)
            continue
        if not isinstance(run, dict):
            problems.append(f"{file.name}: expected a JSON object (a run record); got {type(run).__name__}")
            continue
        if run.get("format") != RUN_FORMAT:
            problems.append(
                f"{file.name}: unknown format {run.get('format')!r}; expected {RUN_FORMAT!r} "
                "(only run result files belong in a results folder)"
            )
            continue
        errors = schema_errors(run, "run")
        errors = errors or _session_index_problems(run)
        if errors:
            problems.extend(f"{file.name}: {e}" for e in errors)
            continue
        run["source_file"] = file.name
        runs.append(run)
    if problems:
        raise LeaderboardError(problems, context=f"results folder {root}")
    return runs


# ==================================================================================================
# Selecting and pairing runs
# ==================================================================================================
def _name(run: Mapping[str, Any]) -> str:
    """How an error message names a run: its file, else its spec hash."""
    return str(run.get("source_file") or f"run {run.get('spec_hash')}")


def _runs_of(runs: Iterable[Mapping[str, Any]], agent: str, protocol: str) -> list[Mapping[str, Any]]:
    return [r for r in runs if r["spec"]["agent"] == agent and r["spec"]["protocol"] == protocol]


def _protocol_of(runs: Sequence[Mapping[str, Any]], agent_name: str) -> str:
    protocols = sorted({r["spec"]["protocol"] for r in runs if r["spec"]["agent"] == agent_name})
    if len(protocols) != 1:
        agents = sorted({r["spec"]["agent"] for r in runs})
        raise LeaderboardError(
            f"agent {agent_name!r} has runs of {len(protocols)} protocols "
            f"({', '.join(protocols) or 'none'}); "
            f"pass protocol= to choose one (agents with runs: {', '.join(agents)})"
        )
    return protocols[0]


def _index_runs(
    runs: Sequence[Mapping[str, Any]], role: str
) -> tuple[dict[tuple[str, int], Mapping[str, Any]], list[str]]:
    """Runs keyed by ``(env_id, seed_index)``, with a problem for every duplicate."""
    index: dict[tuple[str, int], Mapping[str, Any]] = {}
    problems: list[str] = []
    for run in runs:
        key = (run["spec"]["env_id"], int(run["spec"]["seed_index"]))
        if key in index:
            problems.append(
                f"{role}: two runs for env_id={key[0]} seed_index={key[1]}: "
                f"{_name(index[key])} and {_name(run)}"
            )
            continue
        index[key] = run
    return index, problems


def _pair(
    agent_runs: Sequence[Mapping[str, Any]], reference_runs: Sequence[Mapping[str, Any]], reference_name: str
) -> list[tuple[TaskKey, Mapping[str, Any], Mapping[str, Any], Mapping[str, Any], Mapping[str, Any]]]:
    """Pair every agent session with the unassisted session of the same task.

    Returns:
        ``(task, agent_run, agent_session, reference_run, reference_session)`` sorted by task.

    Raises:
        LeaderboardError: Listing duplicates, missing unassisted runs or sessions (by task), spec
            mismatches and seed mismatches.
    """
    agent_index, problems = _index_runs(agent_runs, "agent")
    ref_index, ref_problems = _index_runs(reference_runs, reference_name)
    problems += ref_problems
    pairs = []
    missing: list[str] = []
    for key in sorted(agent_index):
        run = agent_index[key]
        ref = ref_index.get(key)
        if ref is None:
            missing.extend(
                f"env_id={key[0]} seed_index={key[1]} session={s['session']}" for s in run["sessions"]
            )
            continue
        for field in SPEC_PAIRING_KEYS:
            if run["spec"].get(field) != ref["spec"].get(field):
                problems.append(
                    f"{_name(run)} and its {reference_name} pair {_name(ref)} differ in spec.{field}: "
                    f"{run['spec'].get(field)!r} vs {ref['spec'].get(field)!r}; "
                    "a pair must share every spec field "
                    "except agent"
                )
        ref_sessions = {int(s["session"]): s for s in ref["sessions"]}
        for session in sorted(run["sessions"], key=lambda s: int(s["session"])):
            index = int(session["session"])
            ref_session = ref_sessions.get(index)
            if ref_session is None:
                missing.append(f"env_id={key[0]} seed_index={key[1]} session={index}")
                continue
            if session["env_seed"] != ref_session["env_seed"]:
                problems.append(
                    f"{_name(run)} session {index} has env_seed {session['env_seed']} but its "
                    f"{reference_name} pair {_name(ref)} has {ref_session['env_seed']}; "
                    "paired sessions must use the same environment seed"
                )
            pairs.append(((key[0], key[1], index), run, session, ref, ref_session))
    if missing:
        problems.append(f"missing paired {reference_name} runs for: {'; '.join(missing)}")
    if problems:
        raise LeaderboardError(problems)
    return pairs


# ==================================================================================================
# Aggregation (pure)
# ==================================================================================================
def _matrix(
    values: Mapping[TaskKey, float], env_ids: Sequence[str], rows: Sequence[tuple[int, int]]
) -> np.ndarray:
    """Values arranged ``(runs, tasks)``: row ``(seed_index, session)``, column ``env_id``."""
    return np.array(
        [[values[(env, seed, session)] for env in env_ids] for seed, session in rows], dtype=float
    )


def _single_run_interval(point: float, bootstrap: Mapping[str, Any]) -> dict[str, Any]:
    """A degenerate interval (low = high = point) for too few runs to bootstrap."""
    return {
        "point": point,
        "low": point,
        "high": point,
        "method": SINGLE_RUN_METHOD,
        "level": float(bootstrap["level"]),
        "repetitions": 0,
        "random_state": int(bootstrap["random_state"]),
        "widened_to_point": False,
    }


def _interval(scores: np.ndarray, metric: str, bootstrap: Mapping[str, Any]) -> dict[str, Any]:
    """Point estimate and interval of an aggregate, in the schema's interval format.

    Args:
        scores: Shaped ``(runs, tasks)``.
        metric: One of :data:`AGGREGATE_METRICS`.
        bootstrap: ``{"repetitions", "level", "random_state"}``.

    Returns:
        ``{"point", "low", "high", "method", "level", "repetitions", "random_state", "widened_to_point"}``;
        a percentile bound beyond the point estimate is moved to it (``widened_to_point`` true).
    """
    if scores.shape[0] < stats.MIN_BOOTSTRAP_RUNS:
        return _single_run_interval(stats.aggregate(scores, metric), bootstrap)
    ci = stats.stratified_bootstrap_ci(
        scores,
        metric,
        reps=int(bootstrap["repetitions"]),
        level=float(bootstrap["level"]),
        seed=int(bootstrap["random_state"]),
    )
    return _as_schema_interval(ci)


def _as_schema_interval(ci: Mapping[str, Any]) -> dict[str, Any]:
    """Rename a :mod:`stats` interval (``reps``, ``seed``) and make it contain its point."""
    point, low, high = float(ci["point"]), float(ci["low"]), float(ci["high"])
    widened = low > point or high < point
    return {
        "point": point,
        "low": min(low, point),
        "high": max(high, point),
        "method": str(ci["method"]),
        "level": float(ci["level"]),
        "repetitions": int(ci["reps"]),
        "random_state": int(ci["seed"]),
        "widened_to_point": bool(widened),
    }


def _aggregate_set(scores: np.ndarray, bootstrap: Mapping[str, Any]) -> dict[str, Any]:
    """IQM, median and mean intervals of a ``(runs, tasks)`` array, with its shape."""
    result: dict[str, Any] = {metric: _interval(scores, metric, bootstrap) for metric in AGGREGATE_METRICS}
    result["shape"] = [int(scores.shape[0]), int(scores.shape[1])]
    return result


def _grid(keys: Iterable[TaskKey]) -> tuple[list[str], list[tuple[int, int]], list[str]]:
    """Sorted env_ids and ``(seed_index, session)`` rows of a set of tasks, and the missing cells."""
    present = set(keys)
    env_ids = sorted({k[0] for k in present})
    rows = sorted({(k[1], k[2]) for k in present})
    missing = [
        f"env_id={env} seed_index={seed} session={session}"
        for env in env_ids
        for seed, session in rows
        if (env, seed, session) not in present
    ]
    return env_ids, rows, missing


def _learning_curve(
    pairs: Sequence[
        tuple[TaskKey, Mapping[str, Any], Mapping[str, Any], Mapping[str, Any], Mapping[str, Any]]
    ],
    bin_steps: int,
    session_walking_steps: int,
) -> dict[str, Any]:
    """Agent metabolic rate in percent of the paired unassisted rate, per bin, sessions concatenated.

    Session ``s`` contributes bins ``0 .. L_s - 1`` with ``L_s`` the shortest paired curve of that
    session over all ``(env_id, seed_index)`` pairs; bin ``b`` of session ``s`` is plotted at
    ``s * session_walking_steps + (b + 1) * bin_steps`` walking steps.

    Returns:
        ``{"bin_steps", "walking_steps", "relative_effort_pct_mean", "..._min", "..._max"}``, each list
        shaped ``(sum_s L_s,)``; statistics are over the ``(env_id, seed_index)`` pairs.
    """
    by_session: dict[int, list[np.ndarray]] = {}
    for (_env, _seed, session), _run, agent, _ref, ref in pairs:
        mine = np.asarray(agent["learning_curve_w_per_kg"], dtype=float)
        theirs = np.asarray(ref["learning_curve_w_per_kg"], dtype=float)
        length = min(mine.size, theirs.size)
        if np.any(theirs[:length] <= 0.0):
            raise LeaderboardError(
                f"unassisted learning curve of session {session} holds a non-positive metabolic rate; "
                "expected rates > 0 W/kg"
            )
        by_session.setdefault(session, []).append(PERCENT * mine[:length] / theirs[:length])
    steps: list[float] = []
    mean: list[float] = []
    low: list[float] = []
    high: list[float] = []
    for session in sorted(by_session):
        curves = by_session[session]
        length = min(c.size for c in curves)
        if length == 0:
            continue
        stack = np.stack([c[:length] for c in curves])
        steps += [float(session * session_walking_steps + (b + 1) * bin_steps) for b in range(length)]
        mean += [float(v) for v in stack.mean(axis=0)]
        low += [float(v) for v in stack.min(axis=0)]
        high += [float(v) for v in stack.max(axis=0)]
    return {
        "bin_steps": int(bin_steps),
        "walking_steps": steps,
        "relative_effort_pct_mean": mean,
        "relative_effort_pct_min": low,
        "relative_effort_pct_max": high,
    }


def _bin_steps(sessions: Iterable[Mapping[str, Any]], references: Mapping[str, Any]) -> int:
    default = int(references["dimensions"]["adaptation_speed"]["bin_steps"])
    found = {int(s.get("learning_curve_bin_steps", default)) for s in sessions}
    if len(found) > 1:
        raise LeaderboardError(
            f"sessions use different learning_curve_bin_steps {sorted(found)}; expected one value"
        )
    return found.pop() if found else default


def _distinct(records: Iterable[Any]) -> list[Any]:
    """Distinct JSON values, sorted by their canonical JSON."""
    unique = {json.dumps(r, sort_keys=True): r for r in records}
    return [copy.deepcopy(unique[k]) for k in sorted(unique)]


def derive(
    agent_runs: Sequence[Mapping[str, Any]],
    reference_runs: Sequence[Mapping[str, Any]],
    references: Mapping[str, Any],
    bootstrap: Mapping[str, Any] = DEFAULT_BOOTSTRAP,
) -> dict[str, Any]:
    """Everything an entry derives from its raw runs (pure: same inputs, same output).

    Args:
        agent_runs: The agent's runs on one protocol.
        reference_runs: The unassisted agent's runs on the same protocol.
        references: A reference document.
        bootstrap: ``{"repetitions", "level", "random_state"}``.

    Returns:
        ``{"env_ids", "seeds", "sessions", "aggregates", "learning_curve", "latency", "safety"}`` as in
        ``schema.json``'s ``entry``.

    Raises:
        LeaderboardError: If the runs cannot be paired, do not form a complete ``(runs, tasks)`` grid,
            or lack a metric the references score.
    """
    pairs = _pair(agent_runs, reference_runs, str(references["reference_agent"]))
    if not pairs:
        raise LeaderboardError("the agent has no sessions to score")
    env_ids, rows, missing = _grid(p[0] for p in pairs)
    if missing:
        raise LeaderboardError(
            f"runs do not cover every (env_id, seed_index, session) of their grid; missing: "
            f"{'; '.join(missing)}"
        )
    walking = int(pairs[0][1]["spec"]["session_walking_steps"])
    derived_sessions: list[dict[str, Any]] = []
    per_quantity: dict[str, dict[TaskKey, float]] = {q: {} for q in (*DIMENSIONS, *RAW_METRICS)}
    terrain_values: dict[str, dict[TaskKey, float]] = {}
    for key, run, agent, ref_run, ref in pairs:
        try:
            scored = score_session(agent, ref, walking, references)
        except LeaderboardError as exc:
            raise LeaderboardError(f"{_name(run)} session {key[2]}: {exc}") from exc
        derived_sessions.append(
            {
                "env_id": key[0],
                "seed_index": key[1],
                "session": key[2],
                "paired_spec_hash": str(ref_run["spec_hash"]),
                **scored,
            }
        )
        for name in DIMENSIONS:
            per_quantity[name][key] = scored["scores"][name]
        per_quantity["effort_reduction_pct"][key] = scored["effort_reduction_pct"]
        for name in RAW_METRICS[1:]:
            per_quantity[name][key] = float(agent[name])
        for terrain, value in scored["terrain_effort_reduction_pct"].items():
            terrain_values.setdefault(terrain, {})[key] = value
    aggregates: dict[str, Any] = {
        "scores": {
            name: _aggregate_set(_matrix(per_quantity[name], env_ids, rows), bootstrap) for name in DIMENSIONS
        },
        "raw": {
            name: _aggregate_set(_matrix(per_quantity[name], env_ids, rows), bootstrap)
            for name in RAW_METRICS
        },
        "terrain_effort_reduction_pct": {},
    }
    for terrain in sorted(terrain_values):
        values = terrain_values[terrain]
        columns = [env for env in env_ids if all((env, seed, s) in values for seed, s in rows)]
        if columns:
            aggregates["terrain_effort_reduction_pct"][terrain] = _aggregate_set(
                _matrix(values, columns, rows), bootstrap
            )
    agent_sessions = [p[2] for p in pairs]
    latency = [s["latency_ms"] for s in agent_sessions]
    event_names = sorted({name for s in agent_sessions for name in s["safety_events"]})
    slowest = [float(s["slowest_window_speed_mps"]) for s in agent_sessions
               if s["slowest_window_speed_mps"] is not None]
    return {
        "env_ids": _distinct({"id": r["env"]["id"], "version": int(r["env"]["version"])} for r in agent_runs),
        "seeds": [
            {
                "env_id": key[0],
                "seed_index": key[1],
                "session": key[2],
                "env_seed": int(agent["env_seed"]),
                "agent_seed": int(agent["agent_seed"]),
            }
            for key, _run, agent, _ref_run, _ref in pairs
        ],
        "sessions": derived_sessions,
        "aggregates": aggregates,
        "learning_curve": _learning_curve(pairs, _bin_steps(agent_sessions, references), walking),
        "latency": {
            "p50_ms": float(np.median([float(v["p50"]) for v in latency])),
            "p99_ms": float(max(float(v["p99"]) for v in latency)),
            "mean_ms": float(np.mean([float(v["mean"]) for v in latency])),
            "sessions": len(latency),
        },
        "safety": {
            "sessions": len(agent_sessions),
            "falls": sum(bool(s["fell"]) for s in agent_sessions),
            "stalled_sessions": sum(int(s["stalled_windows"]) > 0 for s in agent_sessions),
            "slowest_window_speed_mps": min(slowest) if slowest else None,
            "events": {
                name: int(sum(int(s["safety_events"].get(name, 0)) for s in agent_sessions))
                for name in event_names
            },
            "guide_work_j_per_m_mean": float(
                np.mean([float(s["guide_work_j_per_m"]) for s in agent_sessions])
            ),
            "guide_force_rms_n_mean": float(np.mean([float(s["guide_force_rms_n"]) for s in agent_sessions])),
            "exo_torque_rms_nm_mean": float(np.mean([float(s["exo_torque_rms_nm"]) for s in agent_sessions])),
        },
    }


# ==================================================================================================
# Entries
# ==================================================================================================
def _identity(
    agent_runs: Sequence[Mapping[str, Any]], agent_name: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The agent block and code block of an entry; raises if the runs disagree or are privileged."""
    problems: list[str] = []
    privileged = [_name(r) for r in agent_runs if r["agent"].get("privileged")]
    if privileged:
        problems.append(
            f"agent {agent_name!r} is privileged (it observes simulator ground truth) in "
            f"{', '.join(privileged)}; "
            "privileged agents (teachers, ablations) cannot enter a leaderboard: leave their results out"
        )
    identities = _distinct(
        {k: r["agent"][k] for k in ("name", "version", "card", "config_hash")} for r in agent_runs
    )
    if len(identities) > 1:
        hashes = ", ".join(sorted({str(i["config_hash"]) for i in identities}))
        problems.append(
            f"runs of agent {agent_name!r} come from {len(identities)} different configurations "
            f"(config_hash {hashes}); an entry needs one card: re-run or separate the results"
        )
    commits = sorted({str(r["code"]["commit"]) for r in agent_runs})
    if len(commits) > 1:
        problems.append(
            f"runs of agent {agent_name!r} were made at {len(commits)} code commits ({', '.join(commits)}); "
            "an entry needs one commit: re-run the sweep at one commit"
        )
    names = {r["agent"]["name"] for r in agent_runs} | {r["spec"]["agent"] for r in agent_runs}
    if names != {agent_name}:
        problems.append(f"runs selected for agent {agent_name!r} name agents {sorted(names)}")
    if problems:
        raise LeaderboardError(problems)
    agent = {**copy.deepcopy(identities[0]), "privileged": False}
    code = {"commit": commits[0], "dirty": any(bool(r["code"]["dirty"]) for r in agent_runs)}
    return agent, code


def _clean_run(run: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of a raw run record (the whole record is kept)."""
    return copy.deepcopy(dict(run))


def build_entry(
    runs: Sequence[Mapping[str, Any]],
    agent_name: str,
    references: Mapping[str, Any],
    *,
    protocol: str | None = None,
    bootstrap: Mapping[str, Any] = DEFAULT_BOOTSTRAP,
) -> dict[str, Any]:
    """Build the leaderboard entry of one agent on one protocol.

    Args:
        runs: Run records (e.g. from :func:`load_results`); may hold other agents and protocols, and
            must hold the unassisted agent's runs of the same tasks.
        agent_name: Agent to build (``spec.agent``).
        references: A reference document (:func:`olive_bench.leaderboard.references.load_references`).
        protocol: Protocol to use; required only when the agent has runs of several protocols.
        bootstrap: ``{"repetitions", "level", "random_state"}`` of every interval.

    Returns:
        The entry (``schema.json`` ``$defs/entry``).

    Raises:
        LeaderboardError: If the agent has no runs (listing the agents that do), is privileged, its runs
            disagree on identity or commit, or paired unassisted runs are missing (naming each).
    """
    chosen = protocol if protocol is not None else _protocol_of(runs, agent_name)
    agent_runs = sorted(
        _runs_of(runs, agent_name, chosen), key=lambda r: (r["spec"]["env_id"], r["spec"]["seed_index"])
    )
    if not agent_runs:
        agents = sorted({r["spec"]["agent"] for r in runs if r["spec"]["protocol"] == chosen})
        raise LeaderboardError(
            f"no runs of agent {agent_name!r} on protocol {chosen!r}; "
            f"agents with runs: {', '.join(agents) or 'none'}"
        )
    reference_name = str(references["reference_agent"])
    reference_runs = _runs_of(runs, reference_name, chosen)
    agent, code = _identity(agent_runs, agent_name)
    try:
        derived = derive(agent_runs, reference_runs, references, bootstrap)
    except LeaderboardError as exc:
        raise LeaderboardError(exc.problems, context=f"agent {agent_name!r} on protocol {chosen!r}") from exc
    dates = sorted(str(r["date"]) for r in agent_runs)
    return {
        "schema_version": ENTRY_SCHEMA_VERSION,
        "agent": agent,
        "is_reference": agent_name == reference_name,
        "code": code,
        "protocol": chosen,
        "env_ids": derived["env_ids"],
        "seeds": derived["seeds"],
        "runs": [_clean_run(r) for r in agent_runs],
        "sessions": derived["sessions"],
        "aggregates": derived["aggregates"],
        "learning_curve": derived["learning_curve"],
        "latency": derived["latency"],
        "safety": derived["safety"],
        "hardware": _distinct(r["hardware"] for r in agent_runs),
        "software": _distinct(r["software"] for r in agent_runs),
        "date": {"first": dates[0], "last": dates[-1]},
        "references": {"version": str(references["version"]), "sha256": references_sha256(references)},
    }


# ==================================================================================================
# Leaderboard file
# ==================================================================================================
def _effort_matrix(entry: Mapping[str, Any]) -> np.ndarray:
    """Per-session effort reduction (percent) of an entry, shaped ``(runs, tasks)``."""
    values = {
        (s["env_id"], int(s["seed_index"]), int(s["session"])): float(s["effort_reduction_pct"])
        for s in entry["sessions"]
    }
    env_ids, rows, _missing = _grid(values)
    return _matrix(values, env_ids, rows)


def probability_of_improvement_table(
    entries: Sequence[Mapping[str, Any]], bootstrap: Mapping[str, Any] = DEFAULT_BOOTSTRAP
) -> list[dict[str, Any]]:
    """P(X > Y) on per-session effort reduction for every unordered pair of non-reference entries.

    Args:
        entries: Leaderboard entries over the same tasks.
        bootstrap: ``{"repetitions", "level", "random_state"}``.

    Returns:
        ``[{"x", "y", "metric": "effort_reduction_pct", "interval"}]`` with ``x < y`` by name.
    """
    scored = sorted((e for e in entries if not e["is_reference"]), key=lambda e: e["agent"]["name"])
    table = []
    for i, first in enumerate(scored):
        for second in scored[i + 1 :]:
            x, y = _effort_matrix(first), _effort_matrix(second)
            if min(x.shape[0], y.shape[0]) < stats.MIN_BOOTSTRAP_RUNS:
                interval = _single_run_interval(stats.probability_of_improvement(x, y), bootstrap)
            else:
                interval = _as_schema_interval(
                    stats.probability_of_improvement_ci(
                        x,
                        y,
                        reps=int(bootstrap["repetitions"]),
                        level=float(bootstrap["level"]),
                        seed=int(bootstrap["random_state"]),
                    )
                )
            table.append(
                {
                    "x": first["agent"]["name"],
                    "y": second["agent"]["name"],
                    "metric": "effort_reduction_pct",
                    "interval": interval,
                }
            )
    return table


def _protocol_block(runs: Sequence[Mapping[str, Any]], protocol: str) -> dict[str, Any]:
    """The protocol and its task list (every env_id x seed_index x session found in the runs)."""
    problems = []
    settings: dict[str, Any] = {}
    for key in PROTOCOL_KEYS:
        values = sorted({json.dumps(r["spec"][key]) for r in runs})
        if len(values) > 1:
            problems.append(f"runs of protocol {protocol!r} disagree on spec.{key}: {', '.join(values)}")
        settings[key] = runs[0]["spec"][key]
    versions: dict[str, set[int]] = {}
    for run in runs:
        if run["env"]["id"] != run["spec"]["env_id"]:
            problems.append(
                f"{_name(run)}: env.id {run['env']['id']!r} differs from spec.env_id "
                f"{run['spec']['env_id']!r}"
            )
        versions.setdefault(run["spec"]["env_id"], set()).add(int(run["env"]["version"]))
    for env, found in sorted(versions.items()):
        if len(found) > 1:
            problems.append(
                f"runs of {env} were made with environment versions {sorted(found)}; expected one"
            )
    if problems:
        raise LeaderboardError(problems, context=f"protocol {protocol!r}")
    seeds = sorted({int(r["spec"]["seed_index"]) for r in runs})
    env_ids = sorted(versions)
    return {
        "name": protocol,
        "env_ids": [{"id": env, "version": min(versions[env])} for env in env_ids],
        "seed_indices": seeds,
        **settings,
        "tasks": [
            {"env_id": env, "seed_index": seed, "session": session}
            for env in env_ids
            for seed in seeds
            for session in range(int(settings["sessions"]))
        ],
    }


def _check_expected(
    block: Mapping[str, Any], env_ids: Sequence[str] | None, seed_indices: Sequence[int] | None
) -> None:
    """Raise if the runs' environment IDs or seed indices differ from those the protocol defines."""
    problems = []
    found_envs = [e["id"] for e in block["env_ids"]]
    for label, expected, found in (
        ("env_id", env_ids, found_envs),
        ("seed_index", seed_indices, block["seed_indices"]),
    ):
        if expected is None:
            continue
        missing = sorted(set(expected) - set(found))
        extra = sorted(set(found) - set(expected))
        if missing:
            problems.append(f"no agent has runs of {label} {', '.join(map(str, missing))} of the protocol")
        if extra:
            problems.append(
                f"runs of {label} {', '.join(map(str, extra))} are not part of the protocol "
                f"(expected {', '.join(map(str, expected))})"
            )
    if problems:
        raise LeaderboardError(problems, context=f"protocol {block['name']!r}")


def _check_privileged(runs: Sequence[Mapping[str, Any]]) -> None:
    privileged = sorted({r["spec"]["agent"] for r in runs if r["agent"].get("privileged")})
    if privileged:
        files = [_name(r) for r in runs if r["agent"].get("privileged")]
        raise LeaderboardError(
            f"privileged agents cannot enter a leaderboard: {', '.join(privileged)} "
            f"(files {', '.join(files)}); "
            "pass agents= without them or move their results to another folder"
        )


def build_leaderboard(
    results_folder: str | os.PathLike[str],
    protocol: str,
    out_path: str | os.PathLike[str],
    *,
    references: str | Mapping[str, Any] = DEFAULT_VERSION,
    agents: Sequence[str] | None = None,
    env_ids: Sequence[str] | None = None,
    seed_indices: Sequence[int] | None = None,
    bootstrap: Mapping[str, Any] = DEFAULT_BOOTSTRAP,
    spec_hashes: Iterable[str] | None = None,
) -> dict[str, Any]:
    """Build, validate and atomically write the leaderboard of one protocol.

    The protocol's task list is every ``env_id x seed_index x session`` found in the runs; pass
    ``env_ids`` and ``seed_indices`` (from the protocol definition) to also catch an environment ID or
    seed that no agent ran at all.

    Args:
        results_folder: Folder of run result files.
        protocol: Protocol name (``spec.protocol`` of the runs); runs of other protocols are ignored.
        out_path: Leaderboard JSON file to write (temporary file, then ``os.replace``).
        references: Reference version (e.g. ``"v1"``), a path to a reference file, or a document.
        agents: Agents to include (the unassisted reference is always included); default: every agent
            with runs of the protocol.
        env_ids: Environment IDs the protocol defines; default: those found in the runs.
        seed_indices: Seed indices the protocol defines; default: those found in the runs.
        bootstrap: ``{"repetitions", "level", "random_state"}`` of every interval.
        spec_hashes: Only runs of these specifications (default: every run in the folder); a sweep
            passes its own, so results of an older card version in the same folder are left out.

    Returns:
        The leaderboard document written.

    Raises:
        LeaderboardError: If the folder has no runs of the protocol (listing those it has), an agent is
            unknown or privileged, runs are missing (naming them) or any check fails.
    """
    from olive_bench.leaderboard.validation import document_problems

    refs = load_references(references) if isinstance(references, str) else dict(references)
    all_runs = load_results(results_folder)
    if spec_hashes is not None:
        wanted = set(spec_hashes)
        all_runs = [r for r in all_runs if r["spec_hash"] in wanted]
    runs = [r for r in all_runs if r["spec"]["protocol"] == protocol]
    if not runs:
        found = sorted({r["spec"]["protocol"] for r in all_runs})
        raise LeaderboardError(
            f"no runs of protocol {protocol!r} in {results_folder}; protocols found: {', '.join(found)}"
        )
    available = sorted({r["spec"]["agent"] for r in runs})
    reference_name = str(refs["reference_agent"])
    if reference_name not in available:
        raise LeaderboardError(
            f"no runs of the reference agent {reference_name!r} on protocol {protocol!r}; "
            f"agents with runs: {', '.join(available)}"
        )
    chosen = available if agents is None else sorted({*agents, reference_name})
    unknown = [a for a in chosen if a not in available]
    if unknown:
        raise LeaderboardError(
            f"no runs of agent(s) {', '.join(unknown)} on protocol {protocol!r}; "
            f"valid choices: {', '.join(available)}"
        )
    runs = [r for r in runs if r["spec"]["agent"] in chosen]
    _check_privileged(runs)
    block = _protocol_block(runs, protocol)
    _check_expected(block, env_ids, seed_indices)
    expected = {(t["env_id"], t["seed_index"], t["session"]) for t in block["tasks"]}
    problems: list[str] = []
    entries = []
    for name in chosen:
        found = {
            (r["spec"]["env_id"], int(r["spec"]["seed_index"]), int(s["session"]))
            for r in _runs_of(runs, name, protocol)
            for s in r["sessions"]
        }
        missing = sorted(expected - found)
        if missing:
            problems.append(
                f"agent {name!r} lacks runs for: "
                + "; ".join(f"env_id={e} seed_index={s} session={n}" for e, s, n in missing)
            )
            continue
        try:
            entries.append(build_entry(runs, name, refs, protocol=protocol, bootstrap=bootstrap))
        except LeaderboardError as exc:
            problems.extend(f"agent {name!r}: {p}" for p in exc.problems)
    if problems:
        raise LeaderboardError(problems, context=f"leaderboard of protocol {protocol!r}")
    document = {
        "schema_version": FILE_SCHEMA_VERSION,
        "protocol": block,
        "references": {"version": str(refs["version"]), "sha256": references_sha256(refs), "document": refs},
        "entries": entries,
        "comparisons": {"probability_of_improvement": probability_of_improvement_table(entries, bootstrap)},
        "provenance": {
            "builder": BUILDER,
            "results_folder": str(results_folder),
            "bootstrap": {
                "repetitions": int(bootstrap["repetitions"]),
                "level": float(bootstrap["level"]),
                "random_state": int(bootstrap["random_state"]),
            },
        },
    }
    problems = document_problems(json.loads(json.dumps(document, allow_nan=False)))
    if problems:
        raise LeaderboardError(problems, context="the leaderboard just built fails validation (a bug)")
    write_json_atomic(document, out_path)
    return document

