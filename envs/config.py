"""Frozen configuration dataclasses for the swarm environments.

Every field carries its unit in its docstring. Validation happens in ``__post_init__`` and
raises ``ValueError`` naming the field and the value received, so a bad override or a bad
``reset(options=...)`` value fails loudly.

Numbers follow the one rule of :mod:`envs.numbers`: a float field takes any real number,
Python or numpy, and stores a Python ``float``; an int field takes any integral number and
stores an ``int``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, TypeVar

from envs.numbers import finite as _finite
from envs.numbers import normalise_numbers as _normalise_numbers
from envs.numbers import require as _check

__all__ = [
    "JAMMING_COVERAGE",
    "SPAWN_GAP",
    "FlockingConfig",
    "FormationConfig",
    "SwarmConfig",
    "check_fits",
    "make_config",
    "spawn_coverage",
]

_C = TypeVar("_C", bound="SwarmConfig")


@dataclass(frozen=True)
class SwarmConfig:
    """World and robot parameters shared by every swarm task."""

    dt: float = 0.04
    """Seconds of simulated time per env step (the paper's Euler step)."""
    substeps: int = 8
    """Physics substeps per env step; each substep lasts ``dt / substeps`` seconds (constant)."""
    robot_radius: float = 0.05
    """Radius of each circular robot body, in metres (small: close to the paper's point masses)."""
    robot_mass: float = 1.0
    """Mass of each robot, in kg. An action (acceleration) becomes the force ``mass * action``."""
    arena_size: float = 12.0
    """Side of the square arena centred on the origin, in metres (walls sit on its border)."""
    max_accel: float = 20.0
    """Bound of the action Box per axis, in m/s²; actions outside it are clipped."""
    max_speed_obs: float = 10.0
    """Bound of velocity entries in observations and state, in m/s (values are clipped)."""
    n_neighbors: int = 6
    """K: neighbour slots per observation (the K nearest graph neighbours, masked)."""
    elasticity: float = 0.2
    """Restitution of robot-robot and robot-wall contacts, in [0, 1]."""
    damping: float = 1.0
    """pymunk space damping: fraction of velocity kept per second (1.0 = no drag)."""
    process_noise_std: float = 0.0
    """Std of i.i.d. Gaussian acceleration noise added per robot and axis each step, in m/s²."""
    solver_iterations: int = 10
    """pymunk contact-solver iterations per substep (pymunk default)."""
    collision_slop: float = 0.001
    """pymunk allowed overlap between shapes, in metres (pymunk's default 0.1 m is far too big)."""
    physics_hash_threshold: int = 5000
    """From this many robots pymunk finds contacts with a spatial hash (cells of 6 robot radii)
    instead of its bounding-box tree: 0.55x the physics time at n = 10^4, 0.83x at 5000, even
    at 3000, slower below. Same dynamics, not the same bits: the contact order differs."""
    link_drop_prob: float = 0.0
    """Probability, in [0, 1], that each communication link is down in a given env step (i.i.d.)."""

    def __post_init__(self) -> None:
        """Validate every field; raises ValueError naming the field and value."""
        _normalise_numbers(self)
        _check(_finite(self.dt) and self.dt > 0, "dt", self.dt, "a finite float > 0")
        _check(
            isinstance(self.substeps, int) and self.substeps >= 1,
            "substeps",
            self.substeps,
            "an int >= 1",
        )
        for name in ("robot_radius", "robot_mass", "arena_size", "max_accel", "max_speed_obs"):
            value = getattr(self, name)
            _check(_finite(value) and value > 0, name, value, "a finite float > 0")
        _check(
            isinstance(self.n_neighbors, int) and self.n_neighbors >= 1,
            "n_neighbors",
            self.n_neighbors,
            "an int >= 1",
        )
        _check(
            isinstance(self.solver_iterations, int) and self.solver_iterations >= 1,
            "solver_iterations",
            self.solver_iterations,
            "an int >= 1",
        )
        _check(
            isinstance(self.physics_hash_threshold, int)
            and not isinstance(self.physics_hash_threshold, bool)
            and self.physics_hash_threshold >= 0,
            "physics_hash_threshold",
            self.physics_hash_threshold,
            "an int >= 0",
        )
        for name in ("elasticity", "damping", "link_drop_prob"):
            value = getattr(self, name)
            _check(_finite(value) and 0 <= value <= 1, name, value, "in [0, 1]")
        for name in ("process_noise_std", "collision_slop"):
            value = getattr(self, name)
            _check(_finite(value) and value >= 0, name, value, "a finite float >= 0")
        _check(
            self.arena_size > 4 * self.robot_radius,
            "arena_size",
            self.arena_size,
            f"> 4 * robot_radius = {4 * self.robot_radius}",
        )

    def _check_spawn(self, spawn_size: float) -> None:
        limit = self.arena_size - 2 * self.robot_radius
        _check(
            _finite(spawn_size) and 0 < spawn_size <= limit,
            "spawn_size",
            spawn_size,
            f"in (0, arena_size - 2 * robot_radius = {limit}]",
        )


@dataclass(frozen=True)
class FlockingConfig(SwarmConfig):
    """Olfati-Saber flocking with the paper's appendix parameters (Sebastián et al. 2023)."""

    desired_distance: float = 0.7
    """d: desired inter-robot distance of the α-lattice, in metres."""
    comm_radius: float = 1.2
    """r: communication (interaction) radius, in metres."""
    epsilon: float = 0.1
    """ε of the σ-norm ``(sqrt(1 + ε‖z‖²) − 1) / ε`` (1/m)."""
    a: float = 5.0
    """a of the action function φ (uneven sigmoid), in m/s²."""
    b: float = 5.0
    """b of the action function φ, in m/s²."""
    h: float = 0.2
    """h of the bump function ρ_h, in [0, 1)."""
    c1: float = 0.4
    """Navigation position gain towards the flock target, in 1/s²."""
    c2: float = 0.8
    """Navigation velocity gain (damping towards the target velocity 0), in 1/s."""
    spawn_size: float = 5.0
    """Side of the square, centred on the origin, where robots spawn uniformly, in metres."""
    target: tuple[float, float] = (0.0, 0.0)
    """Flock target position (x, y) of the navigation feedback, in metres."""
    initial_speed: float = 0.0
    """Initial velocities are uniform in [−v, v]² with v = this, in m/s (0: at rest, the paper)."""
    spatial_index_threshold: int = 300
    """Above this many robots the neighbour search uses a cell list instead of all pairs."""

    def __post_init__(self) -> None:
        """Validate the flocking fields on top of the shared ones."""
        super().__post_init__()
        for name in ("comm_radius", "desired_distance", "epsilon"):
            value = getattr(self, name)
            _check(_finite(value) and value > 0, name, value, "a finite float > 0")
        _check(
            self.desired_distance < self.comm_radius,
            "desired_distance",
            self.desired_distance,
            f"< comm_radius = {self.comm_radius}",
        )
        for name in ("a", "b", "c1", "c2", "initial_speed"):
            value = getattr(self, name)
            _check(_finite(value) and value >= 0, name, value, "a finite float >= 0")
        _check(_finite(self.h) and 0 <= self.h < 1, "h", self.h, "in [0, 1)")
        threshold = self.spatial_index_threshold
        _check(
            isinstance(threshold, int) and not isinstance(threshold, bool) and threshold >= 0,
            "spatial_index_threshold",
            threshold,
            "an int >= 0",
        )
        self._check_spawn(self.spawn_size)
        _check(
            len(self.target) == 2 and all(_finite(v) for v in self.target),
            "target",
            self.target,
            "a pair of finite floats",
        )


@dataclass(frozen=True)
class FormationConfig(SwarmConfig):
    """Consensus formation on an Erdős–Rényi graph, driven by process noise (an OU process)."""

    p: float = 0.2
    """Edge probability of the Erdős–Rényi graph G(n, p) drawn at each reset."""
    stiffness: float = 1.0
    """k_p: consensus gain on neighbours' relative formation errors, in 1/s²."""
    damping_gain: float = 2.0
    """k_d: velocity damping gain of the formation controller, in 1/s."""
    anchor_gain: float = 0.5
    """ε_a: pull of each robot to its own slot, relative to k_p (fixes the consensus mode)."""
    formation_radius: float = 0.0
    """Radius of the target circle, in metres; 0 puts every slot at the origin (paper's model)."""
    spawn_size: float = 3.0
    """Side of the square, centred on the origin, where robots spawn uniformly, in metres."""
    process_noise_std: float = 4.0
    """Std of the Gaussian acceleration noise per robot, axis and step, in m/s²."""

    def __post_init__(self) -> None:
        """Validate the formation fields on top of the shared ones."""
        super().__post_init__()
        _check(_finite(self.p) and 0 <= self.p <= 1, "p", self.p, "in [0, 1]")
        for name in ("stiffness", "damping_gain", "anchor_gain", "formation_radius"):
            value = getattr(self, name)
            _check(_finite(value) and value >= 0, name, value, "a finite float >= 0")
        limit = self.arena_size / 2 - 2 * self.robot_radius
        _check(
            self.formation_radius <= limit,
            "formation_radius",
            self.formation_radius,
            f"<= arena_size / 2 - 2 * robot_radius = {limit}",
        )
        self._check_spawn(self.spawn_size)


def make_config(cls: type[_C], overrides: dict[str, Any]) -> _C:
    """Build ``cls(**overrides)``, raising TypeError that names any unknown key.

    Args:
        cls: The config dataclass.
        overrides: Field values; every key must be a field of ``cls``.

    Returns:
        The validated frozen config.
    """
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise TypeError(f"unknown {cls.__name__} field(s): {', '.join(unknown)}")
    return cls(**overrides)


SPAWN_GAP = 2.2
"""Robots spawn at least this many robot radii apart (centre to centre)."""
JAMMING_COVERAGE = 0.547
"""The fraction of a plane that random non-overlapping placement of disks can cover at most
(random sequential adsorption jams there; Feder 1980): a denser spawn cannot be drawn."""


def spawn_coverage(n_robots: int, side: float, min_dist: float) -> float:
    """Fraction of a ``side``-wide square (grown by ``min_dist``: centres reach its edges)
    that ``n_robots`` disks of diameter ``min_dist`` cover."""
    return n_robots * math.pi * (min_dist / 2) ** 2 / (side + min_dist) ** 2


def check_fits(n_robots: int, cfg: SwarmConfig) -> None:
    """Refuse a team that cannot spawn even in the largest square the arena allows.

    Raises:
        ValueError: naming ``n_robots`` and the most robots that could fit.
    """
    side, gap = cfg.arena_size - 2 * cfg.robot_radius, SPAWN_GAP * cfg.robot_radius
    if spawn_coverage(n_robots, side, gap) > JAMMING_COVERAGE:
        most = int(JAMMING_COVERAGE / spawn_coverage(1, side, gap))
        raise ValueError(
            f"n_robots must fit the arena, got {n_robots}: at most about {most} robots of "
            f"radius {cfg.robot_radius} m can spawn {gap:.3g} m apart in an arena of "
            f"{cfg.arena_size} m (raise arena_size or lower robot_radius)"
        )
