"""``TrajectoryWindow``: a ParallelEnv wrapper that records sliding windows of joint states."""

from __future__ import annotations

from typing import Any, Final, Literal

import numpy as np
from gymnasium.utils import EzPickle
from numpy.typing import NDArray
from pettingzoo.utils import BaseParallelWrapper
from pettingzoo.utils.env import ParallelEnv
from typing_extensions import override

__all__ = ["TrajectoryWindow"]

F64 = NDArray[np.float64]


class TrajectoryWindow(BaseParallelWrapper[str, Any, Any], EzPickle):
    """Keep the last ``length`` joint states and ground-truth graphs of a swarm env.

    The wrapper reads ``env.unwrapped.joint_state()`` ((n, s) states) and
    ``env.unwrapped.adjacency()`` ((n, n) graph) after ``reset`` and after every ``step`` into
    preallocated ring buffers. Observations, actions, rewards and spaces pass through untouched,
    and the wrapper draws no randomness.

    Args:
        env: A ParallelEnv whose ``unwrapped`` has ``joint_state()`` and ``adjacency()``.
        length: d, the window length in env steps (int >= 1). The reset state counts as the
            first buffered state.
        target: ``"mean"``: the target graph is the mean of the ``length`` graphs in the window;
            ``"last"``: the graph at the newest state.
        state_dims: Which state columns go into the window (default positions x, y).
        infos: Also deliver the window through ``infos``, so that it leaves any vectorised env
            (SuperSuit, TorchRL, processes): once ``ready``, every agent's info dict of each
            ``step`` (and of ``reset`` when ``length == 1``) gets ``"window"``, the (n, d, s_id)
            states, and ``"graph"``, the (n, n) target graph, the same read-only arrays for
            every agent. Only agents that already have an info entry get one (never a dead
            agent), and the step that truncates the episode carries its final window, so an
            auto-resetting vector env does not lose it. Off by default: infos stay empty.

    Pickling goes through the constructor arguments (as the envs): a copy wraps a fresh copy
    of the env with an empty buffer.

    Example:
        >>> import envs
        >>> win = envs.TrajectoryWindow(envs.FlockingEnv(n_robots=5), length=3)
        >>> _ = win.reset(seed=0)
        >>> for _ in range(2):
        ...     _ = win.step(envs.FlockingPolicy()(win))
        >>> states, adj = win.window()
        >>> states.shape, adj.shape
        ((5, 3, 2), (5, 5))

    Version history:
        * v0: initial version.
    """

    def __init__(
        self,
        env: ParallelEnv[str, Any, Any],
        length: int = 10,
        *,
        target: Literal["mean", "last"] = "mean",
        state_dims: tuple[int, ...] = (0, 1),
        infos: bool = False,
    ) -> None:
        super().__init__(env)
        EzPickle.__init__(self, env, length, target=target, state_dims=state_dims, infos=infos)
        if not isinstance(infos, bool):
            raise ValueError(f"infos must be a bool, actual value: {infos!r}")
        if isinstance(length, bool) or not isinstance(length, int | np.integer) or length < 1:
            raise ValueError(f"length must be an int >= 1, actual value: {length!r}")
        if target not in ("mean", "last"):
            raise ValueError(f"target must be 'mean' or 'last', actual value: {target!r}")
        base = env.unwrapped
        if not (hasattr(base, "joint_state") and hasattr(base, "adjacency")):
            raise TypeError(
                f"env.unwrapped must provide joint_state() and adjacency(), got {type(base)!r}"
            )
        n = len(env.possible_agents)
        n_state = int(getattr(base, "state_dim", 4))
        dims = tuple(state_dims)
        if not dims or not all(
            isinstance(d, int | np.integer) and not isinstance(d, bool) and 0 <= d < n_state
            for d in dims
        ):
            raise ValueError(
                f"state_dims must be a non-empty tuple of indices in [0, {n_state}), "
                f"actual value: {state_dims!r}"
            )
        self.length: Final[int] = int(length)
        self.target: Final[str] = target
        self.state_dims: Final[tuple[int, ...]] = dims
        self._dims = np.asarray(dims, dtype=np.intp)
        self._states = np.zeros((self.length, n, len(dims)))  # ring buffer (d, n, s_id)
        self._graphs = np.zeros((self.length, n, n))  # ring buffer (d, n, n)
        self._count = 0  # states buffered since reset (saturates nowhere; ring uses modulo)
        self.infos: Final[bool] = infos

    @property
    def ready(self) -> bool:
        """True once ``length`` states have been buffered since the last reset."""
        return self._count >= self.length

    @property
    def n_buffered(self) -> int:
        """States currently in the buffer (at most ``length``)."""
        return min(self._count, self.length)

    def _push(self) -> None:
        base = self.env.unwrapped
        slot = self._count % self.length
        self._states[slot] = base.joint_state()[:, self._dims]
        self._graphs[slot] = base.adjacency()
        self._count += 1

    def window(self) -> tuple[F64, F64]:
        """The current window and its target graph, as copies.

        Returns:
            ``states`` (n, d, s_id) float64, oldest first, and ``adj`` (n, n) float64 target
            (mean over the window or last graph, per ``target``).

        Raises:
            RuntimeError: Fewer than ``length`` states are buffered.
        """
        if not self.ready:
            raise RuntimeError(
                f"window() needs {self.length} buffered states, only {self.n_buffered} "
                "buffered since reset"
            )
        order = (np.arange(self.length) + self._count) % self.length  # oldest first
        states = self._states[order].transpose(1, 0, 2).copy()
        if self.target == "mean":
            adj = self._graphs[order].mean(axis=0)  # same summation order as oldest-first
        else:
            adj = self._graphs[(self._count - 1) % self.length].copy()
        return states, adj

    def graphs(self) -> F64:
        """The ``length`` ground-truth graphs of the current window, oldest first, as a copy.

        Returns:
            (d, n, n) float64: ``graphs()[k]`` is the graph at the k-th state of ``window()``.

        Raises:
            RuntimeError: Fewer than ``length`` states are buffered.
        """
        if not self.ready:
            raise RuntimeError(
                f"graphs() needs {self.length} buffered states, only {self.n_buffered} "
                "buffered since reset"
            )
        order = (np.arange(self.length) + self._count) % self.length
        return self._graphs[order]

    @override
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, infos = self.env.reset(seed=seed, options=options)
        n = self.env.unwrapped.joint_state().shape[0]
        if n != self._states.shape[1]:  # a team size per episode (envs.TeamSizes)
            self._states = np.zeros((self.length, n, len(self.state_dims)))
            self._graphs = np.zeros((self.length, n, n))
        self._count = 0
        self._push()
        if self.infos:
            self._add_window(infos)
        return obs, infos

    @override
    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        self._push()
        if self.infos:
            self._add_window(infos)
        return obs, rewards, terms, truncs, infos

    def _add_window(self, infos: dict[str, Any]) -> None:
        """Put the current window into each agent's info dict in place (once ready)."""
        if not self.ready or not infos:
            return
        states, adj = self.window()
        states.flags.writeable = adj.flags.writeable = False
        for agent, info in infos.items():
            if isinstance(info, dict):
                info["window"], info["graph"] = states, adj
            else:  # None or another non-dict value: replaced by a dict
                infos[agent] = {"window": states, "graph": adj}
