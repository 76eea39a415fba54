"""`swarmgraph monitor`: watch a FormationEnv with scheduled link outages, stream it to Rerun.

The only module of :mod:`training.monitor` that touches Rerun, and only inside :func:`main`.
"""

from __future__ import annotations

from pathlib import Path

from training.monitor.config import MonitorConfig
from training.monitor.episode import run_monitor
from training.monitor.scoring import MonitorResult, detection_metrics

__all__ = ["main", "summary"]


def summary(result: MonitorResult, cfg: MonitorConfig) -> str:
    """The lines `swarmgraph monitor` prints: the schedule and the detection metrics."""
    m = detection_metrics(result, within=cfg.within)
    alarmed = result.active[-1].sum()
    return "\n".join([
        f"identifier: {cfg.identifier}, window {cfg.window} steps, {len(result.window_ends)} "
        f"windows, {result.links.shape[0]} nominal links, {len(result.outages)} outages",
        f"recall (within {cfg.within} windows): {m['recall']:.3f}",
        f"false-alarm rate: {m['false_alarm_rate']:.4f} of {int(m['healthy_pairs'])} healthy "
        f"(link, window) pairs; links with a false alarm: {m['false_alarm_links']:.3f}",
        f"delay (windows): median {m['delay_median']:.1f}, p90 {m['delay_p90']:.1f}",
        f"links alarmed at the end: {alarmed}",
    ])  # fmt: skip


def main(cfg: MonitorConfig) -> str:
    """`swarmgraph monitor`: run, stream to Rerun as configured, return the summary."""
    from training.viewer import RerunLogger

    logger = RerunLogger.from_spec(
        cfg.rerun, run_dir=Path(cfg.run_root) / cfg.run_name, recording_id=cfg.run_name
    )
    try:
        result = run_monitor(cfg, logger=logger)
    finally:
        logger.close()
    text = summary(result, cfg)
    if logger.path is not None:
        text += f"\nopen the recording: .venv/bin/rerun {logger.path}"
    return text
