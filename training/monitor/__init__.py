"""Link-failure monitoring, a library (no Rerun import) and the `swarmgraph monitor` job.

:mod:`~training.monitor.links` (:class:`LinkMonitor`, the alarms),
:mod:`~training.monitor.identifiers` (what identifies each window),
:mod:`~training.monitor.episode` (a monitored FormationEnv episode with scheduled outages),
:mod:`~training.monitor.scoring` (recall, false alarms, delay), :mod:`~training.monitor.config`
and :mod:`~training.monitor.run` (where the job starts; it alone opens the Rerun views, lazily).
"""

from __future__ import annotations

from training.monitor.config import MonitorConfig, check_monitor
from training.monitor.episode import MonitoredEpisode, draw_outages, run_monitor
from training.monitor.identifiers import NominalLeastSquares, learned_identifier
from training.monitor.links import Alarms, Identify, LinkMonitor, nominal_links
from training.monitor.scoring import MonitorResult, detection_metrics

__all__ = [
    "Alarms",
    "Identify",
    "LinkMonitor",
    "MonitorConfig",
    "MonitorResult",
    "MonitoredEpisode",
    "NominalLeastSquares",
    "check_monitor",
    "detection_metrics",
    "draw_outages",
    "learned_identifier",
    "nominal_links",
    "run_monitor",
]
