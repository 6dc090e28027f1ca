"""Run the ecosystem's own environment checkers on olive-bench IDs (or on IDs of your own).

Each function imports its library only when called, runs that library's checker, and returns what
the checker said; a failing check raises the checker's own exception. A missing optional dependency
raises ``ImportError`` naming the pip command that installs it.

| function | checker | extra |
|---|---|---|
| ``check_gymnasium(env_id)`` | ``gymnasium.utils.env_checker.check_env`` on the unwrapped env | (core) |
| ``check_sb3(env_id)`` | ``stable_baselines3.common.env_checker.check_env(warn=True)`` | ``pip install "olive-bench[sb3]"`` |
| ``check_torchrl(env_id)`` | ``torchrl.envs.utils.check_env_specs(torchrl.envs.GymEnv(env_id))`` | ``pip install "olive-bench[torchrl]"`` |
| ``check_pettingzoo(terrain, user)`` | ``pettingzoo.test.parallel_api_test`` and ``parallel_seed_test`` | ``pip install "olive-bench[marl]"`` |

Example::

    from olive_bench.envs.checks import check_sb3
    print(check_sb3("olive_bench/HipExo-Flat-P1-v0"))   # [] : SB3 had nothing to say
"""

from __future__ import annotations

import contextlib
import importlib
import io
import logging
import multiprocessing
import warnings
from collections.abc import Iterator
from typing import Any

import olive_bench  # noqa: F401  (registers the IDs, so GymEnv and gymnasium.make can find them)

_EXTRAS = {"stable_baselines3": "sb3", "torchrl": "torchrl", "tensordict": "torchrl", "pettingzoo": "marl"}


def _require(module: str) -> Any:
    """Import ``module`` or raise ImportError with the pip command of the extra that provides it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        extra = _EXTRAS.get(top)
        hint = f'pip install "olive-bench[{extra}]"' if extra else f"pip install {top}"
        raise ImportError(f"{module} is not installed; install it with: {hint}") from exc


def _version(module: str) -> str:
    return str(getattr(importlib.import_module(module.split(".")[0]), "__version__", "unknown"))


@contextlib.contextmanager
def _recorded_warnings() -> Iterator[list[str]]:
    """Collect every warning raised inside the block as 'Category: message' strings."""
    messages: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield messages
    messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)


class _ListHandler(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def check_gymnasium(env_id: str, *, skip_render_check: bool = True) -> dict[str, Any]:
    """Gymnasium's ``check_env`` on ``gymnasium.make(env_id).unwrapped``.

    Returns ``{"checker", "version", "env_id", "warnings", "output"}``; raises what the checker raises.
    The render check is skipped by default (it needs an OpenGL context).
    """
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    out = io.StringIO()
    try:
        with _recorded_warnings() as messages, contextlib.redirect_stdout(out):
            check_env(env.unwrapped, skip_render_check=skip_render_check)
    finally:
        env.close()
    return {"checker": "gymnasium.utils.env_checker.check_env", "version": gym.__version__, "env_id": env_id,
            "warnings": messages, "output": out.getvalue().strip()}


def check_sb3(env_id: str) -> list[str]:
    """Stable-Baselines3's ``check_env(env, warn=True)`` on ``gymnasium.make(env_id)``.

    Returns the warnings it emitted ('Category: message' strings; an empty list when it had no
    remark); raises what the checker raises.
    """
    _require("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    try:
        with _recorded_warnings() as messages:
            check_env(env, warn=True)
    finally:
        env.close()
    return messages


def check_torchrl(env_id: str, *, seed: int | None = 0) -> dict[str, Any]:
    """torchrl's ``check_env_specs`` on ``torchrl.envs.GymEnv(env_id)`` (a short random rollout).

    Returns ``{"checker", "version", "env_id", "warnings", "output"}`` where ``output`` holds the
    lines torchrl logged (``"check_env_specs succeeded!"``); raises ``AssertionError`` on a spec mismatch.
    Importing torchrl sets the process's multiprocessing start method to "spawn"; when this call is
    what imports it, the previous start method is put back.
    """
    _require("tensordict")
    start_method = multiprocessing.get_start_method(allow_none=True)
    envs = _require("torchrl.envs")
    if multiprocessing.get_start_method(allow_none=True) != start_method:
        # importing torchrl switches the whole process to "spawn": keep the caller's choice
        multiprocessing.set_start_method(start_method, force=True)
    from torchrl.envs.utils import check_env_specs

    handler = _ListHandler()
    logger = logging.getLogger("torchrl")
    logger.addHandler(handler)
    try:
        with _recorded_warnings() as messages:
            env = envs.GymEnv(env_id)
            try:
                check_env_specs(env, seed=seed)
            finally:
                env.close()
    finally:
        logger.removeHandler(handler)
    return {"checker": "torchrl.envs.utils.check_env_specs", "version": _version("torchrl"), "env_id": env_id,
            "warnings": messages, "output": "\n".join(handler.lines)}


def check_pettingzoo(terrain: str = "flat", user: str | None = "P1", *, with_human: bool = True,
                     num_cycles: int = 200) -> dict[str, Any]:
    """PettingZoo's ``parallel_api_test`` and ``parallel_seed_test`` on ``parallel_env(terrain, user)``.

    ``num_cycles`` steps per check (the API test also sets ``max_cycles`` to it, so it sees the
    episode end). Returns ``{"checker", "version", "env", "warnings", "output"}``; raises on failure.
    """
    _require("pettingzoo")
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from olive_bench.envs.multi import parallel_env

    env = parallel_env(terrain, user, with_human=with_human)
    out = io.StringIO()
    try:
        with _recorded_warnings() as messages, contextlib.redirect_stdout(out):
            parallel_api_test(env, num_cycles=num_cycles)
            parallel_seed_test(lambda: parallel_env(terrain, user, with_human=with_human),
                               num_cycles=num_cycles)
    finally:
        env.close()
    return {"checker": "pettingzoo.test.parallel_api_test + parallel_seed_test",
            "version": _version("pettingzoo"),
            "env": f"parallel_env({terrain!r}, {user!r}, with_human={with_human})", "warnings": messages,
            "output": out.getvalue().strip()}


__all__ = ["check_gymnasium", "check_pettingzoo", "check_sb3", "check_torchrl"]
