"""Per-side agents on the PettingZoo environment, scored by the same session loop and metrics."""

from __future__ import annotations

import numpy as np
import pytest

from olive_bench.agents.cards import build_agent
from olive_bench.harness import protocol as proto
from olive_bench.harness.bilateral import HalfAgent, SidePair, halves, run_bilateral
from olive_bench.harness.runner import run

TIMING = ("latency_ms",)


def _spec(agent: str, steps: int = 16) -> proto.RunSpec:
    base = proto.get_protocol("terrain")
    tasks = tuple(t for t in base.tasks if t.user == "P1" and t.terrain == "flat")
    p = base.replace(name="bilateral-test", tasks=tasks, session_walking_steps=steps)
    return next(s for s in proto.expand(p, [agent]) if s.agent == agent)


def _same(a: dict, b: dict) -> None:
    assert {k: v for k, v in a.items() if k not in TIMING} == {k: v for k, v in b.items() if k not in TIMING}


def test_two_static_halves_walk_exactly_like_the_single_agent_static() -> None:
    spec = _spec("static")
    single = run(spec)["sessions"][0]
    pair = run_bilateral(spec.env_id, halves("static"), [spec.env_seed(0)], [spec.agent_seed(0)],
                         spec.session_walking_steps)[0]
    assert single["exo_torque_rms_nm"] > 1.0, "Static must actually assist in this test"
    _same(single, pair)


def test_halves_of_different_agents_differ_from_both() -> None:
    spec = _spec("static")
    mixed = SidePair(HalfAgent(build_agent("static"), "exo_left"), HalfAgent(build_agent("unassisted"), "exo_right"))
    record = run_bilateral(spec.env_id, mixed, [spec.env_seed(0)], [spec.agent_seed(0)], spec.session_walking_steps)[0]
    both = run_bilateral(spec.env_id, halves("static"), [spec.env_seed(0)], [spec.agent_seed(0)],
                         spec.session_walking_steps)[0]
    assert 0.0 < record["exo_torque_rms_nm"] < both["exo_torque_rms_nm"]
    # one side assisted: RMS over both sides is about 1/sqrt(2) of the two-sided value
    assert record["exo_torque_rms_nm"] == pytest.approx(both["exo_torque_rms_nm"] / np.sqrt(2), rel=0.15)


def test_a_half_rebuilds_only_what_its_side_senses() -> None:
    from olive_bench.envs.multi import AGENT_OBSERVATION_INDICES

    half = HalfAgent(build_agent("static"), "exo_right")
    side_obs = np.arange(19, dtype=np.float32) + 1.0
    full = half.full_observation(side_obs)
    assert np.array_equal(full[AGENT_OBSERVATION_INDICES["exo_right"]], side_obs)
    unseen = np.setdiff1d(np.arange(30), AGENT_OBSERVATION_INDICES["exo_right"])
    assert np.all(full[unseen] == 0.0)
    assert set(unseen) == set(range(6)) | set(range(16, 20)) | {24}
    with pytest.raises(ValueError, match="side must be one of exo_left, exo_right"):
        HalfAgent(build_agent("static"), "left")


def test_a_pair_is_scored_like_a_single_agent_against_the_unassisted_session() -> None:
    from olive_bench.leaderboard.references import load_references, score_session

    spec = _spec("static")
    reference = run(_spec("unassisted"))["sessions"][0]
    pair = run_bilateral(spec.env_id, halves("static"), [spec.env_seed(0)], [spec.agent_seed(0)],
                         spec.session_walking_steps)[0]
    single = run(spec)["sessions"][0]
    refs = load_references()
    scored_pair = score_session(pair, reference, spec.session_walking_steps, refs)
    scored_single = score_session(single, reference, spec.session_walking_steps, refs)
    assert scored_pair["effort_reduction_pct"] == scored_single["effort_reduction_pct"]
    assert scored_pair["scores"] == scored_single["scores"]
    assert all(0.0 <= v <= 1.0 for v in scored_pair["scores"].values())
