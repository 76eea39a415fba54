"""Identification in the RL loop: one batched :class:`GraphIdentifier` call for all envs.

:class:`BatchIdentifier` turns the windows of k envs ((k, n, d, s), from
:meth:`envs.SwarmVectorEnv.windows` or from per-agent infos via :func:`windows_from_infos`)
into k identified graphs in one forward pass, warm-starting the solver from the previous call
while the batch keeps its shape. :class:`IdentifyCallback` runs it every ``every`` SB3 steps
and logs the edge F1 against the ground truth, so the identifier rides along PPO.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.callbacks import BaseCallback

from identifier import GraphIdentifier, SolverState, metrics

__all__ = ["BatchIdentifier", "IdentifyCallback", "windows_from_infos"]

F64 = NDArray[np.float64]


def windows_from_infos(infos: Sequence[dict[str, Any]]) -> tuple[F64, F64]:
    """One window per env from per-agent infos of ``TrajectoryWindow(..., infos=True)``.

    Agents of one env carry the very same ``"window"`` array (also after pickling through
    a process boundary, which keeps shared objects shared), so consecutive agents with the same
    object are one env. Agents without a window (envs not ready yet) are skipped.

    Returns:
        ``states`` (B, n, d, s) and ``graphs`` (B, n, n) float64, B envs with a window.

    Raises:
        ValueError: The envs with windows differ in team size or window shape.
    """
    states, graphs, last = [], [], None
    for info in infos:
        win = info.get("window")
        if win is None or win is last:
            continue
        last = win
        states.append(win)
        graphs.append(info["graph"])
    if not states:
        return np.zeros((0, 0, 0, 0)), np.zeros((0, 0, 0))
    if len({w.shape for w in states}) != 1:
        raise ValueError(f"windows differ in shape: {sorted({w.shape for w in states})}")
    return np.stack(states), np.stack(graphs)


class BatchIdentifier:
    """Identify the graphs of B windows in one call, warm-started while B and n stay fixed.

    Args:
        model: A trained identifier (put in eval mode; no gradients are taken).
        warm_start: Reuse the previous call's solver state when the batch shape matches.
    """

    def __init__(self, model: GraphIdentifier, *, warm_start: bool = True) -> None:
        self.model = model.eval()
        self.warm_start = warm_start
        self._state: SolverState | None = None
        self._shape: tuple[int, ...] | None = None
        self.calls = 0

    def __call__(self, states: F64) -> F64:
        """(B, n, d, s) windows in metres -> (B, n, n) float64 identified adjacencies."""
        states = np.asarray(states, dtype=np.float64)
        if states.ndim != 4 or states.shape[0] == 0:
            raise ValueError(f"states must be a non-empty (B, n, d, s) array, got {states.shape}")
        shape = states.shape
        start = self._state if self.warm_start and shape == self._shape else None
        with torch.no_grad():
            out = self.model.identify(torch.from_numpy(states).float(), state=start)
        self._state, self._shape = out.solver_state, shape
        self.calls += 1
        adj = out.adj.double().numpy()
        if not np.isfinite(adj).all():
            raise FloatingPointError("the identifier returned a non-finite adjacency")
        return adj


class IdentifyCallback(BaseCallback):
    """Every ``every`` calls of ``env.step``, identify all envs' graphs in one batch.

    Windows come from the step's infos (``TrajectoryWindow(..., infos=True)`` in the env
    factory), so it works with any SB3 ``VecEnv``. Logs ``identifier/f1`` (edge F1 at
    ``threshold`` against the window's target graph) and keeps every value in ``self.f1``.

    Args:
        identifier: The batched identifier.
        every: Identify every this many vector steps (>= 1).
        threshold: Edge-weight threshold of the F1 (both graphs).
    """

    def __init__(self, identifier: BatchIdentifier, every: int = 50, threshold: float = 0.1):
        super().__init__()
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every must be an int >= 1, got {every!r}")
        self.identifier, self.every, self.threshold = identifier, every, threshold
        self.f1: list[float] = []
        self.batch_sizes: list[int] = []

    def _on_step(self) -> bool:
        if self.n_calls % self.every:
            return True
        states, graphs = windows_from_infos(self.locals["infos"])
        if states.shape[0] == 0:
            return True
        adj = self.identifier(states)
        score = metrics.f1(
            torch.from_numpy(adj), torch.from_numpy(graphs), threshold=self.threshold
        )
        self.f1.append(float(score.mean()))
        self.batch_sizes.append(states.shape[0])
        self.logger.record("identifier/f1", self.f1[-1])
        return True
