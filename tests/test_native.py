"""The mypyc-compiled simulator modules: the same bits as their Python sources, built in CI, never stale.

``olive_bench/native.py`` chooses between them; ``setup.py`` compiles them."""

from __future__ import annotations

import ast
import hashlib
import importlib.machinery
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from olive_bench import native

ROOT = Path(__file__).resolve().parents[1]
needs_compiled = pytest.mark.skipif(native.compiled_status() != "current",
                                    reason="the simulator's modules are not compiled here")


@pytest.mark.skipif(not os.environ.get("CI"), reason="only CI must have mypyc and a C compiler")
def test_the_modules_are_compiled_and_current_in_ci() -> None:
    assert native.compiled_status() == "current"
    assert native.NATIVE_BACKEND == "compiled"


def test_setup_compiles_the_modules_that_native_chooses_between() -> None:
    tree = ast.parse((ROOT / "setup.py").read_text())
    listed = next(node.value for node in ast.walk(tree) if isinstance(node, ast.Assign)
                  and any(isinstance(t, ast.Name) and t.id == "NATIVE_MODULES" for t in node.targets))
    assert ast.literal_eval(listed) == native.NATIVE_MODULES


def test_a_bad_choice_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="OLIVE_BENCH_NATIVE='fast' is not a valid choice; valid: auto, compiled, python"):
        native._choose("fast")
    assert native._choose("python") == "python"


def _fake_build(folder: Path, changed: str | None = None, drop: str | None = None) -> None:
    """A copy of the compiled modules' files in ``folder`` (the extensions as empty files): the recorded
    digests are those of the real sources, and ``changed`` gets an edited source, ``drop`` no extension."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    digests = {}
    for name in native.NATIVE_MODULES:
        text = _real(name).read_bytes()
        digests[name] = hashlib.sha256(text).hexdigest()
        fake = folder.joinpath(*name.split("."))
        fake.parent.mkdir(parents=True, exist_ok=True)
        fake.with_suffix(".py").write_bytes(text + (b"\n# edited\n" if name == changed else b""))
        if name != drop:
            fake.with_name(fake.name + suffix).write_bytes(b"")
    folder.joinpath(*native.GROUP_MODULE.split(".")).with_suffix(suffix).write_bytes(b"")
    folder.joinpath(native.SOURCES_FILE).write_text(json.dumps({"sources": digests}))


def _real(module: str) -> Path:
    return ROOT.joinpath("olive_bench", *module.split(".")).with_suffix(".py")


def test_an_edited_source_is_not_shadowed_by_its_stale_build(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(native, "_HERE", tmp_path)
    _fake_build(tmp_path)
    assert native.compiled_status() == "current"
    _fake_build(tmp_path, changed="sim.human")
    status = native.compiled_status()
    assert status == ("the compiled simulator modules are older than their sources (olive_bench/sim/human.py "
                      "changed since the build)")
    with pytest.warns(RuntimeWarning, match=r"human.py changed since the build\): the Python sources run instead"):
        assert native._choose("auto") == "python"
    with pytest.raises(ImportError, match=r"OLIVE_BENCH_NATIVE=compiled, but .*human.py changed.*pip install -e \."):
        native._choose("compiled")


def test_a_missing_or_partial_build_is_named(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(native, "_HERE", tmp_path)
    for name in native.NATIVE_MODULES:
        fake = tmp_path.joinpath(*name.split(".")).with_suffix(".py")
        fake.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(_real(name), fake)
    assert "not compiled" in native.compiled_status()
    _fake_build(tmp_path, drop="sim.terrain")
    assert native.compiled_status() == "the compiled simulator modules are incomplete (missing: sim.terrain)"
    _fake_build(tmp_path)
    tmp_path.joinpath(native.SOURCES_FILE).unlink()
    assert f"no readable {native.SOURCES_FILE}" in native.compiled_status()


_ROLLOUTS = textwrap.dedent("""
    import hashlib, json
    import numpy as np, gymnasium as gym
    import olive_bench
    from olive_bench.envs import reward as reward_module
    from olive_bench.sim import human, simulator
    from olive_bench.native import NATIVE_BACKEND
    digests = {}
    for terrain, user in (("Course", "P2"), ("Stairs", "HeavyTall"), ("Uneven", "Hemiparetic")):
        env = gym.make(f"olive_bench/HipExo-{terrain}-{user}-v0")
        obs, info = env.reset(seed=4)
        rng = np.random.default_rng(6)
        h = hashlib.sha256()
        for _ in range(700):
            obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            h.update(obs.tobytes() + np.float64(reward).tobytes())
            for key in ("metabolic_rate", "human_joint_torque", "exo_torque", "com", "guide_force", "gait_phase"):
                h.update(np.asarray(info[key], dtype=np.float64).tobytes())
            h.update(repr((info["walking_steps"], info["safety_events"], info["terrain"])).encode())
            if term or trunc:
                break
        digests[f"{terrain}-{user}"] = h.hexdigest()
    print(json.dumps({"native": NATIVE_BACKEND, "files": [human.__file__, simulator.__file__, reward_module.__file__], "digests": digests}))
""")


def _rollouts(choice: str) -> dict:
    env = dict(os.environ, OLIVE_BENCH_NATIVE=choice)
    done = subprocess.run([sys.executable, "-c", _ROLLOUTS], env=env, capture_output=True, text=True, timeout=600,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@needs_compiled
def test_the_compiled_modules_give_the_python_sources_bits() -> None:
    """Three 7 s rollouts (random torque; course, stairs and cobbles), every observation, reward and
    ground-truth value hashed: the same digests from the compiled modules and from the sources."""
    compiled, python = _rollouts("compiled"), _rollouts("python")
    assert compiled["native"] == "compiled" and all(not f.endswith(".py") for f in compiled["files"])
    assert python["native"] == "python" and all(f.endswith(".py") for f in python["files"])
    assert compiled["digests"] == python["digests"]
