"""Markdown table and figures of a leaderboard file.

:func:`render` validates a leaderboard file, then writes into a folder:

* ``leaderboard.md``: the fixed-reference score table (IQM with 95 % intervals; the primary,
  comparable table), raw effort reduction, latency, falls, stalls, safety events and guide work; per-terrain
  effort reduction; probabilities of improvement; and a second, clearly labelled paper-style table
  min-max normalised across the compared methods (like the paper's Table 2; not comparable across
  tables);
* ``comparison.png``: smoothness, effort-reduction and stability scores with interval whiskers;
* ``learning_curve.png``: metabolic rate relative to unassisted walking over walking steps;
* ``terrain.png``: effort reduction per terrain with interval whiskers;
* ``radar.png``: the five scored dimensions.

Rows are ranked by the IQM of the effort-reduction score (ties by name); the unassisted reference is
listed last. matplotlib is imported inside the plotting functions (``Agg`` canvas, no pyplot state).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from olive_bench.harness.files import write_atomically, write_text_atomically
from olive_bench.leaderboard.build import read_json
from olive_bench.leaderboard.references import DIMENSIONS
from olive_bench.leaderboard.validation import validate

__all__ = ["FIGURES", "MARKDOWN_FILE", "markdown", "minmax_table", "render"]

MARKDOWN_FILE = "leaderboard.md"
FIGURES = ("comparison.png", "learning_curve.png", "terrain.png", "radar.png")
"""File names of the four figures, in the order of the paper's panels (a)-(d)."""
DIMENSION_TITLES = {
    "smoothness": "Smoothness",
    "effort_reduction": "Effort red.",
    "stability": "Stability",
    "adaptation_speed": "Adaptation speed",
    "terrain_generalisation": "Terrain gen.",
}
COMPARISON_DIMENSIONS = ("smoothness", "effort_reduction", "stability")
"""Dimensions of the comparison bars (the paper's panel a)."""
POINT_METRIC = "iqm"
"""Aggregate shown in the score table and figures."""
FIGURE_DPI = 120
FIGURE_SIZE_IN = (7.0, 4.2)
RADAR_SIZE_IN = (5.5, 5.5)
BAR_GROUP_WIDTH = 0.8
NEUTRAL_SCORE = 0.5
UNASSISTED_RELATIVE_EFFORT_PCT = 100.0
BAND_ALPHA = 0.2
RADAR_ALPHA = 0.15
SHA_PREFIX = 12
DECIMALS = 2


# ==================================================================================================
# Tables
# ==================================================================================================
def _ordered(entries: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """Non-reference entries by effort-reduction score IQM (descending, then name), reference last."""

    def key(entry: Mapping[str, Any]) -> tuple[bool, float, str]:
        point = entry["aggregates"]["scores"]["effort_reduction"][POINT_METRIC]["point"]
        return bool(entry["is_reference"]), -float(point), str(entry["agent"]["name"])

    return sorted(entries, key=key)


def _fmt(value: float, decimals: int = DECIMALS) -> str:
    return f"{value:.{decimals}f}"


def _stall_cell(safety: Mapping[str, Any]) -> str:
    """``stalled sessions (slowest 30 s window in m/s)``; a dash when no session lasted one window."""
    slowest = safety["slowest_window_speed_mps"]
    return f"{safety['stalled_sessions']} ({'-' if slowest is None else f'{slowest:.2f}'})"


def _cell(interval: Mapping[str, Any], decimals: int = DECIMALS) -> str:
    """``point [low, high]``."""
    point, low, high = (_fmt(interval[k], decimals) for k in ("point", "low", "high"))
    return f"{point} [{low}, {high}]"


def _label(entry: Mapping[str, Any]) -> str:
    name = str(entry["agent"]["name"])
    return f"{name} (reference)" if entry["is_reference"] else name


def minmax_table(entries: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float | None]]:
    """Paper-style values: per column, min-max normalised across the compared (non-reference) methods.

    Raw values are means over all sessions (participants x sessions x seeds): smoothness = inverse of
    the RMS CoM jerk (1 / (m/s^3)), effort reduction = percent, stability = inverse CoM variance
    (1 / m^2); each is mapped to ``(v - min) / (max - min)`` over the compared methods. A column whose
    values are all equal is ``None``. Latency (ms, median of per-session medians) is not normalised.

    Args:
        entries: Leaderboard entries; reference entries are left out.

    Returns:
        ``{agent: {"smoothness", "effort_reduction", "stability", "latency_ms"}}``.
    """
    compared = [e for e in entries if not e["is_reference"]]
    raw = {
        "smoothness": [1.0 / e["aggregates"]["raw"]["jerk_rms_m_per_s3"]["mean"]["point"] for e in compared],
        "effort_reduction": [
            e["aggregates"]["raw"]["effort_reduction_pct"]["mean"]["point"] for e in compared
        ],
        "stability": [1.0 / e["aggregates"]["raw"]["com_variance_m2"]["mean"]["point"] for e in compared],
    }
    table: dict[str, dict[str, float | None]] = {str(e["agent"]["name"]): {} for e in compared}
    for column, values in raw.items():
        low, high = min(values, default=0.0), max(values, default=0.0)
        for entry, value in zip(compared, values, strict=True):
            scaled = None if high == low else (value - low) / (high - low)
            table[str(entry["agent"]["name"])][column] = scaled
    for entry in compared:
        table[str(entry["agent"]["name"])]["latency_ms"] = float(entry["latency"]["p50_ms"])
    return table


def _score_table(entries: Sequence[Mapping[str, Any]]) -> list[str]:
    head = [
        "Agent",
        *(DIMENSION_TITLES[d] for d in DIMENSIONS),
        "Effort red. (%)",
        "Latency p50 / p99 (ms)",
        "Falls",
        "Stalls (slowest 30 s, m/s)",
        "Safety events (clipped / rate-limited / ROM stop)",
        "Guide work (J/m)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for entry in entries:
        scores = entry["aggregates"]["scores"]
        safety = entry["safety"]
        events = safety["events"]
        cells = [
            _label(entry),
            *(_cell(scores[d][POINT_METRIC]) for d in DIMENSIONS),
            _cell(entry["aggregates"]["raw"]["effort_reduction_pct"][POINT_METRIC], 1),
            f"{entry['latency']['p50_ms']:.3g} / {entry['latency']['p99_ms']:.3g}",
            f"{safety['falls']} / {safety['sessions']}",
            _stall_cell(safety),
            " / ".join(str(events.get(k, 0)) for k in ("action_clipped", "rate_limited", "rom_stop")),
            _fmt(safety["guide_work_j_per_m_mean"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _terrain_table(entries: Sequence[Mapping[str, Any]]) -> list[str]:
    terrains = sorted({t for e in entries for t in e["aggregates"]["terrain_effort_reduction_pct"]})
    if not terrains:
        return ["No per-terrain records."]
    lines = ["| Agent | " + " | ".join(terrains) + " |", "|" + "---|" * (len(terrains) + 1)]
    for entry in entries:
        per = entry["aggregates"]["terrain_effort_reduction_pct"]
        cells = [_cell(per[t]["mean"], 1) if t in per else "-" for t in terrains]
        lines.append(f"| {_label(entry)} | " + " | ".join(cells) + " |")
    return lines


def _minmax_lines(entries: Sequence[Mapping[str, Any]]) -> list[str]:
    table = minmax_table(entries)
    lines = [
        "| Method | Smoothness ↑ | Effort Red. ↑ | Stability ↑ | Latency (ms) |",
        "|---|---|---|---|---|",
    ]
    for name, row in table.items():
        cells = [
            "n/a" if row[k] is None else _fmt(float(row[k]))
            for k in ("smoothness", "effort_reduction", "stability")
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {row['latency_ms']:.3g} |")
    return lines


def markdown(document: Mapping[str, Any]) -> str:
    """The Markdown report of a (validated) leaderboard document.

    Args:
        document: Parsed leaderboard JSON.

    Returns:
        Markdown text.
    """
    entries = _ordered(document["entries"])
    protocol = document["protocol"]
    refs = document["references"]
    boot = document["provenance"]["bootstrap"]
    shape = entries[0]["aggregates"]["scores"]["effort_reduction"]["shape"]
    level_pct = round(100 * boot["level"])
    lines = [
        f"# olive-bench leaderboard: protocol `{protocol['name']}`",
        "",
        (
            f"{len(protocol['env_ids'])} environment IDs x {len(protocol['seed_indices'])} seed(s) x "
            f"{protocol['sessions']} session(s) of {protocol['session_walking_steps']} walking steps "
            f"(carry-over {'on' if protocol['carry_over'] else 'off'}). Aggregates are over arrays shaped "
            f"(runs, tasks) = ({shape[0]}, {shape[1]}): tasks are environment IDs, runs are (seed, session) "
            f"pairs. Intervals: {level_pct} % stratified-bootstrap percentile intervals, "
            f"{boot['repetitions']} repetitions, random_state {boot['random_state']}."
        ),
        "",
        f"## Scores against fixed references ({refs['version']})",
        "",
        (
            f"Each score cell is the IQM [{level_pct} % interval] of per-session scores on [0, 1], "
            f"computed from fixed anchors (references {refs['version']}, "
            f"sha256 {refs['sha256'][:SHA_PREFIX]}...) against "
            "the paired unassisted sessions. Scores do not depend on which agents are compared and are "
            "comparable across tables. Effort red. (%) is the raw metabolic reduction against unassisted "
            "walking."
        ),
        "",
        *_score_table(entries),
        "",
        "## Effort reduction per terrain (%, mean [interval])",
        "",
        *_terrain_table(entries),
        "",
        "## Probability of improvement on effort reduction",
        "",
    ]
    comparisons = document["comparisons"]["probability_of_improvement"]
    if comparisons:
        lines += ["| X | Y | P(X > Y) |", "|---|---|---|"]
        lines += [f"| {c['x']} | {c['y']} | {_cell(c['interval'])} |" for c in comparisons]
    else:
        lines.append("Fewer than two compared agents.")
    lines += [
        "",
        "## Paper-style table: min-max normalised across the compared methods",
        "",
        (
            "**Not comparable across tables.** As in the paper's Table 2, each column is rescaled so "
            "that the worst compared method scores 0 and the best 1 (smoothness = inverse RMS CoM jerk, "
            "stability = inverse CoM variance, effort reduction in %; means over all sessions). Adding or "
            "removing a method changes every value; use the fixed-reference table above for comparisons. "
            "Latency is the median "
            "per-step controller time in ms, not normalised."
        ),
        "",
        *_minmax_lines(entries),
        "",
        "Figures: " + ", ".join(f"[{name}]({name})" for name in FIGURES),
        "",
    ]
    return "\n".join(lines)


def summary_table(leaderboard_path: str | os.PathLike[str]) -> str:
    """The fixed-reference score table of a leaderboard file, as Markdown lines (for a terminal)."""
    document = read_json(leaderboard_path)
    return "\n".join(_score_table(_ordered(document["entries"])))


# ==================================================================================================
# Figures
# ==================================================================================================
def _figure(size: tuple[float, float]) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def _colours(entries: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {str(e["agent"]["name"]): cmap(i % cmap.N) for i, e in enumerate(entries)}


def _errorbars(intervals: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """Bar heights ``(K,)`` and asymmetric whiskers ``(2, K)`` of intervals."""
    points = np.array([float(i["point"]) for i in intervals])
    lows = np.array([float(i["low"]) for i in intervals])
    highs = np.array([float(i["high"]) for i in intervals])
    return points, np.vstack([points - lows, highs - points])


def _grouped_bars(
    ax: Any,
    groups: Sequence[str],
    labels: Sequence[str],
    entries: Sequence[Mapping[str, Any]],
    interval_of: Callable[[Mapping[str, Any], str], Mapping[str, Any] | None],
    colours: Mapping[str, Any],
) -> None:
    """Bars per group key (x, shown by its label) and agent (colour) with interval whiskers.

    Groups for which ``interval_of(entry, group)`` is ``None`` are skipped for that agent.
    """
    width = BAR_GROUP_WIDTH / max(1, len(entries))
    x = np.arange(len(groups), dtype=float)
    for i, entry in enumerate(entries):
        name = str(entry["agent"]["name"])
        found = [(j, interval_of(entry, g)) for j, g in enumerate(groups)]
        found = [(j, iv) for j, iv in found if iv is not None]
        if not found:
            continue
        heights, whiskers = _errorbars([iv for _j, iv in found])
        offsets = x[[j for j, _iv in found]] - BAR_GROUP_WIDTH / 2 + (i + 0.5) * width
        ax.bar(offsets, heights, width, yerr=whiskers, capsize=3, color=colours[name], label=name)
    ax.set_xticks(x)
    ax.set_xticklabels(labels)
    ax.legend(fontsize="small")


def _save(fig: Any, path: Path) -> Path:
    """Save a figure atomically as PNG."""
    return write_atomically(path, lambda tmp: fig.savefig(tmp, dpi=FIGURE_DPI, format="png", bbox_inches="tight"))


def _plotted(document: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """Entries drawn in figures: the compared agents, or the reference alone if there are none."""
    entries = _ordered(document["entries"])
    compared = [e for e in entries if not e["is_reference"]]
    return compared or entries


def _comparison_figure(document: Mapping[str, Any], path: Path) -> Path:
    entries = _plotted(document)
    fig = _figure(FIGURE_SIZE_IN)
    ax = fig.add_subplot()
    _grouped_bars(
        ax,
        COMPARISON_DIMENSIONS,
        [DIMENSION_TITLES[d] for d in COMPARISON_DIMENSIONS],
        entries,
        lambda e, d: e["aggregates"]["scores"][d][POINT_METRIC],
        _colours(entries),
    )
    ax.axhline(NEUTRAL_SCORE, color="grey", linestyle=":", linewidth=1)
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel(f"score ({POINT_METRIC.upper()}, fixed references {document['references']['version']})")
    ax.set_title("(a) Performance comparison (dotted: unassisted smoothness and stability)")
    return _save(fig, path)


def _learning_figure(document: Mapping[str, Any], path: Path) -> Path:
    entries = _plotted(document)
    colours = _colours(entries)
    fig = _figure(FIGURE_SIZE_IN)
    ax = fig.add_subplot()
    for entry in entries:
        curve = entry["learning_curve"]
        if not curve["walking_steps"]:
            continue
        name = str(entry["agent"]["name"])
        steps = np.asarray(curve["walking_steps"])
        ax.plot(steps, curve["relative_effort_pct_mean"], color=colours[name], label=name)
        ax.fill_between(
            steps,
            curve["relative_effort_pct_min"],
            curve["relative_effort_pct_max"],
            color=colours[name],
            alpha=BAND_ALPHA,
            linewidth=0,
        )
    protocol = document["protocol"]
    for session in range(1, int(protocol["sessions"])):
        ax.axvline(session * protocol["session_walking_steps"], color="grey", linestyle="--", linewidth=0.8)
    ax.axhline(UNASSISTED_RELATIVE_EFFORT_PCT, color="black", linestyle=":", linewidth=1, label="unassisted")
    ax.set_xlabel("walking steps (sessions concatenated; dashed: session boundary)")
    ax.set_ylabel("metabolic rate (% of unassisted)")
    ax.set_title("(b) Learning curve: mean, band = range over users and seeds")
    ax.legend(fontsize="small")
    return _save(fig, path)


def _terrain_figure(document: Mapping[str, Any], path: Path) -> Path:
    entries = _plotted(document)
    terrains = sorted({t for e in entries for t in e["aggregates"]["terrain_effort_reduction_pct"]})
    fig = _figure(FIGURE_SIZE_IN)
    ax = fig.add_subplot()
    if terrains:
        _grouped_bars(
            ax,
            terrains,
            terrains,
            entries,
            lambda e, t: (e["aggregates"]["terrain_effort_reduction_pct"].get(t) or {}).get("mean"),
            _colours(entries),
        )
    else:
        ax.text(0.5, 0.5, "no per-terrain records", ha="center", va="center", transform=ax.transAxes)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_ylabel("effort reduction vs unassisted (%, mean)")
    ax.set_title("(c) Terrain generalisation")
    return _save(fig, path)


def _radar_figure(document: Mapping[str, Any], path: Path) -> Path:
    entries = _plotted(document)
    colours = _colours(entries)
    fig = _figure(RADAR_SIZE_IN)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_offset(np.pi / 2.0)
    ax.set_theta_direction(-1)
    angles = np.linspace(0.0, 2.0 * np.pi, len(DIMENSIONS), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    for entry in entries:
        name = str(entry["agent"]["name"])
        values = [float(entry["aggregates"]["scores"][d][POINT_METRIC]["point"]) for d in DIMENSIONS]
        loop = np.asarray([*values, values[0]])
        ax.plot(closed, loop, color=colours[name], label=name)
        ax.fill(closed, loop, color=colours[name], alpha=RADAR_ALPHA)
    ax.set_xticks(angles)
    ax.set_xticklabels([DIMENSION_TITLES[d] for d in DIMENSIONS])
    ax.set_ylim(0.0, 1.0)
    ax.set_title("(d) Multi-dimensional evaluation (IQM scores)")
    ax.legend(fontsize="small", loc="lower right", bbox_to_anchor=(1.25, -0.1))
    return _save(fig, path)


_FIGURE_WRITERS: dict[str, Callable[[Mapping[str, Any], Path], Path]] = {
    "comparison.png": _comparison_figure,
    "learning_curve.png": _learning_figure,
    "terrain.png": _terrain_figure,
    "radar.png": _radar_figure,
}


def render(
    leaderboard_path: str | os.PathLike[str], out_dir: str | os.PathLike[str], *, check: bool = True
) -> dict[str, Path]:
    """Write ``leaderboard.md`` and the four figures of a leaderboard file.

    Args:
        leaderboard_path: Leaderboard JSON file.
        out_dir: Folder to write into (created if needed).
        check: Validate the file first (schema and recomputation); set False only for files just built.

    Returns:
        ``{file name: path}`` of the five files written.

    Raises:
        LeaderboardError: If ``check`` and the file is invalid.
    """
    document = validate(leaderboard_path) if check else read_json(leaderboard_path)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    md_path = folder / MARKDOWN_FILE
    written[MARKDOWN_FILE] = write_text_atomically(md_path, markdown(document))
    for name in FIGURES:
        written[name] = _FIGURE_WRITERS[name](document, folder / name)
    return written
