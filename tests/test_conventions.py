"""PettingZoo conventions: registration (parallel and AEC), strict reset options."""

from __future__ import annotations

import re
import subprocess
import sys

import pettingzoo
import pytest
from pettingzoo.test import api_test

import envs


@pytest.mark.parametrize(
    ("env_id", "cls"),
    [("swarmgraph/flocking-v0", envs.FlockingEnv), ("swarmgraph/formation-v0", envs.FormationEnv)],
)
def test_aec_and_parallel_registration(env_id: str, cls: type) -> None:
    par = pettingzoo.make("parallel", env_id, n_robots=4, max_cycles=7)
    assert type(par) is cls and par.max_cycles == 7
    aec = pettingzoo.make("aec", env_id, n_robots=4, max_cycles=7)
    assert isinstance(aec, pettingzoo.AECEnv) and type(aec.unwrapped) is cls
    assert aec.unwrapped.max_cycles == 7
    api_test(aec, num_cycles=10)
    assert pettingzoo.make("aec", env_id).unwrapped.max_cycles == 150  # the spec default


def test_make_needs_import_envs_and_says_so_in_a_fresh_interpreter() -> None:
    code = (
        "import pettingzoo\n"
        "try:\n"
        "    pettingzoo.make('parallel', 'swarmgraph/flocking-v0')\n"
        "except Exception as err:\n"
        "    print(type(err).__name__, err)\n"
        "import envs\n"
        "print(type(pettingzoo.make('aec', 'swarmgraph/flocking-v0', n_robots=3)).__name__)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    assert "NamespaceNotFound Namespace 'swarmgraph' not found" in out  # docs/rl.md says why
    assert out.strip().endswith("OrderEnforcingWrapper")


@pytest.mark.parametrize(
    ("make", "options", "message"),
    [
        (lambda: envs.FlockingEnv(4), {"comm_radious": 1.5}, "'comm_radious' for FlockingEnv"),
        (lambda: envs.FlockingEnv(4), {"p": 0.5}, "'p' for FlockingEnv"),
        (lambda: envs.FormationEnv(4), {"spawn_size": 2.0}, "'spawn_size' for FormationEnv"),
        (lambda: envs.FormationEnv(4), [("p", 0.5)], "options must be a dict or None, got list"),
    ],
)
def test_unknown_reset_options_raise_naming_the_key(
    make: object, options: object, message: str
) -> None:
    env = make()  # type: ignore[operator]
    with pytest.raises(ValueError, match=re.escape(message)):
        env.reset(seed=0, options=options)
    known = ", ".join(env.reset_options)
    with pytest.raises(ValueError, match=re.escape(f"known options: {known}")):
        env.reset(seed=0, options={"nope": 1})
    wrapped = envs.TrajectoryWindow(make())  # type: ignore[operator]
    with pytest.raises(ValueError, match="unknown reset option 'nope'"):
        wrapped.reset(options={"nope": 1})


def test_every_known_option_is_accepted() -> None:
    flock = envs.FlockingEnv(4)
    flock.reset(
        seed=0,
        options={
            "desired_distance": 0.6,
            "spawn_size": 2.0,
            "comm_radius": 1.0,
            "link_drop_prob": 0.1,
            "outages": [(0, 1, 0, 3)],
            "options": 1,
        },
    )
    assert flock.config.comm_radius == 1.0 and flock.config.link_drop_prob == 0.1
    form = envs.FormationEnv(4)
    form.reset(seed=0, options={"p": 1.0, "link_drop_prob": 0.0, "outages": []})
    assert form.config.p == 1.0
