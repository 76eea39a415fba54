"""Fast paths chosen by data: packed action dicts and the geometry's packed edge arrays."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import envs
from envs.actions import PackedActions, packed_accel


def _rollout(env: envs.FlockingEnv, actions_of: object, steps: int = 12) -> list[np.ndarray]:
    obs, _ = env.reset(seed=4)
    out = [np.stack(list(obs.values()))]
    policy = envs.FlockingPolicy()
    for _ in range(steps):
        actions = actions_of(policy(env))  # type: ignore[operator]
        obs, rew, _, _, _ = env.step(actions)
        out += [np.stack(list(obs.values())), np.array(list(rew.values())), env.joint_state()]
    return out


@pytest.mark.parametrize("normalize", [False, True])
def test_packed_and_plain_dicts_step_to_the_same_bits(normalize: bool) -> None:
    packed = _rollout(envs.FlockingEnv(9, normalize=normalize), lambda a: a)
    plain = _rollout(envs.FlockingEnv(9, normalize=normalize), lambda a: dict(a))
    assert all(np.array_equal(a, b) for a, b in zip(packed, plain, strict=True))


def test_the_policy_packs_its_actions_and_reads_the_packed_geometry() -> None:
    env = envs.FlockingEnv(6, max_cycles=5)
    env.reset(seed=1)
    env.step(env.actions_from_array(np.zeros((6, 2))))
    assert env.geometry.packed is not None  # the fused fault-free step packed its edges
    actions = envs.FlockingPolicy()(env)
    assert isinstance(actions, PackedActions)
    assert packed_accel(actions, env.possible_agents) is actions.array
    env.schedule_outage(0, 1, 0, 5)  # the geometry is rebuilt from the nominal edges
    assert env.geometry.packed is None
    assert isinstance(envs.FlockingPolicy()(env), PackedActions)


def test_a_packed_dict_tracks_its_array_until_an_entry_is_replaced() -> None:
    arr = np.arange(6, dtype=np.float32).reshape(3, 2)
    agents = ["a", "b", "c"]
    actions = PackedActions(agents, arr)
    actions["b"][0] = 9.0  # an in-place edit of a row is an edit of the array
    assert arr[1, 0] == 9.0 and actions.packed(agents, "accel") is arr
    assert actions.packed(agents, "fraction") is None  # other units
    assert actions.packed(["a", "c", "b"], "accel") is None  # other order
    for edit in (
        lambda d: d.__setitem__("a", np.zeros(2, np.float32)),
        lambda d: d.update(c=np.zeros(2, np.float32)),
        lambda d: d.pop("a"),
        lambda d: d.popitem(),
        lambda d: d.setdefault("z", np.zeros(2, np.float32)),
        lambda d: d.__delitem__("b"),
        lambda d: d.clear(),
    ):
        edited = PackedActions(agents, arr.copy())
        edit(edited)
        assert edited.array is None and edited.packed(agents, "accel") is None
    assert type(copy.copy(actions)) is dict and type(copy.deepcopy(actions)) is dict
    assert type(pickle.loads(pickle.dumps(actions))) is dict
    assert PackedActions(agents[:2], arr).array is None  # fewer agents than rows: not packed


def test_a_packed_dict_needs_a_float32_array() -> None:
    with pytest.raises(ValueError, match=r"array must be a C-contiguous \(n, 2\) float32 array"):
        PackedActions(["a"], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="units must be 'accel' or 'fraction', got 'm/s'"):
        PackedActions(["a"], np.zeros((1, 2), np.float32), "m/s")  # type: ignore[arg-type]
