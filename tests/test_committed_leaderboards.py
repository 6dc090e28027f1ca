"""Every committed leaderboard validates: schema, complete tasks, ordered intervals, recomputable aggregates."""

from __future__ import annotations

from pathlib import Path

import pytest

from olive_bench.leaderboard.validation import validate

BOARDS = sorted((Path(__file__).resolve().parent.parent / "leaderboards").glob("*/leaderboard.json"))


def test_there_is_a_committed_quick_leaderboard() -> None:
    names = {p.parent.name for p in BOARDS}
    assert "quick" in names


@pytest.mark.parametrize("path", BOARDS, ids=lambda p: p.parent.name)
def test_committed_leaderboard_is_valid_and_complete(path: Path) -> None:
    document = validate(path)
    agents = {e["agent"]["name"] for e in document["entries"]}
    assert {"unassisted", "static", "rule-based"} <= agents
    for entry in document["entries"]:
        assert entry["agent"]["privileged"] is False
    for name in ("leaderboard.md", "comparison.png", "learning_curve.png", "terrain.png", "radar.png",
                 "COMMANDS.md"):
        assert (path.parent / name).stat().st_size > 0, f"{name} missing next to {path}"
