"""numpy-only rasteriser for the ``rgb_array`` frame, and the ``human`` window (matplotlib).

The frame follows the team: the view is the robots' bounding box plus a margin (square, at least
``min_view`` metres across), so a flock fills the frame wherever it is; the arena walls are
drawn where they fall inside the view. Edges are coloured by weight (pale for weak links, full
colour at weight 1, strong edges drawn last), robots are discs, and a scale bar with its length
in metres sits in the lower-left corner.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["HumanWindow", "Renderer", "draw_frame", "nice_length", "view_box"]

F64 = NDArray[np.float64]
_BACKGROUND = np.array([250, 250, 250], dtype=np.uint8)
_EDGE = np.array([120, 160, 220], dtype=np.uint8)  # weight 1
_EDGE_WEAK = np.array([228, 234, 246], dtype=np.uint8)  # weight -> 0
_ROBOT = np.array([200, 60, 40], dtype=np.uint8)
_WALL = np.array([170, 170, 170], dtype=np.uint8)
_INK = np.array([40, 40, 40], dtype=np.uint8)
# 3 x 5 glyphs (rows top to bottom, 3 bits each) for the scale-bar label.
_GLYPHS = {
    "0": (7, 5, 5, 5, 7),
    "1": (2, 6, 2, 2, 7),
    "2": (7, 1, 7, 4, 7),
    "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1),
    "5": (7, 4, 7, 1, 7),
    "6": (7, 4, 7, 5, 7),
    "7": (7, 1, 1, 1, 1),
    "8": (7, 5, 7, 5, 7),
    "9": (7, 5, 7, 1, 7),
    ".": (0, 0, 0, 0, 2),
    "m": (0, 0, 7, 7, 5),
    " ": (0, 0, 0, 0, 0),
}


def view_box(pos: F64, margin: float, min_view: float) -> tuple[F64, float]:
    """Centre (2,) and side (m) of the square view around ``pos`` (n, 2) plus ``margin``."""
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    side = max(float((hi - lo).max()) + 2 * margin, min_view)
    return (lo + hi) / 2, side


def nice_length(target: float) -> float:
    """The 1, 2 or 5 x 10^k metres closest below ``target`` (> 0)."""
    power = 10.0 ** math.floor(math.log10(target))
    return max(s * power for s in (1.0, 2.0, 5.0) if s * power <= target)


def draw_frame(
    pos: F64,
    adj: F64,
    arena_size: float,
    robot_radius: float,
    size: int = 400,
    *,
    margin: float = 0.5,
    min_view: float = 2.0,
) -> NDArray[np.uint8]:
    """Rasterise the swarm seen from above, zoomed onto the team.

    Args:
        pos: (n, 2) positions in metres, arena centred on the origin.
        adj: (n, n) adjacency; every pair with ``adj > 0`` is a line coloured by its weight
            (clipped to [0, 1]).
        arena_size: Arena side, in metres (the walls are drawn where they are in view).
        robot_radius: Robot radius in metres (drawn at least 2 px wide).
        size: Frame side in pixels.
        margin: Space kept around the team's bounding box, in metres.
        min_view: Smallest side of the view, in metres (a tight team is not magnified more).

    Returns:
        (size, size, 3) uint8 RGB frame, y axis pointing up.
    """
    frame = np.empty((size, size, 3), dtype=np.uint8)
    frame[:] = _BACKGROUND
    centre, side = view_box(pos, margin, min_view)
    scale = (size - 1) / side  # pixels per metre

    def to_px(xy: F64) -> F64:
        return (xy - centre) * scale + (size - 1) / 2

    half = arena_size / 2
    corners = to_px(np.array([[-half, -half], [half, -half], [half, half], [-half, half]]))
    for a in range(4):
        _line(frame, corners[a], corners[(a + 1) % 4], _WALL)
    pix = to_px(pos)
    rows, cols = np.nonzero(np.triu(adj, k=1) > 0)
    weight = np.clip(adj[rows, cols], 0.0, 1.0)
    for e in np.argsort(weight, kind="stable"):  # strong edges last, on top
        w = weight[e]
        color = np.rint(_EDGE_WEAK + (_EDGE.astype(float) - _EDGE_WEAK) * w).astype(np.uint8)
        _line(frame, pix[rows[e]], pix[cols[e]], color)
    radius_px = max(2.0, robot_radius * scale)
    r = int(np.ceil(radius_px))
    oy, ox = np.mgrid[-r : r + 1, -r : r + 1]
    disc = ox * ox + oy * oy <= radius_px * radius_px
    offsets = np.stack([ox[disc], oy[disc]], axis=1)  # (m, 2)
    _plot(frame, (pix[:, None, :] + offsets[None, :, :]).reshape(-1, 2), _ROBOT)
    _scale_bar(frame, scale)
    return frame


def _scale_bar(frame: NDArray[np.uint8], scale: float) -> None:
    """A bar of a round length (about a fifth of the frame) with its label, lower left."""
    size = frame.shape[0]
    length = nice_length(0.2 * (size - 1) / scale)
    px = length * scale
    x0, y0 = 0.04 * size, 0.04 * size
    for dy in (-1.0, 0.0, 1.0):
        _line(frame, np.array([x0, y0 + dy]), np.array([x0 + px, y0 + dy]), _INK)
    for x in (x0, x0 + px):
        _line(frame, np.array([x, y0 - 4]), np.array([x, y0 + 4]), _INK)
    label = f"{length:g} m"
    cell = max(1, size // 200)  # glyph pixel size
    for c, ch in enumerate(label):
        glyph = _GLYPHS.get(ch, _GLYPHS[" "])
        for gy, bits in enumerate(glyph):
            for gx in range(3):
                if bits >> (2 - gx) & 1:
                    left = x0 + (4 * c + gx) * cell
                    top = y0 + 8 + (4 - gy) * cell
                    block = np.mgrid[0:cell, 0:cell].reshape(2, -1).T[:, ::-1]
                    _plot(frame, block + np.array([left, top]), _INK)


def _line(frame: NDArray[np.uint8], p: F64, q: F64, color: NDArray[np.uint8]) -> None:
    steps = int(np.ceil(np.abs(q - p).max())) + 1  # one sample per pixel along the line
    if steps > 8 * frame.shape[0]:  # far outside the view: sample the visible part only
        steps = 8 * frame.shape[0]
    t = np.linspace(0.0, 1.0, steps)[:, None]
    _plot(frame, p * (1 - t) + q * t, color)


def _plot(frame: NDArray[np.uint8], pts: F64, color: NDArray[np.uint8]) -> None:
    size = frame.shape[0]
    xy = np.rint(pts).astype(np.intp)
    keep = (xy >= 0).all(axis=1) & (xy < size).all(axis=1)
    xy = xy[keep]
    frame[size - 1 - xy[:, 1], xy[:, 0]] = color


class HumanWindow:
    """``render_mode="human"``: shows each frame in a matplotlib window (needs a display).

    Without an interactive backend (no display, e.g. CI) it shows nothing and warns on each
    call (Python's default warning filter prints it once); ``render()`` returns None either
    way, as Gymnasium specifies for "human".
    """

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self._plt: Any = None
        self._image: Any = None
        self._disabled = False

    def show(self, frame: NDArray[np.uint8]) -> None:
        """Draw ``frame`` (H, W, 3) uint8 in the window (opened on first use)."""
        if self._disabled:
            self._warn_headless()
            return
        if self._plt is None:
            try:
                import matplotlib.pyplot as plt
            except ImportError as err:  # pragma: no cover - matplotlib ships with the eval extra
                raise ImportError(
                    "render_mode='human' needs matplotlib: pip install 'swarmgraph[eval]'"
                ) from err
            backend = plt.get_backend().lower()
            if backend in {"agg", "pdf", "ps", "svg", "cairo", "template"}:
                self._disabled = True
                self._warn_headless()
                return
            self._plt = plt
            fig, ax = plt.subplots()
            ax.set_axis_off()
            self._image = ax.imshow(frame)
            fig.tight_layout()
        else:
            self._image.set_data(frame)
        self._plt.pause(1.0 / self.fps)

    @staticmethod
    def _warn_headless() -> None:
        import matplotlib

        warnings.warn(
            "render_mode='human' needs an interactive matplotlib backend (a display); backend "
            f"is {matplotlib.get_backend()!r}, so frames are not shown. Use 'rgb_array' headless.",
            stacklevel=5,  # the caller of env.render() (or step/reset),
        )

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._plt is not None and self._image is not None:
            self._plt.close(self._image.figure)
        self._plt = self._image = None


class Renderer:
    """What ``SwarmEnv.render`` does per ``render_mode`` (frames drawn by :func:`draw_frame`)."""

    def __init__(self, mode: str | None, fps: float) -> None:
        self.mode = mode
        self._window = HumanWindow(fps) if mode == "human" else None

    def render(self, scene: tuple[F64, F64] | None, cfg: Any) -> NDArray[np.uint8] | None:
        """The frame of ``scene`` = (positions, adjacency) or None (before reset).

        ``"rgb_array"`` returns it; ``"human"`` shows it and returns None; without a mode it
        warns and returns None.
        """
        if self.mode is None:
            warnings.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or "
                "'human' to the constructor",
                stacklevel=3,
            )
            return None
        if scene is None:
            return None
        frame = draw_frame(scene[0], scene[1], cfg.arena_size, cfg.robot_radius)
        if self._window is not None:
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        """Close the human window, if any."""
        if self._window is not None:
            self._window.close()
