"""Leaderboard: result files -> validated leaderboard JSON -> Markdown and figures.

Every test uses synthetic run files in the runner's format (``olive-bench-run/1``) written into
``tmp_path``: 2 users x 2 sessions x 1 seed for the agents unassisted, static and rule-based, with
metabolic rates chosen so that every effort reduction is known in closed form.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest

from olive_bench.leaderboard.build import build_entry, build_leaderboard, load_results
from olive_bench.leaderboard.errors import LeaderboardError
from olive_bench.leaderboard.references import (
    DIMENSIONS,
    linear_score,
    load_references,
    paired_delta_score,
    score_session,
)
from olive_bench.leaderboard.render import FIGURES, MARKDOWN_FILE, minmax_table, render
from olive_bench.leaderboard.schema import schema_errors
from olive_bench.leaderboard.validation import validate

PROTOCOL = "quick"
USERS = ("P1", "P2")
SESSIONS = 2
SEEDS = (0,)
WALKING_STEPS = 400
BINS = 4
AGENTS = ("unassisted", "static", "rule-based")
BASE_RATE_W_PER_KG = {"P1": 4.0, "P2": 5.0}
TERRAIN_FACTOR = {"flat": 1.0, "stairs": 1.5, "slope": 1.3, "uneven": 1.1}
"""Unassisted metabolic rate of each terrain relative to the session mean."""
UNASSISTED_LDLJ = -7.0
UNASSISTED_COM_VAR_M2 = 1.0e-4
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def env_id(user: str) -> str:
    return f"olive_bench/HipExo-Course-{user}-v0"


def effort_factor(agent: str, user_index: int, session: int) -> float:
    """Agent metabolic rate / unassisted rate of one session (known effort reduction = 100 (1 - f))."""
    if agent == "unassisted":
        return 1.0
    if agent == "static":
        return 0.90 + 0.01 * user_index - 0.004 * session
    return 0.80 - 0.01 * user_index - 0.01 * session


def terrain_factor(agent: str, terrain: str, base: float) -> float:
    """Per-terrain factor: static is weakest on stairs, rule-based on uneven ground."""
    if agent == "static" and terrain == "stairs":
        return 0.95
    if agent == "rule-based" and terrain == "uneven":
        return 0.90
    return base


def make_run(agent: str, user_index: int, seed_index: int = 0, privileged: bool = False) -> dict[str, Any]:
    """One run record in exactly the runner's format."""
    user = USERS[user_index]
    sessions = []
    for session in range(SESSIONS):
        unassisted = BASE_RATE_W_PER_KG[user] * (1.0 + 0.01 * session)
        factor = effort_factor(agent, user_index, session)
        rate = unassisted * factor
        if agent == "rule-based" and session == 0:
            curve = [rate * 1.12, rate * 1.02, rate, rate]
        else:
            curve = [rate] * BINS
        smooth = {"unassisted": 0.0, "static": 0.2, "rule-based": 0.5}[agent] + 0.05 * user_index
        var_scale = {"unassisted": 1.0, "static": 0.9, "rule-based": 0.8}[agent] - 0.02 * session
        terrain = {
            name: {
                "control_steps": 5000,
                "metabolic_rate_w_per_kg": unassisted * tf * terrain_factor(agent, name, factor),
                "sparc": -1.7,
                "ldlj": -7.0,
                "com_variance_m2": 1e-4,
            }
            for name, tf in TERRAIN_FACTOR.items()
        }
        sessions.append(
            {
                "session": session,
                "env_seed": 1000 + 10 * user_index + session + 100 * seed_index,
                "agent_seed": 5000 + AGENTS.index(agent) * 100 + 10 * user_index + session,
                "walking_steps": WALKING_STEPS,
                "control_steps": 20000,
                "sim_time_s": 200.0,
                "fell": False,
                "complete": True,
                "metabolic_rate_w_per_kg": rate,
                "learning_curve_w_per_kg": curve,
                "sparc": -1.8 + 0.1 * smooth,
                "ldlj": UNASSISTED_LDLJ + smooth,
                "jerk_rms_m_per_s3": 4.0 - 2.0 * smooth,
                "com_variance_m2": UNASSISTED_COM_VAR_M2 * var_scale,
                "margin_of_stability_m": 0.08,
                "terrain": terrain,
                "safety_events": {
                    "action_clipped": 0,
                    "rate_limited": 3 * AGENTS.index(agent),
                    "rom_stop": 0,
                },
                "guide_force_rms_n": 30.0,
                "guide_work_j_per_m": 5.0 - AGENTS.index(agent),
                "exo_torque_rms_nm": 0.0 if agent == "unassisted" else 3.2,
                "reward_mean": 0.6,
                # rule-based stalls its second user's first session once; the slowest window differs by agent
                "stalled_windows": int(agent == "rule-based" and user_index == 1 and session == 0),
                "slowest_window_speed_mps": 0.15 if agent == "rule-based" and user_index == 1 and session == 0
                else 1.0 - 0.1 * AGENTS.index(agent),
                "latency_ms": {"p50": 0.05 * (1 + AGENTS.index(agent)), "p99": 0.2, "mean": 0.06},
            }
        )
    return {
        "format": "olive-bench-run/1",
        "spec_hash": f"{AGENTS.index(agent):02x}{user_index:02x}{seed_index:02x}" + "0" * 10,
        "spec": {
            "protocol": PROTOCOL,
            "agent": agent,
            "env_id": env_id(user),
            "user": user,
            "terrain": "course",
            "seed_index": seed_index,
            "sessions": SESSIONS,
            "session_walking_steps": WALKING_STEPS,
            "carry_over": True,
            "base_seed": 20261212,
        },
        "agent": {
            "name": agent,
            "version": "1",
            "card": {"name": agent, "class": f"olive_bench.agents.x:{agent}", "version": "1", "params": {}},
            "config_hash": f"{AGENTS.index(agent) + 1:016x}",
            "privileged": privileged,
        },
        "env": {"id": env_id(user), "version": 0},
        "sessions": sessions,
        "wall_time_s": 40.0,
        "code": {"commit": "abc123def456", "dirty": False},
        "software": {
            "python": "3.11.7",
            "olive_bench": "0.1.0",
            "mujoco": "3.3.0",
            "gymnasium": "1.0.0",
            "numpy": "2.1.0",
        },
        "hardware": {"machine": "x86_64", "processor": "test", "cpus": 2},
        "date": f"2026-12-12T18:0{user_index}:00+00:00",
    }


def write_results(folder: Path, agents: tuple[str, ...] = AGENTS) -> Path:
    """Write one file per run into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for agent in agents:
        for user_index in range(len(USERS)):
            for seed in SEEDS:
                run = make_run(agent, user_index, seed)
                (folder / f"{run['spec_hash']}.json").write_text(json.dumps(run), encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    root = tmp_path_factory.mktemp("leaderboard")
    results = write_results(root / "results")
    out = root / "out" / "leaderboard.json"
    # the known values below are those of reference version v1 (v2 changes only adaptation speed)
    return out, build_leaderboard(results, PROTOCOL, out, references="v1")


def entry_of(document: dict[str, Any], agent: str) -> dict[str, Any]:
    return next(e for e in document["entries"] if e["agent"]["name"] == agent)


def problems_of(path: Path) -> list[str]:
    with pytest.raises(LeaderboardError) as info:
        validate(path)
    return info.value.problems


def tampered(built: tuple[Path, dict[str, Any]], tmp_path: Path, change) -> Path:
    document = copy.deepcopy(built[1])
    change(document)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(document), encoding="utf-8")
    return path


# ==================================================================================================
# Schema and build
# ==================================================================================================
def test_synthetic_runs_match_the_run_schema() -> None:
    for agent in AGENTS:
        assert schema_errors(make_run(agent, 0), "run") == []


def test_leaderboard_file_and_entries_match_schema(built: tuple[Path, dict[str, Any]]) -> None:
    path, document = built
    on_disk = json.loads(path.read_text(encoding="utf-8"))
    assert schema_errors(on_disk, "file") == []
    assert {e["agent"]["name"] for e in on_disk["entries"]} == set(AGENTS)
    for entry in on_disk["entries"]:
        assert schema_errors(entry, "entry") == []
        assert len(entry["runs"]) == len(USERS) * len(SEEDS)
        assert all("learning_curve_w_per_kg" in s for r in entry["runs"] for s in r["sessions"])
    assert len(on_disk["protocol"]["tasks"]) == len(USERS) * len(SEEDS) * SESSIONS
    assert not list(path.parent.glob(".*tmp")), "the atomic write left a temporary file"
    assert validate(path)["entries"] == document["entries"]


def test_known_effort_reduction_values(built: tuple[Path, dict[str, Any]]) -> None:
    document = built[1]
    refs = load_references("v1")
    for agent in ("static", "rule-based"):
        entry = entry_of(document, agent)
        expected = []
        for record in entry["sessions"]:
            user_index = USERS.index(record["env_id"].split("-")[2])
            pct = 100.0 * (1.0 - effort_factor(agent, user_index, record["session"]))
            expected.append(pct)
            assert record["effort_reduction_pct"] == pytest.approx(pct, abs=1e-9)
            assert record["scores"]["effort_reduction"] == pytest.approx(pct / 25.0, abs=1e-9)
        mean = entry["aggregates"]["raw"]["effort_reduction_pct"]["mean"]["point"]
        assert mean == pytest.approx(sum(expected) / len(expected), abs=1e-9)
        assert entry["aggregates"]["scores"]["effort_reduction"]["mean"]["point"] == pytest.approx(
            sum(expected) / len(expected) / refs["dimensions"]["effort_reduction"]["one_at"], abs=1e-9
        )
    static = entry_of(document, "static")
    # Static's worst terrain is stairs at a factor 0.95: 5 % -> 0.2.
    assert all(s["scores"]["terrain_generalisation"] == pytest.approx(0.2) for s in static["sessions"])
    # Rule-based settles after one bin in session 0 (1 - 100 / 400) and at once in session 1.
    rule_sessions = entry_of(document, "rule-based")["sessions"]
    rule = {s["session"]: s for s in rule_sessions if s["env_id"] == env_id("P1")}
    assert rule[0]["convergence_steps"] == 100
    assert rule[0]["scores"]["adaptation_speed"] == pytest.approx(0.75)
    assert rule[1]["scores"]["adaptation_speed"] == pytest.approx(1.0)
    reference = entry_of(document, "unassisted")
    assert reference["is_reference"]
    for record in reference["sessions"]:
        assert record["scores"]["smoothness"] == 0.5 and record["effort_reduction_pct"] == 0.0


def test_intervals_are_ordered_and_record_their_method(built: tuple[Path, dict[str, Any]]) -> None:
    seen = 0

    def walk(value: Any) -> None:
        nonlocal seen
        if isinstance(value, dict):
            if {"point", "low", "high"} <= set(value):
                seen += 1
                assert value["low"] <= value["point"] <= value["high"]
                assert value["method"] == "stratified_bootstrap_percentile"
                assert value["level"] == 0.95 and value["repetitions"] == 2000
                assert value["random_state"] == 20261212
            for item in value.values():
                walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)

    walk(built[1])
    assert seen > 50
    assert [(c["x"], c["y"]) for c in built[1]["comparisons"]["probability_of_improvement"]] == [
        ("rule-based", "static")
    ]
    poi = built[1]["comparisons"]["probability_of_improvement"][0]["interval"]
    assert poi["point"] == 1.0  # rule-based beats static in every session


def test_scores_do_not_depend_on_the_other_agents(built: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    results = write_results(tmp_path / "results", agents=("unassisted", "static"))
    alone = build_leaderboard(results, PROTOCOL, tmp_path / "alone.json", references="v1")
    assert entry_of(alone, "static")["aggregates"] == entry_of(built[1], "static")["aggregates"]


def test_reference_rules() -> None:
    assert linear_score(0.0, 0.0, 25.0) == 0.0 and linear_score(25.0, 0.0, 25.0) == 1.0
    assert linear_score(-5.0, 0.0, 25.0) == 0.0 and linear_score(40.0, 0.0, 25.0) == 1.0
    assert paired_delta_score(-6.0, -7.0, "higher_is_better", "absolute", 1.0) == 1.0
    assert paired_delta_score(-7.0, -7.0, "higher_is_better", "absolute", 1.0) == 0.5
    assert paired_delta_score(0.5e-4, 1e-4, "lower_is_better", "relative", 0.5) == pytest.approx(1.0)
    assert paired_delta_score(1.25e-4, 1e-4, "lower_is_better", "relative", 0.5) == pytest.approx(0.25)
    refs = load_references("v1")
    agent = make_run("static", 0)["sessions"][0]
    fell = {**agent, "fell": True}
    scored = score_session(fell, make_run("unassisted", 0)["sessions"][0], WALKING_STEPS, refs)
    assert set(scored["scores"]) == set(DIMENSIONS)
    assert all(v == 0.0 for v in scored["scores"].values())
    with pytest.raises(LeaderboardError, match="available versions: v1"):
        load_references("v999")


# ==================================================================================================
# Errors while building
# ==================================================================================================
def test_load_results_names_corrupt_and_unknown_files(tmp_path: Path) -> None:
    results = write_results(tmp_path / "results")
    (results / "broken.json").write_text('{"format": "olive-bench-run/1", ', encoding="utf-8")
    (results / "other.json").write_text(json.dumps({"format": "something/9"}), encoding="utf-8")
    bad = make_run("static", 1)
    del bad["sessions"][0]["metabolic_rate_w_per_kg"]
    (results / "missing_key.json").write_text(json.dumps(bad), encoding="utf-8")
    with pytest.raises(LeaderboardError) as info:
        load_results(results)
    text = str(info.value)
    assert "broken.json: not valid JSON" in text
    assert "other.json: unknown format 'something/9'; expected 'olive-bench-run/1'" in text
    assert "missing_key.json" in text and "'metabolic_rate_w_per_kg' is a required property" in text


def test_missing_unassisted_pairs_are_named(tmp_path: Path) -> None:
    results = write_results(tmp_path / "results")
    (results / f"{make_run('unassisted', 1)['spec_hash']}.json").unlink()
    runs = load_results(results)
    with pytest.raises(LeaderboardError) as info:
        build_entry(runs, "static", load_references("v1"))
    text = str(info.value)
    assert "missing paired unassisted runs for" in text
    assert f"env_id={env_id('P2')} seed_index=0 session=0" in text
    assert f"env_id={env_id('P2')} seed_index=0 session=1" in text


def test_privileged_agent_is_refused(tmp_path: Path) -> None:
    results = write_results(tmp_path / "results")
    teacher = make_run("static", 0, privileged=True)
    (results / f"{teacher['spec_hash']}.json").write_text(json.dumps(teacher), encoding="utf-8")
    with pytest.raises(LeaderboardError, match="privileged agents cannot enter a leaderboard: static"):
        build_leaderboard(results, PROTOCOL, tmp_path / "lb.json")
    assert not (tmp_path / "lb.json").exists()
    with pytest.raises(LeaderboardError, match="agent 'static' is privileged"):
        build_entry(load_results(results), "static", load_references("v1"))


def test_unknown_protocol_lists_the_found_ones(tmp_path: Path) -> None:
    results = write_results(tmp_path / "results")
    with pytest.raises(LeaderboardError, match="protocols found: quick"):
        build_leaderboard(results, "paper", tmp_path / "lb.json")


def test_incomplete_task_sets_are_refused(tmp_path: Path) -> None:
    results = write_results(tmp_path / "results")
    (results / f"{make_run('static', 1)['spec_hash']}.json").unlink()
    with pytest.raises(LeaderboardError) as info:
        build_leaderboard(results, PROTOCOL, tmp_path / "lb.json")
    assert f"agent 'static' lacks runs for: env_id={env_id('P2')} seed_index=0 session=0" in str(info.value)
    write_results(results)
    protocol_envs = [env_id(u) for u in ("P1", "P2", "P3")]
    with pytest.raises(LeaderboardError, match=f"no agent has runs of env_id {env_id('P3')}"):
        build_leaderboard(results, PROTOCOL, tmp_path / "lb.json", env_ids=protocol_envs)


# ==================================================================================================
# Validation
# ==================================================================================================
def test_validate_catches_a_tampered_aggregate(built: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        interval = entry_of(document, "static")["aggregates"]["scores"]["effort_reduction"]["iqm"]
        interval["point"] += 0.01

    problems = problems_of(tampered(built, tmp_path, change))
    assert any(
        p.startswith("entry 'static': aggregates.scores.effort_reduction.iqm.point: stored")
        and "recomputed from the raw runs" in p
        for p in problems
    ), problems


def test_validate_catches_a_tampered_raw_metric(built: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        entry_of(document, "rule-based")["runs"][0]["sessions"][0]["metabolic_rate_w_per_kg"] *= 1.1

    problems = problems_of(tampered(built, tmp_path, change))
    assert any("entry 'rule-based': sessions[0].effort_reduction_pct" in p for p in problems), problems


def test_validate_catches_a_missing_run(built: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    def change(document: dict[str, Any]) -> None:
        entry = entry_of(document, "static")
        entry["runs"] = [r for r in entry["runs"] if r["spec"]["user"] != "P2"]

    problems = problems_of(tampered(built, tmp_path, change))
    for session in range(SESSIONS):
        assert (
            f"entry 'static': missing run for env_id={env_id('P2')} seed_index=0 session={session}"
            in problems
        )


def test_validate_catches_unordered_intervals_and_bad_scores(
    built: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    def change(document: dict[str, Any]) -> None:
        interval = entry_of(document, "static")["aggregates"]["scores"]["stability"]["mean"]
        interval["low"] = interval["high"] + 0.5

    problems = problems_of(tampered(built, tmp_path, change))
    assert any("aggregates.scores.stability.mean: interval not ordered" in p for p in problems), problems
    low_problems = [p for p in problems if "aggregates.scores.stability.mean.low" in p]
    assert any("outside [0, 1]" in p for p in low_problems), problems


def test_validate_reports_corrupt_and_schema_invalid_files(
    built: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text(built[0].read_text(encoding="utf-8")[:500], encoding="utf-8")
    with pytest.raises(LeaderboardError, match="corrupt.json: not valid JSON"):
        validate(corrupt)
    nan = tmp_path / "nan.json"
    nan.write_text('{"schema_version": NaN}', encoding="utf-8")
    with pytest.raises(LeaderboardError, match="numbers must be finite"):
        validate(nan)

    def change(document: dict[str, Any]) -> None:
        del document["entries"][0]["aggregates"]

    problems = problems_of(tampered(built, tmp_path, change))
    assert any(
        p.startswith("schema: $.entries[0]") and "'aggregates' is a required property" in p for p in problems
    )


# ==================================================================================================
# Rendering
# ==================================================================================================
def test_render_writes_markdown_and_four_figures(built: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    written = render(built[0], tmp_path / "site")
    assert set(written) == {MARKDOWN_FILE, *FIGURES}
    for name in FIGURES:
        data = written[name].read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 1000, name
    text = written[MARKDOWN_FILE].read_text(encoding="utf-8")
    assert "Scores against fixed references (v1)" in text
    assert "min-max normalised across the compared methods" in text and "Not comparable across tables" in text
    assert "| unassisted (reference) |" in text
    assert "Latency p50 / p99 (ms)" in text and "Guide work (J/m)" in text
    assert "| Stalls (slowest 30 s, m/s) |" in text


def test_stalls_are_counted_beside_falls(built: tuple[Path, dict[str, Any]]) -> None:
    seeds = len(SEEDS)
    stalled = {a: entry_of(built[1], a)["safety"] for a in AGENTS}
    assert stalled["rule-based"]["stalled_sessions"] == seeds  # user 1, session 0, once per seed
    assert stalled["rule-based"]["slowest_window_speed_mps"] == pytest.approx(0.15)
    assert stalled["static"]["stalled_sessions"] == 0
    assert stalled["static"]["slowest_window_speed_mps"] == pytest.approx(0.9)


def test_minmax_table_differs_from_fixed_reference_scores(built: tuple[Path, dict[str, Any]]) -> None:
    table = minmax_table(built[1]["entries"])
    assert set(table) == {"static", "rule-based"}
    assert table["rule-based"]["effort_reduction"] == 1.0 and table["static"]["effort_reduction"] == 0.0
    fixed = {
        a: entry_of(built[1], a)["aggregates"]["scores"]["effort_reduction"]["iqm"]["point"]
        for a in ("static", "rule-based")
    }
    assert all(0.0 < v < 1.0 for v in fixed.values())
    assert not math.isclose(fixed["static"], table["static"]["effort_reduction"] or 0.0)


def test_v2_adaptation_speed_credits_improvement_and_not_a_flat_curve() -> None:
    from olive_bench.leaderboard.references import improvement_gain_pp, improvement_speed_score

    unassisted = [3.0] * 10
    learner = [3.0, 2.8, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7]
    flat = [2.91] * 10
    assert improvement_gain_pp(learner, unassisted) == pytest.approx(10.0)
    assert improvement_gain_pp(flat, unassisted) == pytest.approx(0.0, abs=1e-12)
    # the learner settles at bin 1 (2.8 is within 5 % of 2.7): speed 1 - 100 / 1000 = 0.9; gain 10 pp = full
    score, steps = improvement_speed_score(learner, unassisted, 1000, 0.05, 100, 0.0, 10.0)
    assert steps == 100 and score == pytest.approx(0.9)
    score, steps = improvement_speed_score(flat, unassisted, 1000, 0.05, 100, 0.0, 10.0)
    assert steps == 0 and score == 0.0
    half, _ = improvement_speed_score([3.0, 2.85, 2.85, 2.85], [3.0] * 4, 400, 0.05, 100, 0.0, 10.0)
    assert half == pytest.approx(0.5 * (1.0 - 100 / 400))
    assert improvement_speed_score([2.9], [3.0], 100, 0.05, 100, 0.0, 10.0) == (0.0, None)
    assert load_references()["version"] == "v2"
    assert load_references("v2")["dimensions"]["adaptation_speed"]["rule"] == "improvement_convergence"
