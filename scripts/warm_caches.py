"""Compile every numba kernel of ``envs`` into its on-disk cache (run by ``make install``).

The env kernels are ``@njit(cache=True)``: numba writes the machine code next to the sources
(``envs/__pycache__/*.nbi|*.nbc``, inside the checkout, so a fresh clone fills its own cache) and
later processes load it in milliseconds instead of compiling for 17-26 s at their first env step.
This script drives every code path that reaches a kernel (flocking all-pairs and cell list, with
and without link faults, formation, array and dict actions), then runs the same paths again in
a fresh process and fails if anything was compiled there (a kernel the warm-up missed).

The old cache is deleted first: numba checks a cached kernel against its own source file only,
so a kernel that calls one from another module (``flocking_step`` calls the x sweep of
``envs/kernels_sweep.py``) would otherwise keep the callee's old machine code after that file
changed.

Run: ``.venv/bin/python scripts/warm_caches.py``
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def drive() -> None:
    """A few steps of every env configuration that calls a compiled kernel."""
    import envs
    from envs.neighbors import radius_pairs

    radius_pairs(np.array([[0.0, 0.0], [0.5, 0.0]]), 1.0, grid=True)  # spawns of n > 300
    drops = {"link_drop_prob": 0.2}
    cases = [
        (envs.FlockingEnv, envs.FlockingPolicy(), {}, {}),
        (envs.FlockingEnv, envs.FlockingPolicy(), drops, {}),
        (envs.FlockingEnv, envs.FlockingPolicy(), {}, {"outages": [(0, 1, 0, 3)]}),
        (envs.FlockingEnv, envs.FlockingPolicy(), {"spatial_index_threshold": 0}, {}),
        (envs.FlockingEnv, envs.FlockingPolicy(), {"spatial_index_threshold": 0, **drops}, {}),
        (envs.FormationEnv, envs.FormationPolicy(), {}, {}),
        (envs.FormationEnv, envs.FormationPolicy(), drops, {}),
    ]
    for n in (4, 30):  # sparse and dense graphs take different K-nearest searches
        for cls, policy, kw, options in cases:
            env = cls(n_robots=n, max_cycles=4, **kw)
            win = envs.TrajectoryWindow(env, length=2)
            win.reset(seed=0, options=options)
            while win.agents:
                act = policy(env)
                win.step(act if env.num_agents % 2 else {a: np.asarray(v) for a, v in act.items()})
                if win.ready:
                    win.window()
            env.reset(seed=1)
            arr = np.stack([policy(env)[a] for a in env.agents])
            env.step(env.actions_from_array(arr))


def count_compiles() -> int:
    """Run :func:`drive` and return how many numba compilations it triggered."""
    from numba.core import event

    with event.install_recorder("numba:compile") as rec:
        drive()
    return sum(1 for _, ev in rec.buffer if ev.is_start)


def main() -> None:
    if sys.argv[1:] == ["--check"]:
        print(count_compiles())
        return
    cache = Path(__file__).resolve().parents[1] / "envs" / "__pycache__"
    for stale in (*cache.glob("*.nbi"), *cache.glob("*.nbc")):
        stale.unlink()
    t0 = time.perf_counter()
    compiled = count_compiles()
    print(f"numba: {compiled} compilations in {time.perf_counter() - t0:.1f} s (cache filled)")
    out = subprocess.run([sys.executable, __file__, "--check"], capture_output=True, text=True)
    again = int(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else -1
    if again != 0:
        sys.exit(f"numba cache not reused by a fresh process ({again} compilations): {out.stderr}")
    print("numba: a fresh process compiles nothing")


if __name__ == "__main__":
    main()
