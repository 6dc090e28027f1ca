"""The olive-bench command: the main job end to end, listings, leaderboard commands and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from olive_bench.cli import main


def test_run_writes_results_and_a_valid_rendered_leaderboard(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    results = tmp_path / "results"
    code = main(["run", "--steps", "8", "--users", "P1", "--agents", "static", "--no-progress",
                 "--results", str(results)])
    out = capsys.readouterr().out
    assert code == 0
    assert "protocol quick+steps=8+users=P1" in out and "| static |" in out
    folder = results / "quick+steps=8+users=P1"
    assert len(list(folder.glob("*.json"))) == 2  # static and the unassisted reference
    board = results / "leaderboard" / "quick+steps=8+users=P1"
    for name in ("leaderboard.json", "leaderboard.md", "comparison.png", "learning_curve.png", "terrain.png",
                 "radar.png"):
        assert (board / name).stat().st_size > 0
    assert main(["leaderboard", "validate", str(board / "leaderboard.json")]) == 0
    assert main(["leaderboard", "show", str(board / "leaderboard.json")]) == 0
    assert "| static |" in capsys.readouterr().out
    # build again from the result files alone
    rebuilt = tmp_path / "rebuilt.json"
    assert main(["leaderboard", "build", "--results", str(folder), "--out", str(rebuilt)]) == 0
    first, second = json.loads((board / "leaderboard.json").read_text()), json.loads(rebuilt.read_text())
    assert [e["aggregates"] for e in first["entries"]] == [e["aggregates"] for e in second["entries"]]


def test_a_tampered_leaderboard_fails_validation_with_its_problem(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture) -> None:
    board = Path(__file__).resolve().parent.parent / "leaderboards" / "quick" / "leaderboard.json"
    document = json.loads(board.read_text())
    document["entries"][0]["aggregates"]["scores"]["effort_reduction"]["iqm"]["point"] += 0.1
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(document))
    assert main(["leaderboard", "validate", str(tampered)]) == 2
    assert "effort_reduction" in capsys.readouterr().err


def test_listings_name_the_agents_and_protocols(capsys: pytest.CaptureFixture) -> None:
    assert main(["list", "agents"]) == 0
    agents = capsys.readouterr().out
    for name in ("unassisted", "static", "rule-based", "rule-based-intent"):
        assert name in agents
    assert main(["list", "protocols"]) == 0
    protocols = capsys.readouterr().out
    assert "paper     6 tasks x 3 sessions x  5000 steps" in protocols
    for name in ("heldout", "terrain", "quick"):
        assert name in protocols


@pytest.mark.parametrize(("argv", "message"), [
    (["run", "--protocol", "papers"], "invalid choice: 'papers' (choose from 'paper', 'heldout', 'terrain', 'quick')"),
    (["run", "--workers", "0"], "expected a whole number >= 1, got 0"),
    (["run", "--backend", "spark"], "invalid choice: 'spark' (choose from 'local', 'ray')"),
    (["list", "cards"], "invalid choice: 'cards'"),
])
def test_bad_flags_name_the_valid_choices(argv: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_unknown_agents_users_and_corrupt_results_give_clear_errors(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "--agents", "nobody", "--no-progress", "--results", str(tmp_path)]) == 2
    assert "unknown agent 'nobody'; valid choices:" in capsys.readouterr().err
    assert main(["run", "--users", "P9", "--no-progress", "--results", str(tmp_path)]) == 2
    assert "has no user(s) P9; valid choices: P1, P4" in capsys.readouterr().err
    folder = tmp_path / "quick+steps=8+users=P1"
    folder.mkdir()
    (folder / "broken.json").write_text("{not json")
    assert main(["leaderboard", "build", "--results", str(folder)]) == 2
    assert "broken.json" in capsys.readouterr().err
