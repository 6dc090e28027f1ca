"""The main job: run a protocol for some agents, then build, validate and render its leaderboard.

``olive-bench run`` is a thin call to :func:`evaluate`. Results land in ``<results_dir>/<protocol>/``
(one file per run, resumable); the leaderboard (JSON, Markdown, figures) in ``<out_dir>/<protocol>/``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

from olive_bench.harness.protocol import REFERENCE_AGENT, Protocol, expand, get_protocol

DEFAULT_RESULTS_DIR = Path("olive-bench-results")
"""Where ``olive-bench run`` keeps result files unless told otherwise (relative to the working directory)."""


def available_agents(folder: str | None = None) -> tuple[str, ...]:
    """Cards whose agent class's module is importable here (privileged agents are refused later, by the
    leaderboard)."""
    from olive_bench.agents.cards import card_names, load_card

    return tuple(name for name in card_names(folder)
                 if importlib.util.find_spec(load_card(name, folder).class_path.partition(":")[0]) is not None)


def custom_protocol(name: str, sessions: int | None = None, walking_steps: int | None = None,
                    seeds: int | None = None, users: tuple[str, ...] | None = None,
                    carry_over: bool | None = None) -> Protocol:
    """A shipped protocol with some fields changed; its name records the changes (``quick+steps=50``)."""
    protocol = get_protocol(name)
    changes: dict[str, Any] = {}
    tags = []
    for field, tag, value in (("sessions", "sessions", sessions), ("session_walking_steps", "steps", walking_steps),
                              ("seeds", "seeds", seeds)):
        if value is not None:
            changes[field] = value
            tags.append(f"{tag}={value}")
    if carry_over is not None and carry_over != protocol.carry_over:
        changes["carry_over"] = carry_over
        tags.append(f"carry_over={'on' if carry_over else 'off'}")
    if users is not None:
        known = {t.user for t in protocol.tasks}
        unknown = [u for u in users if u not in known]
        if unknown:
            raise ValueError(f"protocol {name!r} has no user(s) {', '.join(unknown)}; valid choices: "
                             f"{', '.join(sorted(known))}")
        changes["tasks"] = tuple(t for t in protocol.tasks if t.user in users)
        tags.append("users=" + ",".join(users))
    if not changes:
        return protocol
    return protocol.replace(name="+".join([name, *tags]), **changes)


def evaluate(protocol: Protocol, agents: tuple[str, ...] | list[str], results_dir: str | Path = DEFAULT_RESULTS_DIR,
             out_dir: str | Path | None = None, workers: int | None = None, backend: str = "local",
             progress: bool = True, leaderboard: bool = True) -> dict[str, Any]:
    """Run ``protocol`` for ``agents`` (plus the unassisted reference) and write its leaderboard.

    Returns ``{"results": [...], "leaderboard": path or None, "rendered": [paths]}``.
    """
    from olive_bench.harness.runner import run_all

    specs = expand(protocol, list(agents))
    results = run_all(specs, results_dir, workers=workers, backend=backend, progress=progress)
    out: dict[str, Any] = {"results": results, "leaderboard": None, "rendered": []}
    if not leaderboard:
        return out
    from olive_bench.leaderboard.build import build_leaderboard
    from olive_bench.leaderboard.render import render

    target = Path(out_dir if out_dir is not None else Path(results_dir) / "leaderboard") / protocol.name
    board_path = target / "leaderboard.json"
    build_leaderboard(Path(results_dir) / protocol.name, protocol.name, board_path, agents=list(agents),
                      env_ids=list(protocol.env_ids), seed_indices=list(range(protocol.seeds)),
                      spec_hashes=[s.spec_hash for s in specs])
    out["leaderboard"] = board_path
    out["rendered"] = list(render(board_path, target).values())
    return out


__all__ = ["DEFAULT_RESULTS_DIR", "REFERENCE_AGENT", "available_agents", "custom_protocol", "evaluate"]
