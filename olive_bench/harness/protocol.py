"""Evaluation protocols and the run specifications they expand into.

A protocol names the tasks (environment IDs), how many sessions each simulated user walks, how long
a session is (in walking steps, as the paper counts), how many seeds, and whether an online agent
keeps what it learned from one session of a user to the next. :func:`expand` turns a protocol and
a list of agents into frozen, hashable, JSON-serialisable :class:`RunSpec` objects, one per agent x
task x seed; the sessions of one user run in order inside one spec, so that learning can carry over.

Seeds are derived deterministically from the protocol's base seed, the task and the seed index
(:func:`derive_seed`) and recorded in every result; they do not depend on the agent, so every
agent meets the same session noise as the ``unassisted`` reference it is compared with.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

from olive_bench.envs.registration import env_id, users_in_split
from olive_bench.specs import terrain_names

REFERENCE_AGENT = "unassisted"
"""The zero-torque agent every protocol runs beside the others (effort reduction is against it)."""
DEFAULT_BASE_SEED = 20261212
"""Base seed of every shipped protocol."""
SECONDS_PER_WALKING_STEP_CAP = 2.0
"""Session time limit per walking step asked for (s): a walker this slow is stuck, not walking."""
CONTROL_STEPS_PER_SECOND = 100


@dataclasses.dataclass(frozen=True)
class Task:
    """One environment of a protocol."""

    env_id: str
    user: str
    terrain: str


@dataclasses.dataclass(frozen=True)
class Protocol:
    """A named evaluation protocol."""

    name: str
    description: str
    tasks: tuple[Task, ...]
    sessions: int
    """Sessions per task (user); a session starts with a fresh environment reset."""
    session_walking_steps: int
    """Walking steps (heel strikes of either foot) per session."""
    seeds: int
    """Independent repetitions of every task."""
    carry_over: bool = True
    """An online agent keeps what it learned across the sessions of one user."""
    base_seed: int = DEFAULT_BASE_SEED

    def replace(self, **changes: Any) -> Protocol:
        """A copy with some fields changed (validated)."""
        return _validated(dataclasses.replace(self, **changes))

    @property
    def env_ids(self) -> tuple[str, ...]:
        return tuple(t.env_id for t in self.tasks)

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["tasks"] = [dataclasses.asdict(t) for t in self.tasks]
        return d


def _course_tasks(users: tuple[str, ...]) -> tuple[Task, ...]:
    return tuple(Task(env_id("course", u), u, "course") for u in users)


def _validated(p: Protocol) -> Protocol:
    for field in ("sessions", "session_walking_steps", "seeds"):
        value = getattr(p, field)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"protocol {p.name!r}: {field} must be an integer >= 1; got {value!r}")
    if not p.tasks:
        raise ValueError(f"protocol {p.name!r} has no tasks")
    return p


def protocols() -> dict[str, Protocol]:
    """Every shipped protocol by name."""
    train, heldout = users_in_split("train"), users_in_split("heldout")
    single = tuple(t for t in terrain_names() if t != "course")
    return {
        "paper": Protocol(
            "paper", "The paper's setup: P1-P6, three sessions each of about 5,000 walking steps on the mixed "
            "course (flat, stairs, slope, cobblestones); learning carries over between a user's sessions.",
            _course_tasks(train), sessions=3, session_walking_steps=5000, seeds=1),
        "heldout": Protocol(
            "heldout", "As paper, on the held-out users that no agent may train on.",
            _course_tasks(heldout), sessions=3, session_walking_steps=5000, seeds=1),
        "terrain": Protocol(
            "terrain", "Each terrain alone (flat, slope, stairs, cobblestones) for P1-P6, one session of 1,000 "
            "walking steps.",
            tuple(Task(env_id(t, u), u, t) for u in train for t in single), sessions=1,
            session_walking_steps=1000, seeds=1),
        "quick": Protocol(
            "quick", "A small paper protocol for smoke runs and CI: P1 and P4 (one female, one male build), two "
            "sessions of 300 walking steps on the mixed course.",
            _course_tasks(("P1", "P4")), sessions=2, session_walking_steps=300, seeds=1),
    }


def get_protocol(name: str) -> Protocol:
    """A shipped protocol by name; unknown names raise ``ValueError`` listing the valid ones."""
    all_protocols = protocols()
    if name not in all_protocols:
        raise ValueError(f"unknown protocol {name!r}; valid choices: {', '.join(all_protocols)}")
    return all_protocols[name]


def derive_seed(base_seed: int, *parts: object) -> int:
    """A 63-bit seed from a base seed and any labels (stable across processes and Python versions)."""
    text = json.dumps([int(base_seed), *[str(p) for p in parts]])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") >> 1


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One agent on one task and seed, all sessions of it: the unit a runner executes and stores."""

    protocol: str
    agent: str
    """Agent card name."""
    agent_config_hash: str
    """``AgentCard.config_hash`` of the card at expansion time (a changed card is a different run)."""
    env_id: str
    user: str
    terrain: str
    seed_index: int
    sessions: int
    session_walking_steps: int
    carry_over: bool
    base_seed: int

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def spec_hash(self) -> str:
        """SHA-256 (first 16 hex digits) of the canonical JSON of the spec."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def env_seed(self, session: int) -> int:
        """Seed of the environment reset of a session (the same for every agent)."""
        return derive_seed(self.base_seed, self.protocol, self.env_id, self.seed_index, session, "env")

    def agent_seed(self, session: int) -> int:
        """Seed handed to the agent's reset for a session."""
        return derive_seed(self.base_seed, self.protocol, self.env_id, self.seed_index, session, "agent")

    @property
    def max_control_steps(self) -> int:
        """Time limit of one session in control steps."""
        return int(self.session_walking_steps * SECONDS_PER_WALKING_STEP_CAP * CONTROL_STEPS_PER_SECOND)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunSpec:
        names = {f.name for f in dataclasses.fields(cls)}
        missing, unknown = names - set(d), set(d) - names
        if missing or unknown:
            raise ValueError(f"run spec fields do not match: missing {sorted(missing)}, unknown {sorted(unknown)}")
        return cls(**d)


def expand(protocol: Protocol, agents: list[str] | tuple[str, ...], agents_folder: str | None = None) -> list[RunSpec]:
    """Run specifications for every agent x task x seed; the reference agent is always included.

    Raises:
        ValueError: an agent name is unknown (the message lists the cards there are).
    """
    from olive_bench.agents.cards import load_card

    names = list(dict.fromkeys([REFERENCE_AGENT, *agents]))
    cards = {name: load_card(name, agents_folder) for name in names}
    return [
        RunSpec(protocol=protocol.name, agent=name, agent_config_hash=cards[name].config_hash, env_id=task.env_id,
                user=task.user, terrain=task.terrain, seed_index=seed, sessions=protocol.sessions,
                session_walking_steps=protocol.session_walking_steps, carry_over=protocol.carry_over,
                base_seed=protocol.base_seed)
        for name in names for task in protocol.tasks for seed in range(protocol.seeds)
    ]
