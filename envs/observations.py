"""What a robot observes: its own state and its nearest graph neighbours' relative states."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from envs import kernels_observations
from envs.geometry import Geometry

__all__ = ["observations"]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]


def observations(
    state: F64,
    targets: F64 | None,
    geom: Geometry,
    k: int,
    bounds: tuple[F32, F32],
) -> F32:
    """(n, 4 + 5 k) float32 observations, one row per robot, clipped to ``bounds``.

    Args:
        state: (n, 4) x, y (m), vx, vy (m/s).
        targets: (n, 2) references the positions are reported against (None: the origin).
        geom: The step's geometry (its edges are the communication graph).
        k: Neighbour slots per robot; the nearest graph neighbours fill them, nearest first.
        bounds: (low, high), each (4 + 5 k,), float32.
    """
    if targets is None:
        own = state
    else:
        own = state.copy()
        own[:, :2] -= targets
    e = geom.edges  # one compiled pass: K-nearest per robot, slots, cast, clip to the Box
    return kernels_observations.observations(own, e.i, e.j, e.dist, geom.edge_weight, k, *bounds)
