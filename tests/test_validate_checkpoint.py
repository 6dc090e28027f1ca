"""benchmarks/validate_sim.py keeps every finished task on disk, so an interrupted run loses none of them."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import validate_sim

SCRIPT = Path(validate_sim.__file__)


def _task(key: str, seed: int = 0) -> dict:
    return {"key": key, "kind": "gait", "user": "P2", "terrain": "flat", "seed": seed}


def test_only_successful_tasks_of_the_same_code_and_parameters_are_reused(tmp_path: Path) -> None:
    path = tmp_path / "v.json.tasks.jsonl"
    ckpt = validate_sim.TaskCheckpoint(path, "code-a")
    ckpt.open()
    ckpt.add(_task("gait/P2/flat"), {"ok": True, "speed_mps": 1.3, "wall_s": 2.0})
    ckpt.add(_task("gait/P2/slope"), {"ok": False, "error": "boom", "wall_s": 1.0})
    ckpt.close()
    with path.open("a") as f:
        f.write('{"fingerprint": "code-a", "key": "gait/P2/sta')  # a line cut short by a crash
    stored = validate_sim.TaskCheckpoint(path, "code-a").load()
    assert [key for key, _ in stored.values()] == ["gait/P2/flat"]
    assert validate_sim.TaskCheckpoint(path, "code-b").load() == {}

    tasks = [_task("gait/P2/flat"), _task("gait/P2/slope"), _task("gait/P2/uneven")]
    reused, to_run = validate_sim.reused_results(tasks, stored, seed=0)
    assert reused == {"gait/P2/flat": {"ok": True, "speed_mps": 1.3, "wall_s": 2.0, "reused": True}}
    assert [t["key"] for t in to_run] == ["gait/P2/slope", "gait/P2/uneven"]
    # the same key with other parameters (here the seed) is run again
    reused, to_run = validate_sim.reused_results([_task("gait/P2/flat", seed=7)], stored, seed=0)
    assert reused == {} and len(to_run) == 1


def test_a_run_keeps_the_lines_of_other_code_and_drops_only_a_torn_line(tmp_path: Path) -> None:
    path = tmp_path / "v.json.tasks.jsonl"
    old = validate_sim.TaskCheckpoint(path, "code-old")
    old.open()
    old.add(_task("robust/P2/flat/zero"), {"ok": True, "falls": 0})
    old.close()
    with path.open("a") as f:
        f.write('{"fingerprint": "code-old", "key": "robust/P2/sl')  # cut short by a crash
    new = validate_sim.TaskCheckpoint(path, "code-new")
    assert new.load() == {}  # nothing of the old code is reused ...
    new.open()
    new.add(_task("sweep/flat/P2/zero"), {"ok": True, "reduction": 0.0})
    new.close()
    keys = [(rec["fingerprint"], rec["key"]) for rec in _lines(path)]  # ... but nothing is deleted
    assert keys == [("code-old", "robust/P2/flat/zero"), ("code-new", "sweep/flat/P2/zero")]
    reusable_by_old = validate_sim.TaskCheckpoint(path, "code-old").load().values()
    assert [k for k, _ in reusable_by_old] == ["robust/P2/flat/zero"]


def test_a_run_with_other_sections_or_seed_does_not_replace_a_figures_file(tmp_path: Path) -> None:
    out = tmp_path / "v.json"
    first = validate_sim.parse_args(["--sections", "2", "--json", str(out)])
    out.write_text(json.dumps({"arguments": validate_sim.stored_arguments(first)}))
    same = validate_sim.parse_args(["--sections", "2", "--json", str(out)])
    assert validate_sim.json_target_clash(same) is None  # the same command run again
    with pytest.raises(SystemExit):
        validate_sim.parse_args(["--sections", "4", "--seed", "2", "--json", str(out)])
    clash = validate_sim.json_target_clash(validate_sim.parse_args(
        ["--sections", "4", "--seed", "2", "--json", str(out), "--overwrite"]))
    assert clash == "holds the figures of another run (--sections 2 there, 4 here; --seed 0 there, 2 here)"
    other = tmp_path / "notes.json"
    other.write_text("[1, 2]")
    assert validate_sim.json_target_clash(validate_sim.parse_args(["--json", str(other), "--overwrite"])) == \
        "exists and is not a figures file of this script"


def test_the_clash_error_names_the_file_and_the_way_out(tmp_path: Path) -> None:
    out = tmp_path / "v.json"
    out.write_text(json.dumps({"arguments": {"sections": "('2',)", "seed": "0", "quick": "False",
                                             "minutes": "10.0", "sweep_torque": "limit"}}))
    proc = subprocess.run([sys.executable, str(SCRIPT), "--sections", "4", "--json", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert f"--json {out} holds the figures of another run (--sections 2 there, 4 here)" in proc.stderr
    assert "pass --overwrite to replace it" in proc.stderr
    assert json.loads(out.read_text())["arguments"]["sections"] == "('2',)"  # untouched


def test_follow_ups_of_a_reused_flat_gait_are_planned(tmp_path: Path) -> None:
    gait = {"key": "gait/P1/flat", "kind": "gait", "user": "P1", "terrain": "flat", "seed": 3}
    moment = np.sin(np.linspace(0.0, 2.0 * np.pi, validate_sim.N_BINS))
    result = {"ok": True, "mass_kg": 70.0, "hip_moment_nm": [list(40.0 * moment)] * 2}
    stored = {validate_sim.task_digest(gait): ("gait/P1/flat", result)}
    reused, to_run = validate_sim.reused_results([gait], stored, seed=0)
    assert list(reused) == ["gait/P1/flat"]
    follow_ups = sorted(f"assist/P1/flat/{c}" for c in validate_sim.ASSIST_CONDITIONS)
    assert sorted(t["key"] for t in to_run) == follow_ups
    # once they are stored as well, nothing is left to run
    stored |= {validate_sim.task_digest(t): (t["key"], {"ok": True}) for t in to_run}
    reused, to_run = validate_sim.reused_results([gait], stored, seed=0)
    assert to_run == [] and len(reused) == 1 + len(validate_sim.ASSIST_CONDITIONS)


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()] if path.is_file() else []


def test_an_interrupted_run_keeps_its_finished_tasks_and_the_same_command_continues(tmp_path: Path) -> None:
    out_json = tmp_path / "v.json"
    ckpt = validate_sim.checkpoint_path(out_json)
    cmd = [sys.executable, str(SCRIPT), "--sections", "1", "--workers", "2", "--json", str(out_json)]
    # a test runner started in the background (``cmd &``) has SIGINT ignored, and the script would
    # inherit that; a handler of ours is reset to the default at exec, as in a terminal
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 300
    while not _lines(ckpt) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert _lines(ckpt), "no task finished within 300 s"
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, out
    assert "interrupted: the finished tasks are kept in" in out
    assert not out_json.exists()
    kept = {rec["key"]: rec["result"] for rec in _lines(ckpt)}
    assert 1 <= len(kept) < 10

    again = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"reusing {len(kept)} finished tasks" in again.stdout
    payload = json.loads(out_json.read_text())
    assert len(payload["tasks"]) == 10 and all(r["ok"] for r in payload["tasks"].values())
    for key, result in kept.items():  # reused as stored, not run again
        assert payload["tasks"][key] == {**result, "reused": True}
    assert sum(bool(r.get("reused")) for r in payload["tasks"].values()) == len(kept)
    assert len(_lines(ckpt)) == 10


def test_sigterm_stops_the_run_with_its_workers_and_keeps_the_finished_tasks(tmp_path: Path) -> None:
    out_json = tmp_path / "v.json"
    ckpt = validate_sim.checkpoint_path(out_json)
    cmd = [sys.executable, str(SCRIPT), "--sections", "1", "--workers", "2", "--json", str(out_json)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 300
    while not _lines(ckpt) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert _lines(ckpt), "no task finished within 300 s"
    workers = [int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
    assert workers, "the run has no worker processes"
    proc.send_signal(signal.SIGTERM)  # to the main process only, as `kill` does
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, out
    assert "interrupted: the finished tasks are kept in" in out
    assert len(_lines(ckpt)) >= 1
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{w}").exists() for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(Path(f"/proc/{w}").exists() for w in workers), "worker processes outlived the run"
