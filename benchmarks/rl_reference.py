"""Reference per-robot returns: zero action, uniform random actions, the scripted controller.

For each task and team size, ``--episodes`` episodes (seeds 10 000 + i, the held-out seeds of
``benchmarks/rl_ppo.py``) of ``max_cycles = 150`` steps per policy. A per-robot return is the
sum of a robot's rewards over the episode, averaged over the team; the table gives its mean and
standard deviation over episodes. These are the yardsticks an RL policy is compared with.

Run: ``.venv/bin/python benchmarks/rl_reference.py`` (writes benchmarks/results/rl_reference.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from training.rl.recipe import EnvFactory, reference_returns

RESULTS = Path(__file__).parent / "results" / "rl_reference.md"


def main() -> None:
    """Parse the command line, measure, print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[10, 20, 50])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    seeds = [10_000 + i for i in range(args.episodes)]
    lines = [
        "# Reference per-robot returns (150-step episodes, mean ± std over episodes)",
        "",
        f"`python benchmarks/rl_reference.py` · {args.episodes} episodes per cell, "
        f"seeds {seeds[0]}–{seeds[-1]}",
        "",
        "| task | n | zero action | uniform random | scripted controller |",
        "|---|---|---|---|---|",
    ]
    for task in ("flocking", "formation"):
        for n in args.robots:
            refs = reference_returns(EnvFactory(task, n), seeds)  # type: ignore[arg-type]
            cells = [f"{v.mean():.2f} ± {v.std():.2f}" for v in refs.values()]
            lines.append(f"| {task} | {n} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
