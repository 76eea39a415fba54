"""The one road for windows: episode draws, window sources and window collection.

Every trajectory window the project trains or evaluates on is made here:

* **episode draws** (:mod:`training.windows.episodes`): :class:`EpisodeConfig`,
  :func:`draw_episode`, :func:`draw_team`, :func:`make_env`, :func:`persistent_outages`;
* **env windows** (:mod:`training.windows.collect`): a scripted episode run through
  :class:`envs.TrajectoryWindow` — the one place windows are cut from envs — by
  :class:`EpisodeStream`, gathered by :func:`episode_windows`, :func:`collect_windows`,
  :func:`record_episode` (+ :meth:`EpisodeRecord.window`) or run side by side by
  :class:`Team`; sources ``positions`` and ``formation_errors``;
* **Gaussian windows** (:mod:`training.windows.gaussian`): the paper's sampler,
  :func:`gaussian_window` and :func:`gaussian_batch`.

Every window is a pure function of the seed its episode was drawn from.
"""

from __future__ import annotations

from training.windows.collect import (
    EpisodeRecord,
    EpisodeStream,
    Source,
    Team,
    collect_windows,
    episode_windows,
    record_episode,
)
from training.windows.episodes import (
    Episode,
    EpisodeConfig,
    check_episodes,
    draw_episode,
    draw_team,
    make_env,
    persistent_outages,
)
from training.windows.gaussian import gaussian_batch, gaussian_window

__all__ = [
    "Episode",
    "EpisodeConfig",
    "EpisodeRecord",
    "EpisodeStream",
    "Source",
    "Team",
    "check_episodes",
    "collect_windows",
    "draw_episode",
    "draw_team",
    "episode_windows",
    "gaussian_batch",
    "gaussian_window",
    "make_env",
    "persistent_outages",
    "record_episode",
]
