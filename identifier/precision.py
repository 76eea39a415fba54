"""Second-order encoder block: a spectral precision estimate of the interaction graph.

The identifier's first-order path only sees feature *distances*, which on the formation model
``x ~ N(0, L⁺ + σI)`` carry the resistance distance, not the edges (Kalofolias on raw positions
tops out near AUROC 0.98). The edges are in the precision: the centred covariance is
``C = L⁺ + σ(I − J/n)`` on the robots' relative modes, and ``C⁺ = L(I + σL)⁻¹`` when the graph is
connected. When it is not, every extra connected component adds a mode of variance exactly σ
(the same as the team's mean mode) whose 1/σ weight swamps the precision and flips the signs of
the partial correlations (why partial correlation fails at n = 10). This block finds those modes
by their eigenvalue — the leading run of eigenvalues within sampling noise of σ̂, the variance of
the team's mean — and drops them before inverting.
"""

from __future__ import annotations

import torch

from identifier.edges import offdiag_mask


@torch.no_grad()
def spectral_precision(states: torch.Tensor, *, null_threshold: float = 8.0) -> torch.Tensor:
    """Precision-based edge scores ``q_ij = −L̂_ij`` of a batch of windows.

    Steps (per window, all axes pooled as samples): remove each robot's mean over the window;
    σ̂ = n · (variance of the team's mean signal), the variance of the constant mode; eigen-
    decompose the robot-centred covariance C (n × n); mode j ≥ 2 in increasing eigenvalue order
    is a null mode (another connected component) while every mode before it is one and
    ``|μ_j − σ̂| < null_threshold · σ̂ · √(j / (d·s))`` (the spread of j sample eigenvalues of a
    σ-degenerate block from d·s samples); ``L̂ = Σ_{non-null j} u_j u_jᵀ / μ_j``. Modes with
    μ_j ≤ 10⁻¹⁰·max μ (rank deficiency: d·s < n) are dropped as well. For connected graphs and
    d → ∞ this is ``L(I + σL)⁻¹`` exactly (off-diagonals ≈ −w_ij).

    Permutation-equivariant, translation-invariant, no parameters, no gradient (the block is
    a fixed statistic of the input; the learned parts act on its output). It abstains (all
    scores 0) when every mode passes the null-mode test: on short windows (d·s not much larger
    than n; a 10-step flocking window) and where the graph's modes are within sampling noise of
    σ̂ (1/λ_max + σ ≈ σ: very dense graphs, large σ, few samples).

    Args:
        states: (B, n, d, s) windows (formation errors or positions, metres).
        null_threshold: width of the null-mode test in units of the sampling spread.

    Returns:
        (B, n, n) float64 scores in 1/m², symmetric, zero diagonal; large for edges.
    """
    x = states.double()
    x = x - x.mean(dim=2, keepdim=True)
    _, n, d, s = x.shape
    mean = x.mean(dim=1, keepdim=True)  # (B, 1, d, s)
    sigma = n * mean.pow(2).flatten(start_dim=1).mean(dim=-1, keepdim=True)  # (B, 1)
    flat = (x - mean).flatten(start_dim=2)  # (B, n, d·s)
    cov = flat @ flat.transpose(1, 2) / flat.shape[-1]
    mu, vec = torch.linalg.eigh(cov)  # mu[:, 0] ≈ 0: the constant direction, removed above
    mu = torch.cat((sigma, mu[:, 1:]), dim=1)
    j = torch.arange(1, n + 1, dtype=mu.dtype, device=mu.device)
    spread = null_threshold * sigma * torch.sqrt(j / (d * s))
    inside = (mu - sigma).abs() < spread
    inside[:, 0] = True
    null = torch.cumprod(inside.to(mu.dtype), dim=-1) > 0
    tiny = mu <= 1e-10 * mu.amax(dim=-1, keepdim=True)
    keep = ~(null | tiny)
    inv = torch.where(keep, 1.0 / torch.where(keep, mu, torch.ones_like(mu)), torch.zeros_like(mu))
    prec = (vec * inv.unsqueeze(1)) @ vec.transpose(1, 2)
    prec = 0.5 * (prec + prec.transpose(1, 2))
    return -prec * offdiag_mask(n, dtype=prec.dtype, device=prec.device)


def normalized_scores(scores: torch.Tensor) -> torch.Tensor:
    """Unit-free precision scores: ``q / s`` with s the mean of the ⌈n/2⌉ largest pair scores.

    The result does not depend on the units of the trajectories (metres, centimetres, a
    controller's noise level). With binary weights and at least ⌈n/2⌉ edges the strongest pairs
    are edges, so normalised edges sit near 1 and non-edges near 0; a sparser graph's scale
    averages in non-edges, which puts its edges above 1 (n = 20 with 2 edges: about 4.6).

    Args:
        scores: (B, n, n) symmetric scores with zero diagonal (:func:`spectral_precision`).

    Returns:
        (B, n, n) scores divided by each window's scale (scale floored at the dtype's tiny).
    """
    n = scores.shape[-1]
    i, j = torch.triu_indices(n, n, offset=1, device=scores.device)
    pairs = scores[:, i, j]  # (B, n(n-1)/2)
    top = torch.topk(pairs, k=max(1, (n + 1) // 2), dim=-1).values
    scale = top.mean(dim=-1).clamp_min(torch.finfo(scores.dtype).tiny)
    return scores / scale[:, None, None]
