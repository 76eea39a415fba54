"""Identification metrics, batched: (B, n, n) predictions and targets -> (B,)."""

from __future__ import annotations

import math
import numbers

import torch

from identifier.edges import as_batched, edge_vector


def _pairs(adj_hat: torch.Tensor, adj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, bool]:
    a, squeeze = as_batched(adj_hat, "adj_hat")
    b, _ = as_batched(adj, "adj")
    if a.shape != b.shape:
        raise ValueError(f"adj_hat {tuple(a.shape)} and adj {tuple(b.shape)} differ")
    return edge_vector(a), edge_vector(b), squeeze


def _threshold(name: str, value: object) -> float:
    """A finite real threshold (Python, numpy or a 0-d real tensor); ValueError otherwise."""
    if isinstance(value, torch.Tensor) and value.dim() == 0 and not value.is_complex():
        value = value.item() if value.dtype != torch.bool else value
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (ok and math.isfinite(value)):  # type: ignore[arg-type]
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def _out(x: torch.Tensor, squeeze: bool) -> torch.Tensor:
    return x.squeeze(0) if squeeze else x


def mae(adj_hat: torch.Tensor, adj: torch.Tensor) -> torch.Tensor:
    """The paper's MAE ``(1/n²) Σ_ij |Ŵ_ij − W_ij|`` (all ordered pairs, diagonal included)."""
    a, squeeze = as_batched(adj_hat, "adj_hat")
    b, _ = as_batched(adj, "adj")
    n = a.shape[-1]
    return _out((a - b).abs().sum((-1, -2)) / (n * n), squeeze)


def l1_sum(adj_hat: torch.Tensor, adj: torch.Tensor) -> torch.Tensor:
    """``Σ_{i<j} |ŵ_ij − w_ij|`` (what the authors' result files call "MSE")."""
    w_hat, w, squeeze = _pairs(adj_hat, adj)
    return _out((w_hat - w).abs().sum(-1), squeeze)


def _f1(pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
    tp = (pred & true).sum(-1)
    den = (pred.sum(-1) + true.sum(-1)).double()  # 2·tp + fp + fn, an exact integer
    return torch.where(den > 0, 2 * tp.double() / den.clamp_min(1), torch.ones_like(den))


def f1(
    adj_hat: torch.Tensor,
    adj: torch.Tensor,
    threshold: float = 0.5,
    true_threshold: float | None = None,
) -> torch.Tensor:
    """Edge F1 over pairs i < j: predicted edge ``ŵ > threshold``, true edge
    ``w > true_threshold`` (default: the same threshold). Both graphs empty gives 1."""
    threshold = _threshold("threshold", threshold)
    t_true = threshold if true_threshold is None else _threshold("true_threshold", true_threshold)
    w_hat, w, squeeze = _pairs(adj_hat, adj)
    return _out(_f1(w_hat > threshold, w > t_true), squeeze)


def f1_at_k(adj_hat: torch.Tensor, adj: torch.Tensor, true_threshold: float = 0.0) -> torch.Tensor:
    """F1@|E|: predict the |E| highest-scoring pairs, |E| = number of true edges
    (``w > true_threshold``); ties at the cut are broken by pair order (stable sort)."""
    true_threshold = _threshold("true_threshold", true_threshold)
    w_hat, w, squeeze = _pairs(adj_hat, adj)
    true = w > true_threshold
    k = true.sum(-1)  # (B,)
    order = torch.argsort(w_hat, dim=-1, descending=True, stable=True)
    ranks = torch.empty_like(order)
    ranks.scatter_(-1, order, torch.arange(w.shape[-1], device=w.device).expand_as(order))
    pred = ranks < k.unsqueeze(-1)
    return _out(_f1(pred, true), squeeze)


def _tie_ranks(x: torch.Tensor) -> torch.Tensor:
    """Average (1-based) ranks along the last axis, ties sharing their mean rank."""
    m = x.shape[-1]
    sorted_x, order = torch.sort(x, dim=-1, stable=True)
    pos = torch.arange(1, m + 1, dtype=torch.float64, device=x.device).expand(x.shape).clone()
    new_group = torch.ones_like(sorted_x, dtype=torch.bool)
    new_group[..., 1:] = sorted_x[..., 1:] != sorted_x[..., :-1]
    gid = new_group.long().cumsum(-1) - 1  # group id in sorted order
    sums = torch.zeros_like(pos).scatter_add_(-1, gid, pos)
    cnts = torch.zeros_like(pos).scatter_add_(-1, gid, torch.ones_like(pos))
    avg_sorted = (sums / cnts.clamp_min(1)).gather(-1, gid)
    return torch.empty_like(avg_sorted).scatter_(-1, order, avg_sorted)


def auroc(adj_hat: torch.Tensor, adj: torch.Tensor, true_threshold: float = 0.0) -> torch.Tensor:
    """Area under the ROC curve of scores ŵ for edges ``w > true_threshold`` over pairs i < j
    (Mann–Whitney with average ranks, so ties count ½). NaN if a class is empty."""
    true_threshold = _threshold("true_threshold", true_threshold)
    w_hat, w, squeeze = _pairs(adj_hat, adj)
    true = w > true_threshold
    ranks = _tie_ranks(w_hat.double())
    n_pos = true.sum(-1).double()
    n_neg = (~true).sum(-1).double()
    u = (ranks * true).sum(-1) - n_pos * (n_pos + 1) / 2
    return _out(u / (n_pos * n_neg), squeeze)


def auprc(adj_hat: torch.Tensor, adj: torch.Tensor, true_threshold: float = 0.0) -> torch.Tensor:
    """Average precision ``Σ_k (R_k − R_{k−1}) P_k`` over distinct score thresholds (tied scores
    enter together, as scikit-learn's average_precision_score). NaN if there is no true edge."""
    true_threshold = _threshold("true_threshold", true_threshold)
    w_hat, w, squeeze = _pairs(adj_hat, adj)
    true = (w > true_threshold).double()
    s, order = torch.sort(w_hat.double(), dim=-1, descending=True, stable=True)
    t = true.gather(-1, order)
    tp = t.cumsum(-1)
    cnt = torch.arange(1, s.shape[-1] + 1, dtype=torch.float64, device=s.device).expand_as(s)
    last = torch.ones_like(s, dtype=torch.bool)  # last element of each tie group
    last[..., :-1] = s[..., :-1] != s[..., 1:]
    n_pos = true.sum(-1, keepdim=True)
    prec = tp / cnt
    rec = tp / n_pos
    rec_prev = torch.zeros_like(rec)
    # recall at the previous group end: carry forward via cummax over group ends
    ends = torch.where(last, rec, torch.zeros_like(rec))
    shifted = torch.zeros_like(ends)
    shifted[..., 1:] = ends[..., :-1]
    rec_prev = torch.cummax(shifted, dim=-1).values
    ap = torch.where(last, (rec - rec_prev) * prec, torch.zeros_like(prec)).sum(-1)
    return _out(ap, squeeze)


SUMMARY = ("mae", "l1_sum", "l1_sum_empty", "f1", "f1_at_k", "auroc", "auprc")
"""The metrics of :func:`summary`, in order."""


def summary(
    adj_hat: torch.Tensor,
    adj: torch.Tensor,
    *,
    threshold: float,
    names: tuple[str, ...] = SUMMARY,
) -> dict[str, torch.Tensor]:
    """Every metric of a batch of identified graphs, with one definition of a true edge.

    A true edge is a pair with ``w > threshold``. The ranking metrics (``auroc``, ``auprc``,
    ``f1_at_k``) rank the raw scores ŵ against those edges; ``f1`` also thresholds the
    prediction at ``threshold``; ``mae`` and ``l1_sum`` compare weights; ``l1_sum_empty`` is
    the ``l1_sum`` of predicting no edge at all, the reference every method must beat.

    Args:
        adj_hat: (B, n, n) or (n, n) identified weights.
        adj: the same shape, ground-truth weights.
        threshold: the edge threshold on truth (and, for ``f1``, on the prediction).
        names: which of :data:`SUMMARY` to compute.

    Returns:
        name -> (B,) values (NaN where a metric is undefined, e.g. AUROC of an edgeless graph).
    """
    threshold = _threshold("threshold", threshold)
    unknown = set(names) - set(SUMMARY)
    if unknown:
        raise ValueError(f"names must be among {SUMMARY}, got {sorted(unknown)}")
    compute = {
        "mae": lambda: mae(adj_hat, adj),
        "l1_sum": lambda: l1_sum(adj_hat, adj),
        "l1_sum_empty": lambda: l1_sum(torch.zeros_like(adj), adj),
        "f1": lambda: f1(adj_hat, adj, threshold=threshold),
        "f1_at_k": lambda: f1_at_k(adj_hat, adj, true_threshold=threshold),
        "auroc": lambda: auroc(adj_hat, adj, true_threshold=threshold),
        "auprc": lambda: auprc(adj_hat, adj, true_threshold=threshold),
    }
    return {name: compute[name]() for name in names}
