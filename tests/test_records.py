"""benchmarks/records/: every committed record is listed in its README and is readable by the scripts."""

import json
import sys
from pathlib import Path

import pytest

RECORDS = Path(__file__).resolve().parents[1] / "benchmarks" / "records"
sys.path.insert(0, str(RECORDS.parent))
import sweep_seeds


def record_files() -> list[Path]:
    return sorted(p for p in RECORDS.iterdir() if p.name != "README.md")


def test_every_record_is_listed_in_the_readme_and_every_listed_record_exists() -> None:
    readme = (RECORDS / "README.md").read_text()
    listed = {line.split("`")[1] for line in readme.splitlines() if line.startswith("| `")}
    assert listed == {p.name for p in record_files()}


@pytest.mark.parametrize("path", [p for p in record_files() if p.suffix == ".json"], ids=lambda p: p.name)
def test_every_json_record_parses_and_names_how_it_was_run(path: Path) -> None:
    data = json.loads(path.read_text())
    assert "arguments" in data or "command" in data.get("meta", {})  # env_speed.py writes "meta"
    # validate_sim.py records say in their name which sections they hold: the full run (validate_*), sections
    # 4 and 5 (sections45_*), 4 alone (section4_*) or 5 alone (section5_*)
    holds = {"validate": "45", "sections45": "45", "section4": "4", "section5": "5"}.get(path.name.split("_")[0])
    if holds is not None:
        seed, sweep, stairs = sweep_seeds.load_record(path)
        assert seed == int(data["arguments"]["seed"]) and f"seed{seed}" in path.name
        assert (sweep is not None) == ("4" in holds)
        assert (stairs is not None) == ("5" in holds)  # section 5b with P1's flat column
