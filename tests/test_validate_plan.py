"""The task plan of benchmarks/validate_sim.py: ``--sections`` runs what the chosen sections need."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import validate_sim

from olive_bench.specs import terrain_names, user_names


def plan(*argv: str) -> list[str]:
    args = validate_sim.parse_args(list(argv))
    return [t["key"] for t in validate_sim.plan_tasks(args, tuple(user_names()), tuple(terrain_names()))]


def test_default_plan_runs_every_section() -> None:
    keys = plan()
    assert {k.split("/")[0] for k in keys} == {"gait", "fatigue", "sweep", "robust"}
    assert len([k for k in keys if k.startswith("robust/")]) == len(user_names()) * len(terrain_names()) * 3
    assert validate_sim.task_total(validate_sim.plan_tasks(
        validate_sim.parse_args([]), tuple(user_names()), tuple(terrain_names()))) == len(keys) + 5


def test_effort_sections_skip_robustness_but_keep_their_references() -> None:
    keys = plan("--sections", "3,4,5")
    assert not [k for k in keys if k.startswith("robust/")]
    assert keys.count("gait/P1/flat") == 1  # the source of section 3's profile
    assert not [k for k in keys if k.startswith("gait/") and k != "gait/P1/flat"]
    assert "fatigue/P1/flat" in keys and "sweep/stairs/P1/zero" in keys and "sweep/flat/P6/zero" in keys


def test_stairs_section_alone_keeps_p1_flat_sweep_as_its_reference() -> None:
    keys = plan("--sections", "5")
    assert "sweep/flat/P1/zero" in keys and "sweep/stairs/P1/zero" in keys
    assert not [k for k in keys if k.startswith("sweep/flat/P2/")]


def test_unknown_section_is_refused_with_the_choices(capsys) -> None:
    with pytest.raises(SystemExit):
        validate_sim.parse_args(["--sections", "2,6"])
    err = capsys.readouterr().err
    assert "unknown section(s) 6" in err and "valid choices: 1, 2, 3, 4, 5" in err
