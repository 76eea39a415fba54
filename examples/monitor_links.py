"""Watch a formation for failed communication links, window by window.

A FormationEnv runs its consensus controller (`training.monitor.MonitoredEpisode`, windows made
by `training.windows`); one link goes down mid-run. A LinkMonitor identifies each window's link
couplings by least squares on the nominal graph and prints every alarm raised or cleared
(optionally streamed to Rerun).

    .venv/bin/python examples/monitor_links.py --robots 8 --window 250 --rrd /tmp/monitor.rrd
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from training.monitor import MonitorConfig, MonitoredEpisode


def main() -> None:
    """Run the example."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--window", type=int, default=250, help="window length, env steps")
    ap.add_argument("--windows", type=int, default=10)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--rrd", default=None, help="save a Rerun recording here")
    args = ap.parse_args()
    d = args.window
    cfg = MonitorConfig(
        n_robots=args.robots, p=0.5, formation_radius=4.0, stiffness=5.0, damping_gain=1.0,
        window=d, windows=args.windows, burn_in=0, seed=args.seed, outage_fraction=0.0,
    )  # fmt: skip  # outage_fraction 0: no random outages, the example schedules its own
    episode = MonitoredEpisode(cfg, outages=[])
    monitor = episode.make_monitor()  # least squares on the nominal links
    i, j = (int(v) for v in monitor.links[0])
    episode.schedule(i, j, 4 * d, 8 * d)  # down for windows 5-8
    print(f"{len(monitor.links)} nominal links; link ({i}, {j}) down for steps {4 * d}-{8 * d}")
    logger = None
    if args.rrd:
        from training.viewer import RerunLogger

        logger = RerunLogger.from_spec(
            f"save:{args.rrd}", run_dir=Path("."), recording_id="monitor"
        )
    a, b = monitor.links.T
    for t, states, true_adj, pos in episode:
        alarms = monitor.update(states)
        if logger is not None:
            pred = np.zeros_like(episode.nominal)
            pred[a, b] = pred[b, a] = alarms.weights  # identified couplings, 1/s²
            logger.log_step(step=t, sim_time=t * episode.env.dt, positions=pos,
                            true_adj=true_adj, pred_adj=pred)  # fmt: skip
            logger.log_alarms(alarms.window, pos, monitor.links, monitor.active)
        state = "calibrating" if alarms.calibrating else f"active {list(alarms.active)}"
        print(f"window {alarms.window:2d} (step {t}): raised {list(alarms.raised)} "
              f"cleared {list(alarms.cleared)} {state}")  # fmt: skip
    if logger is not None:
        logger.close()


if __name__ == "__main__":
    main()
