"""Fixed, versioned references that turn raw per-session metrics into scores on ``[0, 1]``.

Scores are never min-max normalised over the agents in a table: each dimension maps a raw metric
through anchors stored in a reference file (``leaderboards/references/v1.json``, ``v2.json``), in the spirit of
D4RL's fixed random and expert scores. A score is a pure function of one agent session, the paired
session of the unassisted agent (zero torque, same protocol, environment ID, seed index and session
index) and the reference file.

The five dimensions of reference version ``v1`` (the paper's radar chart):

* ``smoothness`` (rule ``paired_delta``, metric ``ldlj``, higher is better, absolute change,
  ``span = 1.0``): ``clip(0.5 + 0.5 * (ldlj - ldlj_unassisted) / 1.0, 0, 1)``. Unassisted
  smoothness scores 0.5; one LDLJ unit smoother (a jerk integral e times lower) scores 1.
* ``effort_reduction`` (rule ``linear``): ``clip(pct / 25, 0, 1)`` with
  ``pct = 100 * (C_unassisted - C_agent) / C_unassisted`` and ``C`` the session's mean metabolic rate
  (W/kg). 0 % scores 0, 25 % (the upper end of reductions reported for hip exoskeletons) scores 1.
* ``stability`` (rule ``paired_delta``, metric ``com_variance_m2``, lower is better, relative change,
  ``span = 0.5``): ``clip(0.5 - 0.5 * ((v - v_unassisted) / v_unassisted) / 0.5, 0, 1)``. Halving
  the CoM sway variance scores 1; a 50 % increase scores 0.
* ``adaptation_speed`` (rule ``convergence``): the learning curve (mean metabolic rate per
  ``bin_steps = 100`` walking steps) settles at bin ``i`` by
  :func:`olive_bench.harness.metrics.convergence_step` with a 5 % band; the score is
  ``clip(1 - i * bin_steps / session_walking_steps, 0, 1)``, and 0 when the curve never settles.
  Caveat: a curve that is flat from the start (a controller that does not adapt) settles at bin 0
  and scores 1; the dimension measures how fast a curve settles, not how much it improves.
  **v2** (the default) fixes this with rule ``improvement_convergence``: the effort reduction per bin
  against the unassisted curve, its gain from the first bin to the last 10 % of bins in percentage
  points, ``score = clip(gain / 10, 0, 1) * speed`` with ``speed`` the v1 score above. A controller
  that does not adapt scores 0 (:func:`improvement_speed_score`). The other four dimensions are the
  same in v1 and v2.
* ``terrain_generalisation`` (rule ``worst_terrain``): the smallest ``effort_reduction`` score over
  the terrains of the unassisted session, each computed from the per-terrain mean metabolic rates;
  a terrain the agent did not reach scores 0.

A session in which the user fell scores ``fell_session_score`` (0) on every dimension.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from olive_bench.harness.metrics import convergence_step, effort_reduction
from olive_bench.leaderboard.errors import LeaderboardError

__all__ = [
    "DEFAULT_VERSION",
    "DIMENSIONS",
    "REFERENCES_DIR_ENV",
    "REFERENCES_FORMAT",
    "adaptation_speed_score",
    "check_references",
    "improvement_gain_pp",
    "improvement_speed_score",
    "linear_score",
    "load_references",
    "paired_delta_score",
    "references_dir",
    "references_sha256",
    "score_session",
]

REFERENCES_FORMAT = "olive-bench-references/1"
"""Value of the ``"format"`` key of every reference file this module reads."""
DEFAULT_VERSION = "v2"
"""Reference version used when none is named."""
REFERENCES_DIR_ENV = "OLIVE_BENCH_REFERENCES_DIR"
"""Environment variable naming a folder of reference files that replaces the repository's."""
DIMENSIONS = ("smoothness", "effort_reduction", "stability", "adaptation_speed", "terrain_generalisation")
"""Scored dimensions, in the order of the paper's radar chart."""
RULES = {
    "smoothness": ("paired_delta",),
    "effort_reduction": ("linear",),
    "stability": ("paired_delta",),
    "adaptation_speed": ("convergence", "improvement_convergence"),
    "terrain_generalisation": ("worst_terrain",),
}
"""The rules each dimension may use in a reference file of format ``olive-bench-references/1``
(``convergence`` in v1, ``improvement_convergence`` from v2)."""
DIRECTIONS = ("higher_is_better", "lower_is_better")
CHANGES = ("absolute", "relative")
SCORE_MIN = 0.0
SCORE_MAX = 1.0
NEUTRAL_SCORE = 0.5
"""Score of a paired metric equal to the unassisted agent's value."""
DEFAULT_BIN_STEPS_KEY = "learning_curve_bin_steps"
"""Optional session key overriding the reference file's ``bin_steps`` for that session's curve."""


# ==================================================================================================
# Loading
# ==================================================================================================
def references_dir(folder: str | os.PathLike[str] | None = None) -> Path:
    """The folder of reference files: ``folder``, else ``$OLIVE_BENCH_REFERENCES_DIR``, else the shipped ones
    (the top-level ``leaderboards/references/`` folder, package ``olive_bench.leaderboard_references``).

    Args:
        folder: Optional folder holding ``<version>.json`` files.

    Returns:
        The folder path (not checked for existence).
    """
    if folder is not None:
        return Path(folder)
    if os.environ.get(REFERENCES_DIR_ENV):
        return Path(os.environ[REFERENCES_DIR_ENV])
    return Path(str(resources.files("olive_bench.leaderboard_references")))


def load_references(
    version: str = DEFAULT_VERSION, folder: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """Read and check a reference file.

    Args:
        version: Reference version (file stem, e.g. ``"v1"``) or a path to a ``.json`` file.
        folder: Folder to look in; see :func:`references_dir`.

    Returns:
        The parsed reference document.

    Raises:
        LeaderboardError: If the file is missing (listing the versions available), is not JSON, or
            fails :func:`check_references`.
    """
    candidate = Path(version)
    if candidate.suffix == ".json":
        path = candidate
    else:
        root = references_dir(folder)
        path = root / f"{version}.json"
        if not path.is_file():
            available = sorted(p.stem for p in root.glob("*.json")) if root.is_dir() else []
            raise LeaderboardError(
                f"reference version {version!r} not found in {root}; available versions: "
                f"{', '.join(available) or 'none'} (set {REFERENCES_DIR_ENV} to another folder)"
            )
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise LeaderboardError(f"{path}: cannot read the reference file as JSON: {exc}") from exc
    problems = check_references(document)
    if problems:
        raise LeaderboardError(problems, context=str(path))
    return document


def references_sha256(references: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a reference document (sorted keys, no whitespace).

    Args:
        references: A reference document.

    Returns:
        64 hex digits.
    """
    canonical = json.dumps(references, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def _number(table: Mapping[str, Any], key: str, where: str, problems: list[str]) -> float | None:
    value = table.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        problems.append(f"{where}.{key} must be a finite number; got {value!r}")
        return None
    return float(value)


def _choice(
    table: Mapping[str, Any], key: str, choices: tuple[str, ...], where: str, problems: list[str]
) -> None:
    if table.get(key) not in choices:
        problems.append(f"{where}.{key} = {table.get(key)!r}; valid choices: {', '.join(choices)}")


def check_references(references: Any) -> list[str]:
    """Check the structure of a reference document.

    Args:
        references: A parsed reference document.

    Returns:
        Every problem found (empty when the document is usable).
    """
    if not isinstance(references, Mapping):
        return [f"a reference document must be a JSON object; got {type(references).__name__}"]
    problems: list[str] = []
    if references.get("format") != REFERENCES_FORMAT:
        problems.append(f"format = {references.get('format')!r}; expected {REFERENCES_FORMAT!r}")
    if not isinstance(references.get("version"), str):
        problems.append(f"version must be a string; got {references.get('version')!r}")
    if not isinstance(references.get("reference_agent"), str):
        problems.append(f"reference_agent must be an agent name; got {references.get('reference_agent')!r}")
    fell = _number(references, "fell_session_score", "references", problems)
    if fell is not None and not SCORE_MIN <= fell <= SCORE_MAX:
        problems.append(f"references.fell_session_score must be in [0, 1]; got {fell}")
    dims = references.get("dimensions")
    if not isinstance(dims, Mapping):
        return [*problems, "dimensions must be an object keyed by dimension name"]
    missing = [d for d in DIMENSIONS if d not in dims]
    if missing:
        problems.append(f"dimensions lacks {', '.join(missing)}; expected all of {', '.join(DIMENSIONS)}")
    for name in DIMENSIONS:
        spec = dims.get(name)
        if not isinstance(spec, Mapping):
            continue
        where = f"dimensions.{name}"
        rule = spec.get("rule")
        if rule not in RULES[name]:
            problems.append(f"{where}.rule = {rule!r}; expected one of {', '.join(RULES[name])}")
            continue
        if rule == "paired_delta":
            if not isinstance(spec.get("metric"), str):
                problems.append(f"{where}.metric must name a session metric; got {spec.get('metric')!r}")
            _choice(spec, "direction", DIRECTIONS, where, problems)
            _choice(spec, "change", CHANGES, where, problems)
            span = _number(spec, "span", where, problems)
            if span is not None and span <= 0.0:
                problems.append(f"{where}.span must be > 0; got {span}")
        elif rule == "linear":
            zero_at = _number(spec, "zero_at", where, problems)
            one_at = _number(spec, "one_at", where, problems)
            if zero_at is not None and one_at is not None and zero_at == one_at:
                problems.append(f"{where}: zero_at and one_at must differ; both are {zero_at}")
        elif rule in ("convergence", "improvement_convergence"):
            if rule == "improvement_convergence":
                gain = _number(spec, "full_score_gain_pp", where, problems)
                if gain is not None and gain <= 0.0:
                    problems.append(f"{where}.full_score_gain_pp must be > 0; got {gain}")
            tol = _number(spec, "tolerance", where, problems)
            if tol is not None and tol <= 0.0:
                problems.append(f"{where}.tolerance must be > 0; got {tol}")
            bins = spec.get("bin_steps")
            if isinstance(bins, bool) or not isinstance(bins, int) or bins < 1:
                problems.append(f"{where}.bin_steps must be an integer >= 1; got {bins!r}")
            _number(spec, "censored_score", where, problems)
        else:
            if spec.get("of") != "effort_reduction":
                problems.append(f"{where}.of = {spec.get('of')!r}; expected 'effort_reduction'")
            _number(spec, "missing_terrain_score", where, problems)
    return problems


# ==================================================================================================
# Scoring rules (pure)
# ==================================================================================================
def _clip_score(value: float) -> float:
    """Clip to ``[0, 1]``."""
    return float(min(SCORE_MAX, max(SCORE_MIN, value)))


def linear_score(value: float, zero_at: float, one_at: float) -> float:
    """Linear map of a raw value with ``zero_at -> 0`` and ``one_at -> 1``, clipped to ``[0, 1]``.

    Args:
        value: Raw value (e.g. effort reduction in percent).
        zero_at: Raw value that scores 0.
        one_at: Raw value that scores 1 (differs from ``zero_at``).

    Returns:
        The score in ``[0, 1]``.
    """
    return _clip_score((float(value) - zero_at) / (one_at - zero_at))


def paired_delta_score(
    value: float, reference_value: float, direction: str, change: str, span: float
) -> float:
    """Score of a metric relative to the paired unassisted value: ``clip(0.5 + 0.5 * delta / span, 0, 1)``.

    ``delta = value - reference_value`` (``change="absolute"``) or
    ``(value - reference_value) / |reference_value|`` (``change="relative"``), negated when
    ``direction="lower_is_better"``.

    Args:
        value: The agent session's metric (unit of the metric).
        reference_value: The paired unassisted session's metric, same unit (non-zero if relative).
        direction: ``"higher_is_better"`` or ``"lower_is_better"``.
        change: ``"absolute"`` or ``"relative"``.
        span: Change (in the metric's unit, or as a fraction if relative) that moves the score by 0.5.

    Returns:
        The score in ``[0, 1]``; 0.5 means equal to unassisted.

    Raises:
        LeaderboardError: If a value is not finite, a relative reference is zero, or an option is invalid.
    """
    if direction not in DIRECTIONS:
        raise LeaderboardError(f"direction = {direction!r}; valid choices: {', '.join(DIRECTIONS)}")
    if change not in CHANGES:
        raise LeaderboardError(f"change = {change!r}; valid choices: {', '.join(CHANGES)}")
    if not (math.isfinite(value) and math.isfinite(reference_value)):
        raise LeaderboardError(
            f"paired metric values must be finite; got {value} and reference {reference_value}"
        )
    delta = float(value) - float(reference_value)
    if change == "relative":
        if reference_value == 0.0:
            raise LeaderboardError("a relative change needs a non-zero unassisted value; got 0")
        delta /= abs(float(reference_value))
    if direction == "lower_is_better":
        delta = -delta
    return _clip_score(NEUTRAL_SCORE + NEUTRAL_SCORE * delta / span)


def adaptation_speed_score(
    curve: list[float] | np.ndarray,
    session_walking_steps: int,
    tolerance: float,
    bin_steps: int,
    censored_score: float,
) -> tuple[float, int | None]:
    """Score how fast a learning curve settles: ``clip(1 - steps / session_walking_steps, 0, 1)``.

    Args:
        curve: Mean metabolic rate per ``bin_steps`` walking steps (W/kg), shape ``(B,)``.
        session_walking_steps: Walking steps the protocol gives one session (> 0).
        tolerance: Relative band of :func:`olive_bench.harness.metrics.convergence_step`.
        bin_steps: Walking steps per curve value.
        censored_score: Score of a curve that never settles (or is empty).

    Returns:
        ``(score, steps)`` with ``steps = bin_index * bin_steps`` walking steps, or ``None`` if censored.
    """
    values = np.asarray(curve, dtype=float)
    if values.size == 0:
        return float(censored_score), None
    index, censored = convergence_step(values, tolerance)
    if censored or index is None:
        return float(censored_score), None
    steps = int(index) * int(bin_steps)
    return _clip_score(1.0 - steps / float(session_walking_steps)), steps


def improvement_gain_pp(agent_curve: list[float | None] | np.ndarray,
                        unassisted_curve: list[float | None] | np.ndarray) -> float | None:
    """Effort reduction gained over a session, in percentage points; None with fewer than two bins.

    Per bin ``b`` the reduction is ``r_b = 100 (U_b - A_b) / U_b`` (agent ``A``, unassisted ``U``, W/kg,
    bins of the same walking steps); the gain is the mean of the last ``max(1, B // 10)`` values of
    ``r`` minus ``r_0``. Bins missing (None or NaN) in either curve are dropped.
    """
    pairs = [(float(a), float(u)) for a, u in zip(agent_curve, unassisted_curve, strict=False)
             if a is not None and u is not None and math.isfinite(float(a)) and math.isfinite(float(u)) and u > 0]
    if len(pairs) < 2:
        return None
    reduction = np.array([100.0 * (u - a) / u for a, u in pairs])
    tail = max(1, reduction.size // 10)
    return float(reduction[-tail:].mean() - reduction[0])


def improvement_speed_score(agent_curve: list[float | None], unassisted_curve: list[float | None],
                            session_walking_steps: int, tolerance: float, bin_steps: int, censored_score: float,
                            full_score_gain_pp: float) -> tuple[float, int | None]:
    """v2 adaptation speed: how much effort reduction a session gains, times how fast it settles.

    ``score = clip(gain / full_score_gain_pp, 0, 1) * speed`` with ``gain`` from
    :func:`improvement_gain_pp` and ``speed`` the v1 score of the agent's own curve
    (:func:`adaptation_speed_score`). A controller that does not adapt gains nothing and scores 0;
    one that gains ``full_score_gain_pp`` and settles in the first bin scores 1.
    """
    values = [v for v in agent_curve if v is not None]
    speed, steps = adaptation_speed_score(values, session_walking_steps, tolerance, bin_steps, censored_score)
    gain = improvement_gain_pp(agent_curve, unassisted_curve)
    if gain is None:
        return float(censored_score), steps
    return _clip_score(max(gain, 0.0) / float(full_score_gain_pp) * speed), steps


def _session_value(session: Mapping[str, Any], metric: str, role: str) -> float:
    value = session.get(metric)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LeaderboardError(
            f"the {role} session {session.get('session')!r} has no finite {metric!r} (got {value!r}); "
            "the reference file scores this metric"
        )
    return float(value)


def _terrain_effort(
    agent: Mapping[str, Any], unassisted: Mapping[str, Any]
) -> tuple[dict[str, float], list[str]]:
    """Per-terrain effort reduction (percent) and the terrains the agent did not reach.

    Returns:
        ``({terrain: pct}, [missing terrains])`` over the unassisted session's terrains with control
        steps, sorted by name.
    """
    reductions: dict[str, float] = {}
    missing: list[str] = []
    agent_terrains = agent.get("terrain") or {}
    for name, ref in sorted((unassisted.get("terrain") or {}).items()):
        if int(ref.get("control_steps", 0)) <= 0:
            continue
        mine = agent_terrains.get(name)
        if mine is None or int(mine.get("control_steps", 0)) <= 0:
            missing.append(name)
            continue
        reductions[name] = float(
            effort_reduction(
                _session_value(mine, "metabolic_rate_w_per_kg", f"agent {name}"),
                _session_value(ref, "metabolic_rate_w_per_kg", f"unassisted {name}"),
            )
        )
    return reductions, missing


def score_session(
    agent_session: Mapping[str, Any],
    unassisted_session: Mapping[str, Any],
    session_walking_steps: int,
    references: Mapping[str, Any],
) -> dict[str, Any]:
    """Raw paired quantities and the five dimension scores of one agent session.

    Args:
        agent_session: One session record of the agent's run (format ``olive-bench-run/1``).
        unassisted_session: The paired session record of the unassisted agent.
        session_walking_steps: Walking steps the protocol gives one session.
        references: A reference document (see :func:`load_references`).

    Returns:
        ``{"effort_reduction_pct": float, "terrain_effort_reduction_pct": {terrain: float},
        "terrains_not_reached": [str], "convergence_steps": int | None, "fell": bool,
        "scores": {dimension: float in [0, 1]}}``.

    Raises:
        LeaderboardError: If a metric the references score is missing or not finite.
    """
    dims = references["dimensions"]
    pct = float(
        effort_reduction(
            _session_value(agent_session, "metabolic_rate_w_per_kg", "agent"),
            _session_value(unassisted_session, "metabolic_rate_w_per_kg", "unassisted"),
        )
    )
    terrain_pct, missing = _terrain_effort(agent_session, unassisted_session)
    effort_spec = dims["effort_reduction"]

    def effort_score(value: float) -> float:
        return linear_score(value, effort_spec["zero_at"], effort_spec["one_at"])

    scores: dict[str, float] = {"effort_reduction": effort_score(pct)}
    for name in ("smoothness", "stability"):
        spec = dims[name]
        scores[name] = paired_delta_score(
            _session_value(agent_session, spec["metric"], "agent"),
            _session_value(unassisted_session, spec["metric"], "unassisted"),
            spec["direction"],
            spec["change"],
            spec["span"],
        )
    conv = dims["adaptation_speed"]
    bin_steps = int(agent_session.get(DEFAULT_BIN_STEPS_KEY, conv["bin_steps"]))
    metric = conv.get("metric", "learning_curve_w_per_kg")
    if conv["rule"] == "improvement_convergence":
        scores["adaptation_speed"], steps = improvement_speed_score(
            agent_session.get(metric) or [], unassisted_session.get(metric) or [], session_walking_steps,
            conv["tolerance"], bin_steps, conv["censored_score"], conv["full_score_gain_pp"])
    else:
        scores["adaptation_speed"], steps = adaptation_speed_score(
            agent_session.get(metric, []), session_walking_steps, conv["tolerance"], bin_steps,
            conv["censored_score"])
    worst = dims["terrain_generalisation"]
    terrain_scores = [effort_score(v) for v in terrain_pct.values()]
    terrain_scores += [float(worst["missing_terrain_score"])] * len(missing)
    scores["terrain_generalisation"] = min(terrain_scores) if terrain_scores else scores["effort_reduction"]
    fell = bool(agent_session.get("fell", False))
    if fell:
        scores = {name: float(references["fell_session_score"]) for name in scores}
    return {
        "effort_reduction_pct": pct,
        "terrain_effort_reduction_pct": terrain_pct,
        "terrains_not_reached": missing,
        "convergence_steps": steps,
        "fell": fell,
        "scores": {name: scores[name] for name in DIMENSIONS},
    }
