"""Shared checks for the swarm env tests (PettingZoo suites, seeded rollouts).

Imported by tests/test_flocking_env.py, tests/test_formation_env.py and
tests/test_trajectory_window.py (pytest puts tests/ on sys.path).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numpy as np
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test, state_test
from pettingzoo.utils import parallel_to_aec

EnvFn = Callable[..., Any]


def run_pettingzoo_suite(env_fn: EnvFn) -> None:
    """parallel_api_test, AEC api_test, max_cycles_test, render_test and state_test."""
    parallel_api_test(env_fn(), num_cycles=40)
    api_test(parallel_to_aec(env_fn()), num_cycles=40)
    namespace = types.SimpleNamespace(
        parallel_env=lambda max_cycles: env_fn(max_cycles=max_cycles),
        env=lambda max_cycles: parallel_to_aec(env_fn(max_cycles=max_cycles)),
    )
    max_cycles_test(namespace)
    render_test(lambda render_mode=None: parallel_to_aec(env_fn(render_mode=render_mode)))
    state_test(parallel_to_aec(env_fn()), env_fn())


def seeded_rollout(env: Any, seed: int, n_steps: int) -> list[tuple[Any, ...]]:
    """Roll ``env`` with actions sampled from seeded action spaces; record obs, rewards, graph."""
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    record: list[tuple[Any, ...]] = [(_stack(obs), None, base.adjacency())]
    for _ in range(n_steps):
        if not env.agents:
            env.reset()
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, _, _, _ = env.step(actions)
        record.append((_stack(obs), np.array(list(rewards.values())), base.adjacency()))
    return record


def _stack(obs: dict[str, np.ndarray]) -> np.ndarray:
    return np.stack(list(obs.values()))


def rollouts_equal(a: list[tuple[Any, ...]], b: list[tuple[Any, ...]]) -> bool:
    """Bit-exact equality of two :func:`seeded_rollout` records."""
    for step_a, step_b in zip(a, b, strict=True):
        for x, y in zip(step_a, step_b, strict=True):
            if (x is None) != (y is None):
                return False
            if x is not None and not np.array_equal(x, y):
                return False
    return True
