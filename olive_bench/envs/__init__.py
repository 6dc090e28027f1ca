"""Gymnasium (and later PettingZoo) front-ends over ``olive_bench.sim``."""

from olive_bench.envs.hip_exo import OBSERVATION_NAMES, OBSERVATION_SLICES, HipExoEnv
from olive_bench.envs.registration import env_id, register_all, suite, suites

__all__ = ["HipExoEnv", "OBSERVATION_NAMES", "OBSERVATION_SLICES", "env_id", "register_all", "suite", "suites"]
