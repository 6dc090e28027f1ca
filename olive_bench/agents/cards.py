"""Agent cards: one TOML file per agent configuration, in the top-level ``agents/`` folder.

A card names the agent's class and its hyperparameters::

    [agent]
    name = "static"                                  # must match the file name
    class = "olive_bench.agents.static:Static"       # module:attribute of the class
    version = "1"
    description = "One fixed gait-phase profile for every user and terrain."

    [params]                                         # keyword arguments of the class
    peak_torque = 0.6

The folder ships inside the wheel as ``olive_bench/agent_cards``; point the suite at your own folder
with ``OLIVE_BENCH_AGENTS_DIR`` or the ``folder`` argument. Small files a card needs (checkpoints)
sit next to it and are found with :func:`card_file`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

AGENTS_DIR_ENV = "OLIVE_BENCH_AGENTS_DIR"


class CardError(ValueError):
    """An agent card is missing, malformed, or names a class that cannot be built."""


@dataclasses.dataclass(frozen=True)
class AgentCard:
    """A validated agent card."""

    name: str
    class_path: str
    """``module:attribute`` of the agent class."""
    version: str
    description: str
    params: dict[str, Any]
    path: str
    """File the card was read from."""

    @property
    def config_hash(self) -> str:
        """SHA-256 (first 16 hex digits) of the card's name, class, version and parameters."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable content of the card (without its path)."""
        return {"name": self.name, "class": self.class_path, "version": self.version, "params": self.params}


def agents_dir(folder: str | os.PathLike[str] | None = None) -> Path:
    """The folder of agent cards: ``folder``, else ``$OLIVE_BENCH_AGENTS_DIR``, else the shipped cards."""
    if folder is not None:
        return Path(folder)
    if os.environ.get(AGENTS_DIR_ENV):
        return Path(os.environ[AGENTS_DIR_ENV])
    return Path(str(resources.files("olive_bench.agent_cards")))


def card_names(folder: str | os.PathLike[str] | None = None) -> tuple[str, ...]:
    """Names of every card in the folder, sorted."""
    root = agents_dir(folder)
    if not root.is_dir():
        raise CardError(f"agent card folder {root} does not exist (set {AGENTS_DIR_ENV} to a folder of *.toml cards)")
    return tuple(sorted(p.stem for p in root.glob("*.toml")))


def card_file(name: str, folder: str | os.PathLike[str] | None = None) -> Path:
    """Path of a file that ships next to the cards (a checkpoint); raises if it is missing."""
    path = agents_dir(folder) / name
    if not path.is_file():
        raise CardError(f"agent file {path} is missing; it must ship next to the agent cards")
    return path


def load_card(name: str, folder: str | os.PathLike[str] | None = None) -> AgentCard:
    """Read and validate ``<folder>/<name>.toml``; unknown names raise listing the valid ones."""
    names = card_names(folder)
    if name not in names:
        raise CardError(f"unknown agent {name!r}; valid choices: {', '.join(names)}")
    path = agents_dir(folder) / f"{name}.toml"
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise CardError(f"{path}: not valid TOML ({err})") from err
    head = raw.get("agent")
    if not isinstance(head, dict):
        raise CardError(f"{path}: missing the [agent] table (keys: name, class, version, description)")
    unknown = set(raw) - {"agent", "params"}
    if unknown:
        raise CardError(f"{path}: unknown tables {sorted(unknown)}; valid tables: agent, params")
    for key in ("name", "class", "version"):
        if not isinstance(head.get(key), str) or not head[key]:
            raise CardError(f"{path}: [agent] needs a non-empty string '{key}'")
    if head["name"] != name:
        raise CardError(f"{path}: [agent] name is {head['name']!r} but the file is named {name!r}; they must match")
    if ":" not in head["class"]:
        raise CardError(f"{path}: class must be 'module:attribute', got {head['class']!r}")
    params = raw.get("params", {})
    if not isinstance(params, dict):
        raise CardError(f"{path}: [params] must be a table")
    return AgentCard(name=name, class_path=head["class"], version=head["version"],
                     description=str(head.get("description", "")), params=dict(params), path=str(path))


def build_agent(card: AgentCard | str, folder: str | os.PathLike[str] | None = None) -> Any:
    """A new agent from a card (or a card name); its ``version`` is the card's."""
    if isinstance(card, str):
        card = load_card(card, folder)
    module_name, _, attr = card.class_path.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as err:
        raise CardError(f"{card.path}: cannot import {card.class_path!r} ({err})") from err
    try:
        agent = cls(**card.params)
    except TypeError as err:
        raise CardError(f"{card.path}: [params] do not fit {card.class_path} ({err})") from err
    agent.name = card.name
    agent.version = card.version
    return agent
