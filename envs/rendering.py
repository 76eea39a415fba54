"""numpy-only rasteriser for ``render_mode="rgb_array"``: robots as discs, edges as lines."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["draw_frame"]

_BACKGROUND = np.array([250, 250, 250], dtype=np.uint8)
_EDGE = np.array([120, 160, 220], dtype=np.uint8)
_ROBOT = np.array([200, 60, 40], dtype=np.uint8)


def draw_frame(
    pos: NDArray[np.float64],
    adj: NDArray[np.float64],
    arena_size: float,
    robot_radius: float,
    size: int = 400,
) -> NDArray[np.uint8]:
    """Rasterise the swarm seen from above.

    Args:
        pos: (n, 2) positions in metres, arena centred on the origin.
        adj: (n, n) adjacency; every pair with ``adj > 0`` is drawn as a line.
        arena_size: Arena side, in metres (maps onto the whole frame).
        robot_radius: Robot radius in metres (drawn at least 2 px wide).
        size: Frame side in pixels.

    Returns:
        (size, size, 3) uint8 RGB frame, y axis pointing up.
    """
    frame = np.empty((size, size, 3), dtype=np.uint8)
    frame[:] = _BACKGROUND
    scale = (size - 1) / arena_size
    pix = (pos + arena_size / 2) * scale  # (n, 2) in pixels, x right, y up
    rows, cols = np.nonzero(np.triu(adj, k=1) > 0)
    if rows.size:
        n_samples = size  # one sample per pixel of the longest possible edge
        t = np.linspace(0.0, 1.0, n_samples)[None, :, None]
        pts = pix[rows, None, :] * (1 - t) + pix[cols, None, :] * t  # (E, S, 2)
        _plot(frame, pts.reshape(-1, 2), _EDGE)
    radius_px = max(2.0, robot_radius * scale)
    r = int(np.ceil(radius_px))
    oy, ox = np.mgrid[-r : r + 1, -r : r + 1]
    disc = ox * ox + oy * oy <= radius_px * radius_px
    offsets = np.stack([ox[disc], oy[disc]], axis=1)  # (m, 2)
    _plot(frame, (pix[:, None, :] + offsets[None, :, :]).reshape(-1, 2), _ROBOT)
    return frame


def _plot(frame: NDArray[np.uint8], pts: NDArray[np.float64], color: NDArray[np.uint8]) -> None:
    size = frame.shape[0]
    xy = np.rint(pts).astype(np.intp)
    keep = (xy >= 0).all(axis=1) & (xy < size).all(axis=1)
    xy = xy[keep]
    frame[size - 1 - xy[:, 1], xy[:, 0]] = color
