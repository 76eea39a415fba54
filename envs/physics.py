"""pymunk world for the swarm envs: the only module that imports pymunk.

A :class:`World` owns a fresh ``pymunk.Space`` (no gravity), one circular dynamic body of
infinite moment per robot and four static wall segments on the arena border. From
``physics_hash_threshold`` robots the space indexes shapes with a spatial hash of cell side
``HASH_CELL_RADII`` robot radii instead of pymunk's bounding-box tree (faster for thousands of
equal discs; deterministic too, but not the tree's bits: contacts are solved in another order),
and adds the bodies in the Z-order of their start positions (:func:`z_order`: neighbours near
in memory, 0.72x the physics time again at n = 10^4).
Forces are written with one ``pymunk.batch.set_space_bodies(FORCE)`` call per substep and states
are read with one ``get_space_bodies`` call, rows mapped to robots through ``BODY_ID``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk
import pymunk.batch as pmb
from numpy.typing import NDArray

from envs import kernels_actions
from envs.config import SwarmConfig

__all__ = ["HASH_CELL_RADII", "World", "z_order"]

HASH_CELL_RADII = 6.0
"""Spatial-hash cell side in robot radii (3 diameters: measured best of 2-12 radii at n = 10^4)."""

_FORCE = pmb.BodyFields.FORCE
_READ_FIELDS = pmb.BodyFields.BODY_ID | pmb.BodyFields.POSITION | pmb.BodyFields.VELOCITY


def z_order(pos: NDArray[np.float64], cell: float) -> NDArray[np.intp]:
    """Robot indices sorted along the Z-order (Morton) curve of cells of side ``cell`` (m) over
    the (n, 2) positions ``pos``: robots close in space end up close in the order."""
    q = np.clip((pos - pos.min(axis=0)) / cell, 0, 0xFFFF).astype(np.uint64)
    code = np.zeros(pos.shape[0], dtype=np.uint64)
    for bit in range(16):  # interleave the bits of the two cell coordinates
        for axis in range(2):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit + axis)
    return np.argsort(code, kind="stable")


class World:
    """A pymunk space holding ``n`` robots inside a walled square arena.

    Args:
        pos: (n, 2) initial positions in metres.
        config: World parameters (radius, mass, arena, substeps, damping, slop, elasticity).
        vel: (n, 2) initial velocities in m/s (default: at rest).
    """

    def __init__(
        self,
        pos: NDArray[np.float64],
        config: SwarmConfig,
        vel: NDArray[np.float64] | None = None,
    ) -> None:
        self.config = config
        self.n = int(pos.shape[0])
        self.substep_dt = config.dt / config.substeps
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.damping = config.damping
        space.collision_slop = config.collision_slop
        space.iterations = config.solver_iterations
        order: Sequence[int] = range(self.n)
        if self.n >= config.physics_hash_threshold:  # before any shape is added
            cell = HASH_CELL_RADII * config.robot_radius
            space.use_spatial_hash(cell, max(self.n, 1000))
            order = z_order(pos, cell).tolist()  # neighbours in memory: fewer cache misses
        self._add_walls(space)
        bodies: list[pymunk.Body | None] = [None] * self.n
        vel = np.zeros_like(pos) if vel is None else vel
        xy, v = pos.tolist(), vel.tolist()
        for r in order:
            body = pymunk.Body(config.robot_mass, float("inf"))
            body.position = tuple(xy[r])
            body.velocity = tuple(v[r])
            shape = pymunk.Circle(body, config.robot_radius)
            shape.elasticity = config.elasticity
            shape.friction = 0.0
            space.add(body, shape)
            bodies[r] = body
        self.bodies: list[pymunk.Body] = bodies  # type: ignore[assignment] # robot order
        self.space = space
        self._ids = np.array([b.id for b in self.bodies], dtype=np.uintp)
        self._id_order = np.argsort(self._ids)
        self._read_buf = pmb.Buffer()
        self._force_buf = pmb.Buffer()
        self._rows = np.zeros(0, dtype=np.intp)
        self._robot_rows = np.zeros(0, dtype=np.intp)
        self._robot_of_row = np.zeros(0, dtype=np.intp)
        self._row_of_robot = np.zeros(0, dtype=np.intp)
        self._row_ids = np.zeros(0, dtype=np.uintp)
        self._row_id_bytes = b""
        self._identity = False  # buffer rows 0..n-1 hold robots 0..n-1 (slices, no gathers)
        self._forces = np.zeros(0, dtype=np.float64)
        self._state = np.zeros((self.n, 4), dtype=np.float64)
        self.read()

    def _add_walls(self, space: pymunk.Space) -> None:
        half = self.config.arena_size / 2
        thick = max(self.config.arena_size, 1.0)  # thick walls: no tunnelling at any speed
        off = half + thick
        corners = [(-off, -off), (off, -off), (off, off), (-off, off)]
        for k in range(4):
            wall = pymunk.Segment(space.static_body, corners[k], corners[(k + 1) % 4], thick)
            wall.elasticity = self.config.elasticity
            wall.friction = 0.0
            space.add(wall)

    def _map_rows(self, ids: NDArray[np.uintp]) -> None:
        """Recompute row -> robot index (-1 for static/other bodies) from the BODY_ID column."""
        sorted_ids = self._ids[self._id_order]
        loc = np.clip(np.searchsorted(sorted_ids, ids), 0, self.n - 1)
        hit = sorted_ids[loc] == ids
        self._rows = np.where(hit, self._id_order[loc], -1)
        self._robot_rows = np.flatnonzero(self._rows >= 0)  # buffer rows holding robots
        self._robot_of_row = self._rows[self._robot_rows]  # ... and the robot in each
        self._row_of_robot = np.empty(self.n, dtype=np.intp)
        self._row_of_robot[self._robot_of_row] = self._robot_rows  # and back
        self._row_ids = ids.copy()
        self._row_id_bytes = ids.tobytes()
        ident = np.arange(self.n)
        self._identity = np.array_equal(self._robot_rows, ident) and np.array_equal(
            self._robot_of_row, ident
        )
        self._forces = np.zeros(2 * ids.shape[0], dtype=np.float64)
        self._force_buf.set_float_buf(self._forces)

    def read(self) -> NDArray[np.float64]:
        """Read every robot's state in one batched call.

        Returns:
            (n, 4) float64 array (x, y, vx, vy) in m and m/s; a view owned by the world,
            overwritten by the next ``read``.
        """
        buf = self._read_buf
        buf.clear()
        pmb.get_space_bodies(self.space, _READ_FIELDS, buf)
        id_buf = buf.int_buf()
        if bytes(id_buf) != self._row_id_bytes:  # bodies reordered (or first read): remap rows
            self._map_rows(np.frombuffer(id_buf, dtype=np.uintp))
        rows = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 4)
        if self._identity:
            self._state[:] = rows[: self.n]
        else:
            self._state[self._robot_of_row] = rows[self._robot_rows]
        return self._state

    def step(self, accel: NDArray[np.float64]) -> NDArray[np.float64]:
        """Apply ``mass * accel`` as a world-frame force on every substep and advance ``dt``.

        Args:
            accel: (n, 2) accelerations in m/s², held constant over the env step.

        Returns:
            (n, 4) state after the step, as :meth:`read`.
        """
        forces = self._forces.reshape(-1, 2)
        if self._identity:
            np.multiply(self.config.robot_mass, accel, out=forces[: self.n])
        else:
            forces[self._robot_rows] = self.config.robot_mass * accel[self._robot_of_row]
        return self.advance()

    def write_accel(self, accel: NDArray[np.float32], bound: float) -> bool:
        """Write ``mass * clip(accel, ±bound)`` for (n, 2) float32 m/s² ``accel`` into the
        force buffer (each robot's row, in one compiled pass); False, nothing written, if an
        entry is not finite. Then :meth:`advance` is :meth:`step` of the float64 widening."""
        forces = self._forces.reshape(-1, 2)
        return kernels_actions.forces_into_rows(
            accel, bound, self.config.robot_mass, forces, self._row_of_robot
        )

    def advance(self) -> NDArray[np.float64]:
        """Advance ``dt`` with the forces in the force buffer; return the state, as :meth:`read`."""
        space, buf, h, write, field = (
            self.space,
            self._force_buf,
            self.substep_dt,
            pmb.set_space_bodies,
            _FORCE,
        )
        for _ in range(self.config.substeps):
            # pymunk zeroes body forces after each step: rewrite them, in one batched call.
            write(space, field, buf)
            space.step(h)
        return self.read()
