"""What one step's entities hold: the Rerun archetypes of the world view and the heat-maps.

Pure functions of the step's arrays (no stream), logged by :meth:`RerunLogger.log_step
<training.viewer.logger.RerunLogger.log_step>`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import rerun as rr

from training.viewer.blueprint import EDGE_STYLE, ROBOT_COLOR, TRAIL_COLOR, edge_colors

__all__ = ["adjacency_entities", "world_entities"]


def world_entities(
    pos: np.ndarray,
    trails: np.ndarray,
    ids: np.ndarray,
    true_adj: np.ndarray,
    pred_adj: np.ndarray,
    threshold: float,
) -> Iterator[tuple[str, tuple[Any, ...]]]:
    """``(entity path, archetypes)`` of ``world/robots``, ``world/trails``,
    ``world/edges/{true,identified}`` and ``graph/identified``.

    Args:
        pos: (n, 2) float32 positions, m.
        trails: (n, T, 2) float32 past positions, m.
        ids: (n,) robot labels.
        true_adj: (n, n) float32 ground truth.
        pred_adj: (n, n) float32 identified graph.
        threshold: pairs with weight above it are drawn as edges.
    """
    yield (
        "world/robots",
        (rr.Points2D(pos, radii=0.15, labels=ids, colors=ROBOT_COLOR, draw_order=30.0),),
    )
    yield "world/trails", (rr.LineStrips2D(trails, radii=0.02, colors=TRAIL_COLOR, draw_order=5.0),)
    rows, cols = np.triu_indices(pos.shape[0], k=1)
    for name, adj in (("true", true_adj), ("identified", pred_adj)):
        w = adj[rows, cols]
        keep = w > threshold
        i, j, w = rows[keep], cols[keep], w[keep]
        segments = np.stack([pos[i], pos[j]], axis=1)  # (E, 2, 2)
        base, gain, order = EDGE_STYLE[name]
        strips = rr.LineStrips2D(
            segments, radii=base + gain * w, colors=edge_colors(name, w), draw_order=order
        )
        yield f"world/edges/{name}", (strips,)
        if name == "identified":
            edges = np.stack([ids[i], ids[j]], axis=1).reshape(-1, 2)
            yield (
                "graph/identified",
                (
                    rr.GraphNodes(ids, labels=ids),
                    rr.GraphEdges(edges, graph_type="undirected"),
                ),
            )


def adjacency_entities(
    true_adj: np.ndarray, pred_adj: np.ndarray
) -> Iterator[tuple[str, rr.Tensor]]:
    """``adjacency/{true,identified,error}`` heat-maps of (n, n) float32 graphs (the first two
    share one colour range)."""
    hi = float(max(true_adj.max(initial=0.0), pred_adj.max(initial=0.0), 1e-6))
    names = ["robot_i", "robot_j"]
    yield "adjacency/true", rr.Tensor(true_adj, dim_names=names, value_range=(0.0, hi))
    yield "adjacency/identified", rr.Tensor(pred_adj, dim_names=names, value_range=(0.0, hi))
    err = pred_adj - true_adj
    m = float(max(np.abs(err).max(initial=0.0), 1e-6))
    yield "adjacency/error", rr.Tensor(err, dim_names=names, value_range=(-m, m))
