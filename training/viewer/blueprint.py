"""Default Rerun viewer layout and visual style for a swarmgraph run.

The layout matches the entity paths written by :class:`training.viewer.RerunLogger`:
``/world`` (robots, trails, true and identified edges), ``/graph/identified``,
``/adjacency/{true,identified,error}``, ``/metrics/<group>/<name>`` and ``/config``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import rerun.blueprint.archetypes as rrba

ROBOT_COLOR = np.array([255, 160, 30, 255], dtype=np.uint8)
TRAIL_COLOR = np.array([255, 160, 30, 110], dtype=np.uint8)
ALARM_COLOR = np.array([230, 30, 30, 255], dtype=np.uint8)
"""A link monitor's alarmed links (``world/edges/alarms``)."""
HEALTHY_COLOR = np.array([120, 200, 120, 120], dtype=np.uint8)
"""A link monitor's healthy links (``world/edges/healthy``)."""
#: (base radius, radius per unit weight, draw order) of the world-view edges: true edges
#: wide underneath, identified edges thin on top, so both stay visible where they agree.
EDGE_STYLE = {"true": (0.04, 0.06, 10.0), "identified": (0.01, 0.03, 20.0)}
# Edge colour ramps from faint (weight 0) to strong (weight >= 1): true green, identified blue.
_EDGE_LO = {"true": (150.0, 220.0, 150.0, 150.0), "identified": (150.0, 190.0, 255.0, 230.0)}
_EDGE_HI = {"true": (20.0, 150.0, 40.0, 150.0), "identified": (20.0, 60.0, 220.0, 230.0)}

#: Metric panels of the time-series tab: (tab name, metric names shown in it).
METRIC_PANELS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Loss", ("loss",)),
    ("Graph accuracy", ("mae", "f1", "auroc")),
    ("Solver", ("alpha", "beta", "solver_iterations")),
    ("Throughput", ("steps_per_s",)),
)

#: Names given to every view, in the order they appear in the layout.
VIEW_NAMES: tuple[str, ...] = (
    "World",
    "Identified graph",
    "True adjacency",
    "Identified adjacency",
    "Error (identified - true)",
    *(name for name, _ in METRIC_PANELS),
    "All metrics",
    "Config",
)


def _heatmap(path: str, name: str, colormap: rr.components.ColormapLike) -> rrb.TensorView:
    return rrb.TensorView(
        origin=path,
        name=name,
        scalar_mapping=rrb.TensorScalarMapping(colormap=colormap),
        view_fit="Fill",
    )


def make_blueprint(metric_groups: Sequence[str] = ("train", "eval")) -> rrb.Blueprint:
    """Build the layout the viewer opens with.

    Args:
        metric_groups: Groups passed as ``group=`` to ``RerunLogger.log_scalars``; each
            metric tab plots the named metrics of every group.

    Returns:
        A blueprint with the world and graph views on the left, the three adjacency
        heat-maps in the middle and the metric tabs above the config on the right.
    """
    metric_views = [
        rrb.TimeSeriesView(
            origin="/metrics",
            name=tab,
            contents=[f"+ /metrics/{g}/{m}" for g in metric_groups for m in metrics],
        )
        for tab, metrics in METRIC_PANELS
    ]
    metric_views.append(rrb.TimeSeriesView(origin="/metrics", name="All metrics"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/world", name="World"),
                rrb.GraphView(
                    origin="/graph",
                    name="Identified graph",
                    # Spread the labelled nodes out: longer links, stronger repulsion,
                    # and no overlapping label boxes.
                    force_link=rrba.ForceLink(distance=90.0),
                    force_many_body=rrba.ForceManyBody(strength=-200.0),
                    force_collision_radius=rrba.ForceCollisionRadius(strength=1.0),
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                _heatmap("/adjacency/true", "True adjacency", "Viridis"),
                _heatmap("/adjacency/identified", "Identified adjacency", "Viridis"),
                _heatmap("/adjacency/error", "Error (identified - true)", "CyanToYellow"),
            ),
            rrb.Vertical(
                rrb.Tabs(*metric_views, active_tab=0),
                rrb.TextDocumentView(origin="/config", name="Config"),
                row_shares=[3, 1],
            ),
            column_shares=[5, 2, 3],
        ),
        collapse_panels=True,
    )


def edge_colors(kind: str, weights: np.ndarray) -> np.ndarray:
    """RGBA ``uint8`` colours of ``kind`` ("true" or "identified") edges with these weights."""
    t = np.clip(weights, 0.0, 1.0)[:, None]
    lo, hi = np.asarray(_EDGE_LO[kind]), np.asarray(_EDGE_HI[kind])
    return (lo + t * (hi - lo)).astype(np.uint8)
