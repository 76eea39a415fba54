"""GraphIdentifier: the self-attention encoder followed by the unrolled Algorithm 1."""

from __future__ import annotations

import copy
import dataclasses
import os
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from identifier.config import IdentifierConfig
from identifier.edges import check_finite
from identifier.encoder import TrajectoryEncoder
from identifier.motion_encoder import MotionEncoder
from identifier.pair_calibration import calibrate_upper, native_ready
from identifier.precision import normalized_scores, spectral_precision
from identifier.solver import SolverState, solve_graph
from identifier.solver_knn import solve_graph_knn, to_dense


@dataclass(frozen=True)
class Identification:
    """Result of :meth:`GraphIdentifier.identify` for a batch.

    Attributes:
        adj: (B, n, n) identified weighted adjacency (after the calibration, if any).
        alpha: (B,) the encoder's α.
        beta: (B,) the encoder's β.
        solver_state: the solver's final :class:`SolverState` (detached), for warm starts.
        solver_adj: (B, n, n) the solver's raw weights before calibration.
        logits: (B, n, n) the motion encoder's pair logits (large for edges), or None for the
            first-order encoder.
    """

    adj: torch.Tensor
    alpha: torch.Tensor
    beta: torch.Tensor
    solver_state: SolverState
    solver_adj: torch.Tensor
    logits: torch.Tensor | None = None


class MonotoneCalibration(nn.Module):
    """Learned monotone map φ from solver weights to edge weights, φ(0) = 0, φ < 1.

    ``φ(w) = Σ_k π_k [σ(a_k w − c_k) − σ(−c_k)] / (1 − σ(−c_k))`` with π = softmax, a_k > 0.
    Applied elementwise, so it keeps symmetry, zeros and permutation equivariance.
    """

    def __init__(self, components: int) -> None:
        super().__init__()
        self.logit_mix = nn.Parameter(torch.zeros(components))
        slopes = torch.logspace(0.0, 1.5, components)  # 1 … 31.6
        self.raw_slope = nn.Parameter(torch.log(torch.expm1(slopes)))
        self.offset = nn.Parameter(torch.full((components,), 3.0))

    def forward(self, w: torch.Tensor) -> torch.Tensor:
        """(...,) non-negative weights -> (...,) calibrated weights in [0, 1)."""
        a = F.softplus(self.raw_slope)
        c = self.offset
        base = torch.sigmoid(-c)
        terms = (torch.sigmoid(a * w.unsqueeze(-1) - c) - base) / (1.0 - base)
        return (terms * torch.softmax(self.logit_mix, dim=0)).sum(-1)


class PairwiseCalibration(nn.Module):
    """Learned map φ(w, y) from a pair's solver weight w and feature distance y to its weight.

    ``φ = σ(a·log(w + ε) + c + MLP(log(w + ε), log y))``, a tanh MLP [2, h, h, 1] whose last
    layer starts at zero (so φ starts monotone in w alone); the diagonal is forced to 0. y is
    the encoder's feature distance (squared metres at initialisation: absolute scale matters,
    since flocking interactions have a fixed range).
    Applied to every pair alike, so it keeps symmetry and permutation equivariance; values in
    (0, 1) off the diagonal (not exactly 0: φ(0, y) > 0, so an edge the solver cut can return).
    """

    def __init__(self, hidden: int = 16, eps: float = 1e-3) -> None:
        super().__init__()
        self.eps = eps
        self.net = nn.Sequential(
            nn.Linear(2, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh()
        )
        self.out = nn.Linear(hidden, 1)
        # Start as σ(a·log(w + ε) + c): monotone in w, ignoring y, near the solver's weights.
        self.slope = nn.Parameter(torch.tensor(1.0))
        self.bias = nn.Parameter(torch.tensor(0.0))
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(
        self, w: torch.Tensor, y: torch.Tensor, extra: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(B, n, n) solver weights and feature distances -> (B, n, n) weights in [0, 1).

        ``extra``: an optional (B, n, n) term added inside the sigmoid (the motion encoder's
        weight head r_ij); it takes the module form.

        Symmetric CPU inputs (the solver's and the encoder's always are symmetric) take
        :func:`identifier.pair_calibration.calibrate_upper`: the same map on the pairs i < j
        only, in native code; any other input the module form :meth:`full`.
        """
        if extra is not None:
            return self.full(w, y, extra)
        if native_ready(w, y, self.out.weight.shape[-1]):
            lin1, lin2 = self.net[0], self.net[2]
            assert isinstance(lin1, nn.Linear) and isinstance(lin2, nn.Linear)
            params = (lin1.weight, lin1.bias, lin2.weight, lin2.bias, self.out.weight,
                      self.out.bias, self.slope, self.bias)  # fmt: skip
            return calibrate_upper(w, y, self.eps, params)
        return self.full(w, y)

    def full(
        self, w: torch.Tensor, y: torch.Tensor, extra: torch.Tensor | None = None
    ) -> torch.Tensor:
        """:meth:`forward` on every ordered pair, as plain modules (any (..., n, n) input)."""
        n = w.shape[-1]
        off = 1.0 - torch.eye(n, dtype=w.dtype, device=w.device)
        u = torch.log(w.clamp_min(0.0) + self.eps)
        v = torch.log(y.clamp_min(torch.finfo(y.dtype).tiny)) * off
        z = self.slope * u + self.bias + self.out(self.net(torch.stack((u, v), dim=-1))).squeeze(-1)
        if extra is not None:
            z = z + extra
        return torch.sigmoid(z) * off


def standardize(x: torch.Tensor) -> torch.Tensor:
    """(B, n, d, s) windows, each centred on its mean state and divided by its RMS deviation
    from it (over robots, steps and axes): unit-free, bounded by √(n·d·s), and 0 (not inf)
    for a window where nothing moves and every robot stands at the same point."""
    dev = x - x.mean(dim=(1, 2), keepdim=True)
    rms = dev.pow(2).mean(dim=(1, 2, 3), keepdim=True).sqrt()
    return dev / rms.clamp_min(torch.finfo(x.dtype).tiny)


class GraphIdentifier(nn.Module):
    """Identify the interaction graph of a robot team from a window of its trajectories.

    Any n, any batch size; permutation-equivariant (permuting robots permutes the output).
    With ``config.features.precision`` the solver's distances are also scaled by the
    second-order spectral-precision block (:mod:`identifier.precision`); with
    ``config.features.standardize`` each window is first divided by its RMS deviation, so the
    output does not depend on units.

    Example:
        >>> model = GraphIdentifier()
        >>> adj = model(torch.randn(4, 30, 10, 2))  # (B, n, d, s) -> (B, n, n)
    """

    def __init__(self, config: IdentifierConfig | None = None) -> None:
        super().__init__()
        self.config = config or IdentifierConfig()
        if not isinstance(self.config, IdentifierConfig):
            raise ValueError(f"config must be an IdentifierConfig, got {self.config!r}")
        enc, feat, cal = self.config.encoder, self.config.features, self.config.calibration
        self.encoder: TrajectoryEncoder | MotionEncoder
        if enc.kind == "motion":
            self.encoder = MotionEncoder(enc.motion, enc.head_layers, enc.head_scale)
        else:
            self.encoder = TrajectoryEncoder(enc)
        self.raw_power: nn.Parameter | None = None
        if feat.distance_power is not None:
            p = torch.tensor(feat.distance_power - 1.0)
            self.raw_power = nn.Parameter(torch.log(torch.expm1(p)))
        self.raw_precision_gain: nn.Parameter | None = None
        self.raw_precision_scale: nn.Parameter | None = None
        if feat.precision:
            # κ = softplus(raw) starts at 4 (edges ~e⁻⁴ closer), q₀ = softplus(raw) at 0.5.
            self.raw_precision_gain = nn.Parameter(torch.log(torch.expm1(torch.tensor(4.0))))
            self.raw_precision_scale = nn.Parameter(torch.log(torch.expm1(torch.tensor(0.5))))
        self.calibration: MonotoneCalibration | None = None
        self.pairwise: PairwiseCalibration | None = None
        if cal.kind == "pairwise":
            self.pairwise = PairwiseCalibration()
        elif cal.components > 0:
            self.calibration = MonotoneCalibration(cal.components)

    @property
    def distance_power(self) -> torch.Tensor | None:
        """The learned exponent p > 1 of ``Y ↦ Y^p`` (None when disabled)."""
        return None if self.raw_power is None else 1.0 + F.softplus(self.raw_power)

    def _check(self, states: torch.Tensor) -> torch.Tensor:
        if not isinstance(states, torch.Tensor) or states.dim() != 4:
            shape = tuple(states.shape) if isinstance(states, torch.Tensor) else type(states)
            raise ValueError(f"states must be a (B, n, d, s) tensor, got {shape}")
        if states.shape[-1] != self.config.state_dim:
            raise ValueError(
                f"states must have s = {self.config.state_dim} state dims, got {states.shape[-1]}"
            )
        if states.shape[0] == 0:
            raise ValueError(
                f"states must hold at least one window, got B = 0 {tuple(states.shape)}"
            )
        if states.shape[1] < 2:
            raise ValueError(f"states must hold at least 2 robots, got n = {states.shape[1]}")
        if self.config.encoder.kind == "motion" and states.shape[2] < 3:
            raise ValueError(
                f"states must hold at least 3 frames for the motion encoder, got d = "
                f"{states.shape[2]}"
            )
        if states.is_complex() or states.dtype == torch.bool:  # a cast would drop or invent data
            raise ValueError(f"states must be a real (int or float) tensor, got {states.dtype}")
        check_finite(states, "states")
        return states.to(next(self.parameters()).dtype)

    def _precision_factor(self, x: torch.Tensor, dtype: torch.dtype) -> torch.Tensor | None:
        """(B, n, n) ``exp(−κ·tanh(q̃/q₀))`` from the normalised precision scores q̃, or None."""
        if self.raw_precision_gain is None or self.raw_precision_scale is None:
            return None
        thr = self.config.features.precision_null_threshold
        q = normalized_scores(spectral_precision(x, null_threshold=thr))
        gain = F.softplus(self.raw_precision_gain)
        scale = F.softplus(self.raw_precision_scale)
        return torch.exp(-gain * torch.tanh(q.to(dtype) / scale))

    def identify(self, states: torch.Tensor, *, state: SolverState | None = None) -> Identification:
        """Identify graphs, returning α, β and the solver state as well.

        Args:
            states: (B, n, d, s) trajectories in physical units (metres).
            state: optional solver warm start (e.g. the previous window's ``solver_state``);
                its momentum is restarted because the problem has changed.

        Returns:
            An :class:`Identification`.
        """
        x = self._check(states)
        logits = extra = None
        if isinstance(self.encoder, MotionEncoder):
            # the caller's states too: the fixed statistics are computed in float64 from them
            feat_dist, alpha, beta, logits, extra = self.encoder(x, exact=states)
        else:
            if self.config.features.standardize:
                x = standardize(x)
            _, feat_dist, alpha, beta = self.encoder(x)
        dist = feat_dist
        power = self.distance_power
        if power is not None:
            dist = dist.clamp_min(torch.finfo(dist.dtype).tiny) ** power
        factor = self._precision_factor(x, dist.dtype)
        if factor is not None:  # after the power, so κ alone sets the precision's leverage
            dist = dist * factor
            feat_dist = feat_dist * factor
        solver_adj, sstate = self._solve(
            dist, alpha, beta, None if state is None else state.restart()
        )
        if self.pairwise is not None:
            adj = self.pairwise(solver_adj, feat_dist, extra)
        elif self.calibration is not None:
            adj = self.calibration(solver_adj)
        else:
            adj = solver_adj
        return Identification(adj, alpha, beta, sstate, solver_adj, logits)

    def _solve(
        self, dist: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor, start: SolverState | None
    ) -> tuple[torch.Tensor, SolverState]:
        """Algorithm 1 on the (B, n, n) distances: the full solver or its kNN twin."""
        cfg = self.config.solver
        if cfg.knn is not None and cfg.knn < dist.shape[-1] - 1:
            graph = solve_graph_knn(
                dist=dist, k_prime=cfg.knn, alpha=alpha, beta=beta, iterations=cfg.iterations,
                tol=cfg.tol, state=start, grad_iterations=cfg.grad_iterations, method=cfg.method,
            )  # fmt: skip
            return to_dense(graph), graph.state
        return solve_graph(
            dist, alpha, beta, iterations=cfg.iterations, tol=cfg.tol, state=start,
            grad_iterations=cfg.grad_iterations, method=cfg.method, return_state=True,
        )  # fmt: skip

    def with_solver(self, *, iterations: int) -> GraphIdentifier:
        """A view of this model (sharing its parameters and buffers) whose solver runs at most
        ``iterations`` iterations; this model is left unchanged."""
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ValueError(f"iterations must be an int >= 1, got {iterations!r}")
        view = copy.copy(self)
        solver = dataclasses.replace(self.config.solver, iterations=iterations)
        view.config = dataclasses.replace(self.config, solver=solver)
        return view

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """(B, n, d, s) trajectories -> (B, n, n) weighted adjacency (symmetric, zero diagonal)."""
        return self.identify(states).adj

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike[str]) -> GraphIdentifier:
        """Build a model from a file written by :func:`identifier.checkpoint.save_checkpoint`."""
        from identifier.checkpoint import load_checkpoint

        ckpt = load_checkpoint(path)
        config = IdentifierConfig.from_dict(
            dict(ckpt["identifier_config"]), source=f"checkpoint {path}"
        )
        model = cls(config)
        model.load_state_dict(ckpt["model"])
        return model
