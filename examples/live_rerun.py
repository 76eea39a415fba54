"""Train the identifier online and watch it in the Rerun viewer as it learns.

    python examples/live_rerun.py                     # web viewer on localhost (URL printed)
    python examples/live_rerun.py --rerun save:x.rrd  # or record to a file
    python examples/live_rerun.py --env formation --steps 600

Everything here is `swarmgraph train` with a smaller default budget; see
``swarmgraph train --help`` for every option.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence

import torch

from training.online import OnlineConfig, summary, train_online


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line and run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=["flocking", "formation"], default="flocking")
    parser.add_argument("--steps", type=int, default=400, help="optimiser updates")
    parser.add_argument("--rerun", default="serve", help="save[:PATH] | serve | connect:URL")
    parser.add_argument("--run-root", default="runs")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    cfg = dataclasses.replace(
        OnlineConfig(),
        env=args.env,
        steps=args.steps,
        rerun=args.rerun,
        run_root=args.run_root,
        seed=args.seed,
        name=f"live-{args.env}-seed{args.seed}",
        eval_every=max(args.steps // 4, 1),
    )
    print(summary(train_online(cfg)))


if __name__ == "__main__":
    main()
