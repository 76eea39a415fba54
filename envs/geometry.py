"""``Geometry``: the read-only per-step quantities shared by observations, rewards and policies.

The graph is held as a canonical edge list (``i < j``, sorted by ``(i, j)``, positive weights);
dense (n, n) views are built from it on first use only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from envs.graphs import distances
from envs.neighbors import Pairs

__all__ = ["Geometry", "LazyGeometry", "edges_to_dense", "pos_diff"]

F64 = NDArray[np.float64]
IdxArray = NDArray[np.intp]


def pos_diff(pos: F64) -> F64:
    """(n, n, 2) relative positions ``pos[j] − pos[i]`` at ``[i, j]``."""
    return pos[None, :, :] - pos[:, None, :]


def edges_to_dense(n: int, i: IdxArray, j: IdxArray, weight: F64) -> F64:
    """(n, n) symmetric float64 adjacency with zero diagonal from an ``i < j`` edge list."""
    adj = np.zeros((n, n))
    adj[i, j] = weight
    adj[j, i] = weight
    return adj


_A = TypeVar("_A", bound=np.ndarray)


def _frozen(arr: _A) -> _A:
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class Geometry:
    """Read-only per-step quantities of one env step (the graph is the degraded one).

    Attributes:
        pos: (n, 2) positions, m.
        vel: (n, 2) velocities, m/s.
        edges: The graph's canonical edge list (:class:`envs.neighbors.Pairs`: ``i < j``
            sorted by ``(i, j)``, offsets ``q_j − q_i`` and lengths in m), E edges.
        edge_weight: (E,) positive edge weights ``a_ij``.
        edge_sdist: (E,) σ-norms of the edge lengths where the task uses them, else None.
        packed: The (3, E) index rows ``(i, j, key)`` and (6, E) rows ``(dx, dy, d2, dist,
            sdist, w)`` the edge arrays are views of, when one compiled pass built them (the
            fused fault-free flocking step); None otherwise. A consumer may read them in one
            call instead of the separate arrays (the flocking policy does).
        scripted: (n, 2) float32 actions of the scripted policy (m/s², clipped) on this
            geometry, when the step computed them with the observations (the fused cell-list
            flocking step); None otherwise.
    """

    pos: F64
    vel: F64
    edges: Pairs
    edge_weight: F64
    edge_sdist: F64 | None = None
    packed: tuple[IdxArray, F64] | None = None
    scripted: NDArray[np.float32] | None = None

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.pos.shape[0])

    @property
    def edge_dist(self) -> F64:
        """(E,) edge lengths, m."""
        return self.edges.dist

    @cached_property
    def adj(self) -> F64:
        """(n, n) dense graph (built on first use), symmetric, zero diagonal."""
        return _frozen(edges_to_dense(self.n, self.edges.i, self.edges.j, self.edge_weight))

    @cached_property
    def dist(self) -> F64:
        """(n, n) dense pairwise distances, m (all pairs; built on first use)."""
        return _frozen(distances(self.pos))

    @cached_property
    def diff(self) -> F64:
        """(n, n, 2) ``pos[j] − pos[i]`` at ``[i, j]`` (built on first use)."""
        return _frozen(pos_diff(self.pos))

    @cached_property
    def _sum_index(self) -> IdxArray:
        """(4E,) bins ``i, j, n + i, n + j``: two per-robot edge sums in one ``bincount``."""
        i, j, n = self.edges.i, self.edges.j, self.n
        return _frozen(np.concatenate((i, j, i + n, j + n)))

    def edge_sums(self, a: F64, b: F64, *, antisymmetric: bool = False) -> tuple[F64, F64]:
        """Two per-robot sums over incident edges, ``out_i = Σ_j v_ij``, in one pass.

        Args:
            a: (E,) per-edge values ``v_ij`` for ``i < j`` (first sum).
            b: (E,) the same for the second sum.
            antisymmetric: If True ``v_ji = −v_ij`` (a relative vector), else ``v_ji = v_ij``.

        Returns:
            Two (n,) arrays.
        """
        n = self.n
        weights = np.concatenate((a, -a, b, -b) if antisymmetric else (a, a, b, b))
        out = np.bincount(self._sum_index, weights, 2 * n).astype(np.float64, copy=False)
        return out[:n], out[n:]


Graph = tuple[Pairs, F64, "F64 | None", "tuple[IdxArray, F64] | None"]
"""``(edges, edge_weight, edge_sdist, packed)`` of a :class:`Geometry`."""


class LazyGeometry(Geometry):
    """A :class:`Geometry` whose graph (``edges``, ``edge_weight``, ``edge_sdist``, ``packed``)
    is built on first use, by ``build()``: a large-team step that never needs the edge list
    does not write it.

    Args:
        pos: (n, 2) positions, m.
        vel: (n, 2) velocities, m/s.
        build: Returns the graph; called once, on first access.
        scripted: As :attr:`Geometry.scripted`.
    """

    def __init__(
        self, pos: F64, vel: F64, build: Callable[[], Graph], scripted: Any = None
    ) -> None:
        for name, value in (("pos", pos), ("vel", vel), ("scripted", scripted), ("_build", build)):
            object.__setattr__(self, name, value)  # a frozen dataclass: no plain assignment

    @cached_property
    def _graph(self) -> Graph:
        return self._build()  # type: ignore[attr-defined]

    @property
    def edges(self) -> Pairs:
        return self._graph[0]

    @property
    def edge_weight(self) -> F64:
        return self._graph[1]

    @property
    def edge_sdist(self) -> F64 | None:
        return self._graph[2]

    @property
    def packed(self) -> tuple[IdxArray, F64] | None:
        return self._graph[3]
