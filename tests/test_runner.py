"""Protocols, run specifications, the runner's results, resumption after a kill, and executors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from olive_bench.harness import protocol as proto
from olive_bench.harness.runner import ResultError, read_result, result_path, run, run_all

VOLATILE = ("wall_time_s", "date", "latency_ms", "code")
"""Result fields that legitimately differ between two executions of the same spec."""


def tiny(name: str = "quick", steps: int = 12, users: tuple[str, ...] = ("P1",)) -> proto.Protocol:
    base = proto.get_protocol(name)
    return base.replace(name=f"{name}+test", tasks=tuple(t for t in base.tasks if t.user in users),
                        sessions=1, session_walking_steps=steps)


def stable(result: dict) -> dict:
    """A result without the fields that depend on timing or the machine's state."""
    out = {k: v for k, v in result.items() if k not in VOLATILE}
    out["sessions"] = [{k: v for k, v in s.items() if k not in VOLATILE} for s in result["sessions"]]
    return out


def test_protocols_expand_with_the_reference_and_agent_independent_seeds() -> None:
    quick = proto.get_protocol("quick")
    specs = proto.expand(quick, ["unassisted"])
    assert [s.agent for s in specs] == ["unassisted"] * len(quick.tasks)
    assert len({s.spec_hash for s in specs}) == len(specs)
    again = proto.expand(quick, [])
    assert [s.spec_hash for s in again] == [s.spec_hash for s in specs]
    spec = specs[0]
    assert proto.RunSpec.from_dict(json.loads(json.dumps(spec.as_dict()))) == spec
    assert spec.env_seed(0) != spec.env_seed(1) and spec.env_seed(0) != spec.agent_seed(0)
    assert 0 <= spec.env_seed(0) < 2**63
    paper = proto.get_protocol("paper")
    assert paper.sessions == 3 and paper.session_walking_steps == 5000
    assert {t.user for t in paper.tasks} == {"P1", "P2", "P3", "P4", "P5", "P6"}
    assert {t.terrain for t in paper.tasks} == {"course"}
    heldout = {t.user for t in proto.get_protocol("heldout").tasks}
    assert heldout == {"Older", "Hemiparetic", "HeavyTall"}
    assert {t.terrain for t in proto.get_protocol("terrain").tasks} == {"flat", "slope", "stairs", "uneven"}


def test_bad_protocol_and_agent_names_list_the_choices() -> None:
    with pytest.raises(ValueError, match="valid choices: paper, heldout, terrain, quick"):
        proto.get_protocol("papers")
    with pytest.raises(ValueError, match="unknown agent 'nobody'; valid choices: .*unassisted"):
        proto.expand(proto.get_protocol("quick"), ["nobody"])
    with pytest.raises(ValueError, match="session_walking_steps must be an integer >= 1"):
        proto.get_protocol("quick").replace(session_walking_steps=0)


def test_a_run_reaches_its_walking_steps_and_repeats_exactly() -> None:
    spec = proto.expand(tiny(steps=12), [])[0]
    first, second = run(spec), run(spec)
    assert stable(first) == stable(second)
    session = first["sessions"][0]
    assert session["complete"] and not session["fell"]
    assert session["walking_steps"] >= 12
    # about 0.5 s per walking step at the user's cadence, 100 control steps per second
    assert 0.35 * 100 * 12 < session["control_steps"] < 0.8 * 100 * 13
    assert 1.2 < session["metabolic_rate_w_per_kg"] < 12.0
    assert session["terrain"]["flat"]["control_steps"] == session["control_steps"]
    assert session["exo_torque_rms_nm"] == 0.0
    assert session["latency_ms"]["p99"] >= session["latency_ms"]["p50"] > 0.0
    assert first["agent"]["name"] == "unassisted" and first["agent"]["privileged"] is False


def test_corrupt_and_mismatched_result_files_raise_naming_the_file(tmp_path: Path) -> None:
    spec = proto.expand(tiny(), [])[0]
    path = result_path(tmp_path, spec)
    path.parent.mkdir(parents=True)
    path.write_text('{"format": "olive-bench-run/1", "spec"')
    with pytest.raises(ResultError, match=f"{path.name}.*not JSON"):
        run_all([spec], tmp_path, workers=1, progress=False)
    path.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ResultError, match="expected 'olive-bench-run/1'"):
        read_result(path)
    with pytest.raises(ValueError, match="unknown backend 'spark'; valid choices: local, ray"):
        run_all([spec], tmp_path, backend="spark")


def test_a_changed_card_is_refused(tmp_path: Path) -> None:
    (tmp_path / "unassisted.toml").write_text(
        '[agent]\nname = "unassisted"\nclass = "olive_bench.agents.base:Unassisted"\nversion = "2"\n')
    spec = proto.expand(tiny(), [])[0]
    with pytest.raises(ValueError, match="changed since the run was specified"):
        run(spec, agents_folder=str(tmp_path))


def test_pool_and_ray_give_the_results_of_one_process(tmp_path: Path) -> None:
    specs = proto.expand(tiny("terrain", steps=8), [])[:3]
    serial = run_all(specs, tmp_path / "serial", workers=1, progress=False)
    pooled = run_all(specs, tmp_path / "pool", workers=2, progress=False)
    assert [stable(r) for r in serial] == [stable(r) for r in pooled]
    pytest.importorskip("ray")
    rayed = run_all(specs, tmp_path / "ray", workers=2, backend="ray", progress=False)
    assert [stable(r) for r in serial] == [stable(r) for r in rayed]


def test_a_killed_sweep_keeps_finished_runs_and_resumes(tmp_path: Path) -> None:
    results = tmp_path / "results"
    cmd = [sys.executable, "-m", "olive_bench.cli", "run", "--protocol", "terrain", "--users", "P1", "--steps", "8",
           "--agents", "unassisted", "--workers", "1", "--no-leaderboard", "--no-progress", "--results", str(results)]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    sweep = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    folder = results / "terrain+steps=8+users=P1"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list(folder.glob("*.json")):
        if sweep.poll() is not None:
            break
        time.sleep(0.2)
    sweep.send_signal(signal.SIGKILL)
    sweep.wait()
    finished = {p: p.stat().st_mtime_ns for p in folder.glob("*.json")}
    assert 1 <= len(finished) < 4, "the sweep should have been killed after its first run"
    for path in finished:
        assert read_result(path)["sessions"][0]["complete"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    after = {p: p.stat().st_mtime_ns for p in folder.glob("*.json")}
    assert len(after) == 4
    assert all(after[p] == t for p, t in finished.items()), "finished runs must not be run again"
    assert not list(folder.glob(".*.tmp"))


def test_the_session_recorder_grows_past_its_first_chunk() -> None:
    from olive_bench.harness import session

    rec = session._Recorder()
    buf = rec.buf
    for i in range(session._CHUNK * 2 + 5):
        row = rec.row()
        buf["metabolic"][row] = i
    assert rec.n == session._CHUNK * 2 + 5
    assert np.array_equal(rec.get("metabolic"), np.arange(rec.n, dtype=float))
