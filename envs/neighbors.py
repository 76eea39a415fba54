"""Neighbour search on robot positions: radius pairs (all pairs or a cell list) and K-nearest.

Pairs are always returned in one canonical form, ``(i, j)`` with ``i < j``, sorted
lexicographically, with distances computed by one formula (``sqrt(dx² + dy²)``, ``dx = x_j −
x_i``). The all-pairs and the cell-list searches therefore give bit-identical edge lists, and
everything computed from them downstream (graph, observations, controllers) is identical too.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from envs import kernels, kernels_grid
from envs.config import JAMMING_COVERAGE, spawn_coverage

__all__ = [
    "Pairs",
    "cell_side",
    "edge_distances",
    "lex_order",
    "nearest_from_edges",
    "radius_pairs",
    "spawn_separated",
]

F64 = NDArray[np.float64]
IdxArray = NDArray[np.intp]
_LOOSE = 1.0 + 1e-9  # cells a hair larger than the radius: no pair is missed by rounding


class Pairs(NamedTuple):
    """A canonical pair list: ``i < j``, sorted by ``(i, j)``; every array is (E,)."""

    i: IdxArray
    j: IdxArray
    key: IdxArray  # i * n + j, the flat index of (i, j) in an (n, n) array
    dx: F64  # x_j − x_i, m
    dy: F64  # y_j − y_i, m
    d2: F64  # dx² + dy², m²
    dist: F64  # sqrt(d2), m

    def select(self, keep: NDArray[np.bool_] | IdxArray) -> Pairs:
        """The pairs where the (E,) mask ``keep`` is True (or at the given indices, in order)."""
        return Pairs(*(arr[keep] for arr in self))  # type: ignore[arg-type]


def edge_distances(pos: F64, i: IdxArray, j: IdxArray) -> Pairs:
    """Offsets and distances of the pairs ``(i, j)`` of (n, 2) positions (the one formula)."""
    dx, dy, d2, dist = kernels.pair_offsets(pos[:, 0].copy(), pos[:, 1].copy(), i, j)
    return Pairs(i, j, i * pos.shape[0] + j, dx, dy, d2, dist)


def lex_order(i: IdxArray, j: IdxArray, n: int) -> IdxArray:
    """Permutation sorting pairs by ``(i, j)``: two stable radix passes when ``n < 2**16``."""
    dtype = np.uint16 if n < 2**16 else np.int64
    by_j = np.argsort(j.astype(dtype), kind="stable")
    return by_j[np.argsort(i.take(by_j).astype(dtype), kind="stable")]


def _dense_pairs(pos: F64, radius: float) -> Pairs:
    """All n² pairs in one compiled pass (the same offset formula as the cell list)."""
    idx, geo = kernels.dense_pairs(pos[:, 0].copy(), pos[:, 1].copy(), radius * radius)
    return Pairs(*idx, *geo)


def cell_side(radius: float) -> float:
    """Side (m) of the cell list's cells for a search of radius ``radius``: a hair larger."""
    return radius * _LOOSE


def _grid_pairs(pos: F64, radius: float) -> Pairs:
    """Cell list of cell size ≈ ``radius`` in one compiled call (:mod:`envs.kernels_grid`)."""
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    idx, geo = kernels_grid.grid_pairs(x, y, radius * radius, cell_side(radius))
    return Pairs(*idx, *geo)


def radius_pairs(pos: F64, radius: float, *, grid: bool) -> Pairs:
    """All pairs closer than ``radius`` (``dx² + dy² < radius²``), canonical (``i < j``, sorted).

    Both searches give bit-identical output: offsets and distances come from the same
    floating-point operations on the same coordinates, and the same test selects them.

    Args:
        pos: (n, 2) positions, m.
        radius: Strict distance bound, m.
        grid: Use the cell list (O(n) for bounded density) instead of all n² pairs.

    Returns:
        The :class:`Pairs` with ``dist < radius``.
    """
    return (_grid_pairs if grid else _dense_pairs)(pos, radius)


def nearest_from_edges(
    n: int, pairs: Pairs, weight: F64, k: int, *, dense: bool
) -> tuple[IdxArray, F64, NDArray[np.bool_]]:
    """The k nearest graph neighbours of every robot, nearest first, ties to the lower index.

    Both layouts give identical results: ``dense`` ranks full (n, n) rows (columns are the
    neighbour indices), otherwise each row holds a robot's neighbours only, in increasing index.

    Args:
        n: Number of robots.
        pairs: The graph's canonical edge list (``i < j``, sorted by ``(i, j)``), E edges.
        weight: (E,) edge weights, carried into the slots.
        k: Slots per robot (>= 1).
        dense: Use the (n, n) layout (fast for small n) instead of the ragged one.

    Returns:
        ``nbr`` (n, k) neighbour indices, ``w`` (n, k) their edge weights and ``valid`` (n, k)
        masks; empty slots have index 0 and weight 0.
    """
    i, j = pairs.i, pairs.j
    counts = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    valid = _row_starts(k, 1)[None, :] < counts[:, None]  # slot s is filled iff degree > s
    if not i.size:
        return np.zeros((n, k), dtype=np.intp), np.zeros((n, k)), valid
    if dense:
        width = n
        cells = np.concatenate((pairs.key, j * n + i))
        col_nbr = None
    else:
        src = np.concatenate([j, i])  # (j → i) first: a stable sort by src keeps dst increasing
        order = np.argsort(src.astype(np.uint16 if n < 2**16 else np.int64), kind="stable")
        width = max(int(counts.max()), k)
        col = np.arange(src.size) - np.repeat(np.cumsum(counts) - counts, counts)
        cells = np.empty_like(order)
        cells[order] = src.take(order) * width + col  # table cell of each directed edge
        col_nbr = np.zeros(n * width, dtype=np.intp)
        col_nbr[cells] = np.concatenate([i, j])
    table = np.empty(n * width)
    table.fill(np.inf)
    table[cells] = np.concatenate((pairs.dist, pairs.dist))
    wtab = np.zeros(n * width)
    wtab[cells] = np.concatenate((weight, weight))
    grid = table.reshape(n, width)
    base = _row_starts(n, width)
    if k <= 8:  # k argmin passes beat an argpartition of every row
        pick = np.empty((n, k), dtype=np.intp)
        for s in range(k):
            c = grid.argmin(axis=1)  # first minimum: the lower neighbour index
            c += base
            pick[:, s] = c
            if s + 1 < k:
                table[c] = np.inf
    else:
        part = np.argpartition(grid, k - 1, axis=1)[:, :k]
        sub = np.lexsort((part, np.take_along_axis(grid, part, axis=1)), axis=1)
        pick = np.take_along_axis(part, sub, axis=1) + base[:, None]
    # Past a robot's degree, argmin lands on an arbitrary (spent) cell: mask those slots.
    nbr = pick % width if col_nbr is None else col_nbr.take(pick)
    return nbr * valid, wtab.take(pick) * valid, valid


@lru_cache(maxsize=16)
def _row_starts(n: int, width: int) -> IdxArray:
    base = np.arange(n) * width
    base.flags.writeable = False
    return base


def spawn_separated(
    rng: np.random.Generator, n: int, side: float, min_dist: float, max_rounds: int = 200
) -> F64:
    """Uniform positions in a ``side``-wide square centred on the origin, pairwise ≥ ``min_dist``.

    Robots that overlap an earlier robot are redrawn (vectorised rounds).

    Returns:
        (n, 2) float64 positions, m.
    """
    if spawn_coverage(n, side, min_dist) > JAMMING_COVERAGE:  # refuse now, not after 200 rounds
        raise ValueError(
            f"cannot place {n} robots {min_dist:.3g} m apart in a {side:.3g} m square: they would "
            f"cover {spawn_coverage(n, side, min_dist):.3g} of it, more than random placement "
            f"ever reaches ({JAMMING_COVERAGE}); raise spawn_size or lower n_robots"
        )
    pos = rng.uniform(-side / 2, side / 2, size=(n, 2))
    for _ in range(max_rounds):
        clash = np.zeros(n, dtype=bool)
        clash[radius_pairs(pos, min_dist, grid=n > 300).j] = True  # j clashes with an earlier i < j
        if not clash.any():
            return pos
        pos[clash] = rng.uniform(-side / 2, side / 2, size=(int(clash.sum()), 2))
    raise ValueError(f"cannot place {n} robots {min_dist:.3g} m apart in a {side:.3g} m square")
