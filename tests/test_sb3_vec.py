"""training.rl: the SB3 VecEnv contract, seeding, truncation, identification from infos."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

import envs
from identifier import GraphIdentifier
from training.rl.identify import BatchIdentifier, IdentifyCallback, windows_from_infos
from training.rl.recipe import EnvFactory, make_sb3_vec_env
from training.rl.sb3_vec import SwarmSB3VecEnv

CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "flocking.pt"


def _venv(k: int = 2, n: int = 4, max_cycles: int = 5, window: int | None = None):
    return make_sb3_vec_env(EnvFactory("flocking", n, max_cycles, window), k)


def test_vecenv_contract_and_truncation_flags() -> None:
    venv = _venv()
    assert venv.num_envs == 8 and venv.observation_space.shape == (34,)
    venv.seed(11)
    obs = venv.reset()
    core = envs.SwarmVectorEnv(EnvFactory("flocking", 4, 5), 2)
    np.testing.assert_array_equal(obs, core.reset(seed=11)[0])  # seed(s): env j gets s + j
    for _ in range(5):
        obs, rew, dones, infos = venv.step(np.zeros((8, 2), np.float32))
        assert rew.dtype == np.float32 and dones.shape == (8,) and len(infos) == 8
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"].shape == (34,) for i in infos)
    assert len(venv.reset_infos) == 8


def test_attribute_access_maps_agents_to_envs_once() -> None:
    venv = _venv()
    venv.reset()
    assert venv.get_attr("n_robots") == [4] * 8
    assert venv.get_attr("render_mode", indices=[0, 5]) == [None, None]
    venv.set_attr("max_cycles", 9, indices=[5])
    assert venv.venv.get_attr("max_cycles") == [5, 9]
    calls = []
    for env in venv.venv.envs:
        env.unwrapped.probe = functools.partial(lambda e: calls.append(e) or len(calls), env)
    out = venv.env_method("probe", indices=[0, 1, 2, 6])
    assert len(calls) == 2 and out == [1, 1, 1, 2]  # env 0 called once for agents 0..2
    assert venv.env_is_wrapped(envs.TrajectoryWindow) == [False] * 8
    wrapped = _venv(window=2)
    assert wrapped.env_is_wrapped(envs.TrajectoryWindow, indices=[7]) == [True]
    with pytest.raises(IndexError, match="agent indices must be in"):
        venv.get_attr("n_robots", indices=[8])


def _ppo(seed: int) -> np.ndarray:
    venv = VecNormalize(_venv(k=2, n=4, max_cycles=10))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=seed, device="cpu")
    model.learn(128)
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()


def test_ppo_seed_reproduces_and_differs_across_seeds() -> None:
    a, b, c = _ppo(3), _ppo(3), _ppo(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_batched_identification_from_infos() -> None:
    venv = _venv(k=3, n=6, max_cycles=30, window=10)
    venv.reset()
    for _ in range(12):
        _, _, _, infos = venv.step(np.zeros((18, 2), np.float32))
    states, graphs = windows_from_infos(infos)
    assert states.shape == (3, 6, 10, 2) and graphs.shape == (3, 6, 6)
    direct, direct_graphs, ready = venv.windows()
    assert ready.all()
    np.testing.assert_array_equal(states, direct)
    np.testing.assert_array_equal(graphs, direct_graphs)
    ident = BatchIdentifier(GraphIdentifier.from_checkpoint(CHECKPOINT))
    adj = ident(states)
    assert adj.shape == (3, 6, 6) and np.allclose(adj, adj.transpose(0, 2, 1), atol=1e-5)
    single = BatchIdentifier(GraphIdentifier.from_checkpoint(CHECKPOINT))(states[1:2])
    np.testing.assert_allclose(adj[1:2], single, atol=1e-5)  # one batch == env by env
    with pytest.raises(ValueError, match=r"non-empty \(B, n, d, s\)"):
        ident(states[0])


def test_identify_callback_rides_along_ppo() -> None:
    venv = VecNormalize(_venv(k=2, n=6, max_cycles=40, window=10))
    ident = BatchIdentifier(GraphIdentifier.from_checkpoint(CHECKPOINT))
    callback = IdentifyCallback(ident, every=8)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=96, n_epochs=1, seed=0, device="cpu")
    model.learn(32 * 12, callback=callback)
    assert len(callback.f1) >= 2 and set(callback.batch_sizes) == {2}
    assert all(0.0 <= f <= 1.0 for f in callback.f1)
    assert ident.calls == len(callback.f1)
    with pytest.raises(ValueError, match="every must be an int >= 1"):
        IdentifyCallback(ident, every=0)


def test_adapter_refuses_other_vector_envs() -> None:
    with pytest.raises(TypeError, match=r"envs\.SwarmVectorEnv"):
        SwarmSB3VecEnv(object())  # type: ignore[arg-type]
