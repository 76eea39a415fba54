"""What the motion-aware identifier costs per window, and where: its fixed statistics against
the first-wave model measured in the same run.

    .venv/bin/python benchmarks/motion_cost.py [--sizes 10 50 100] [--frames 100 1000]
        [--kinds random-walk flocking] [--repeats 3] [--device auto|cpu|cuda] [--out PATH]

For every kind of window, team size n and window length d (random-walk positions, or a
FlockingEnv episode under its scripted policy — a drifting flock, whose positions' Gram matrix
is nearly rank one, the attractive fit's hardest case; one window per call, no gradient, one
torch thread, process CPU time on CPU): the per-robot acceleration regression,
the reciprocal and the attractive regressions (the motion encoder's fixed statistics, each
acceleration and first order), the whole motion model (`checkpoints/motion.pt`, solver
included) and the first-wave flocking model (`checkpoints/flocking.pt`) — the baseline every
other column is a ratio of. Writes a markdown table (default ``benchmarks/results/motion_cost.md``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from solver import best

import envs
from identifier import GraphIdentifier
from identifier.motion import acceleration_regression, velocity_regression
from identifier.motion_attractive import attractive_regression
from identifier.motion_reciprocal import reciprocal_regression

ROOT = Path(__file__).resolve().parents[1]


def _best_ms(fn: Callable[[], object], repeats: int, device: torch.device) -> float:
    """Fastest of ``repeats`` calls in milliseconds (``benchmarks/solver.py``'s clock), after
    one warm-up call."""
    fn()
    return 1e3 * best(fn, repeats, device)


def _window(kind: str, n: int, d: int, gen: torch.Generator) -> torch.Tensor:
    """(1, n, d, 2) float64 positions of one window of ``kind``."""
    if kind == "random-walk":
        return torch.randn(1, n, d, 2, generator=gen, dtype=torch.float64).cumsum(2)
    env, policy = envs.FlockingEnv(n, max_cycles=d), envs.FlockingPolicy()
    env.reset(seed=int(torch.randint(2**31, (1,), generator=gen)))
    frames = [env.joint_state()[:, :2]]
    for _ in range(d - 1):
        env.step(policy(env))
        frames.append(env.joint_state()[:, :2])
    return torch.from_numpy(np.stack(frames, axis=1)).double()[None]


def _blocks(
    x: torch.Tensor, first: GraphIdentifier, motion: GraphIdentifier
) -> dict[str, Callable[[], object]]:
    """The timed calls on window ``x`` (1, n, d, 2)."""
    return {
        "first-wave model (baseline)": lambda: first(x),
        "per-robot regressions": lambda: (acceleration_regression(x), velocity_regression(x)),
        "reciprocal regressions": lambda: (
            reciprocal_regression(x),
            reciprocal_regression(x, first_order=True),
        ),
        "attractive regressions": lambda: (
            attractive_regression(x),
            attractive_regression(x, first_order=True),
        ),
        "motion model": lambda: motion(x),
    }


def main() -> None:
    """Time every block for every (n, d), print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 100])
    parser.add_argument("--frames", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--kinds", nargs="+", default=["random-walk", "flocking"],
                        choices=("random-walk", "flocking"))  # fmt: skip
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/motion_cost.md"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    cuda = args.device == "cuda" or (args.device == "auto" and torch.cuda.is_available())
    name = "cuda" if cuda else "cpu"
    device = torch.device(name)
    motion = GraphIdentifier.from_checkpoint(ROOT / "checkpoints/motion.pt").eval().to(device)
    first = GraphIdentifier.from_checkpoint(ROOT / "checkpoints/flocking.pt").eval().to(device)
    gen = torch.Generator().manual_seed(0)
    rows = []
    for kind in args.kinds:
        for n in args.sizes:
            for d in args.frames:
                x = _window(kind, n, d, gen).to(device)
                with torch.no_grad():
                    ms = {
                        k: _best_ms(f, args.repeats, device)
                        for k, f in _blocks(x, first, motion).items()
                    }
                rows.append((kind, n, d, ms))
                print(kind, n, d, {k: round(v, 2) for k, v in ms.items()}, flush=True)
    base = "first-wave model (baseline)"
    names = list(rows[0][3])
    lines = [
        "# Motion identifier: cost per window (benchmarks/motion_cost.py)",
        "",
        f"`.venv/bin/python benchmarks/motion_cost.py` on {name}: one window per call, best of "
        f"{args.repeats}, {'process CPU' if name == 'cpu' else 'synchronised wall'} time, "
        "one torch thread; ms, and in brackets the ratio to the first-wave flocking model on "
        "the same window in the same run.",
        "",
        "| window | n | d | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for kind, n, d, ms in rows:
        cells = [
            f"{ms[k]:.1f}" + ("" if k == base else f" ({ms[k] / ms[base]:.1f}×)") for k in names
        ]
        lines.append(f"| {kind} | {n} | {d} | " + " | ".join(cells) + " |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
