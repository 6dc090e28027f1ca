"""Going down the 8 deg slope the feet land and stay down: no bounce after the landing."""

import gymnasium as gym
import numpy as np
import pytest

import olive_bench.envs  # noqa: F401  (registers the IDs)
from olive_bench.sim.gait_events import CONTACT_THRESHOLD_N, FootLoads

AIRBORNE_STEPS, HOLD_STEPS = 10, 10
"""As ``benchmarks/torque_spikes.py`` counts them: a landing follows 0.1 s in the air, and it lifted off
again if the foot's load falls below the contact threshold within 0.1 s."""


def landings_by_terrain(user: str, seconds: float) -> dict[str, tuple[int, int]]:
    """Zero torque from a reset (seed 0): per terrain label at the landing, (landings, lifted off again),
    both feet, from 2 s on."""
    env = gym.make(f"olive_bench/HipExo-Slope-{user}-v0", max_episode_steps=10**9)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    loads = FootLoads(sim.model, sim.h.foot_bodies.tolist())
    loaded, labels = [], []
    for _ in range(int(seconds * 100)):
        _, _, terminated, _, info = env.step(np.zeros(2, np.float32))
        assert not terminated
        loaded.append([f > CONTACT_THRESHOLD_N for f in loads(sim.data)])
        labels.append(info["terrain"])
    env.close()
    on = np.array(loaded)
    out: dict[str, list[int]] = {}
    for side in (0, 1):
        col = on[:, side]
        for k in range(200, len(col) - HOLD_STEPS):
            if col[k] and not col[k - AIRBORNE_STEPS:k].any():
                n = out.setdefault(labels[k], [0, 0])
                n[0] += 1
                n[1] += not col[k:k + HOLD_STEPS].all()
    return {label: (n[0], n[1]) for label, n in out.items()}


@pytest.mark.parametrize("user", ["P1", "P4"])
def test_slope_descent_landings_do_not_lift_off_again(user):
    """Until 34e6d5f the planner waited for a descending foot's load before re-anchoring its footfall
    (the foot touches down 4-8 % of a cycle after its planned strike), and 36 of P1's 40 descent
    landings in 70 s (P4: 40 of 40) lifted off again within 0.1 s; re-anchored at the planned strike, 0-1."""
    landings, relifted = landings_by_terrain(user, 40.0)["slope_down"]
    assert landings >= 15  # about 20 descent steps in the first 40 s
    assert relifted <= 0.15 * landings
