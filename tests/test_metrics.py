"""Metrics against hand-computed and brute-force references."""

from __future__ import annotations

import itertools

import pytest
import torch

from identifier import metrics
from identifier.edges import edge_vector, to_adjacency


def _graph(w: list[float], n: int) -> torch.Tensor:
    return to_adjacency(torch.tensor(w, dtype=torch.float64), n)


TRUE = _graph([1, 0, 0, 1, 0, 1], 4)  # edges (0,1), (1,2), (2,3)
SCORE = _graph([0.9, 0.8, 0.1, 0.7, 0.1, 0.2], 4)


def test_mae_and_l1_sum() -> None:
    assert metrics.mae(SCORE, TRUE).item() == pytest.approx(
        2 * (0.1 + 0.8 + 0.1 + 0.3 + 0.1 + 0.8) / 16
    )
    assert metrics.l1_sum(SCORE, TRUE).item() == pytest.approx(2.2)


def test_f1_and_f1_at_k() -> None:
    # threshold 0.5: predicted {(0,1), (0,2), (1,2)}; tp 2, fp 1, fn 1 -> F1 = 4/6
    assert metrics.f1(SCORE, TRUE, threshold=0.5).item() == pytest.approx(2 / 3)
    # top-3 pairs are the same three -> also 2/3
    assert metrics.f1_at_k(SCORE, TRUE).item() == pytest.approx(2 / 3)
    assert metrics.f1(TRUE, TRUE).item() == 1.0
    assert metrics.f1(torch.zeros(1, 4, 4), torch.zeros(1, 4, 4)).item() == 1.0


def _brute_auroc(s: torch.Tensor, t: torch.Tensor) -> float:
    pos, neg = s[t], s[~t]
    tot = sum(1.0 if p > q else 0.5 if p == q else 0.0 for p, q in itertools.product(pos, neg))
    return tot / (len(pos) * len(neg))


def _brute_ap(s: torch.Tensor, t: torch.Tensor) -> float:
    ap, prev_rec = 0.0, 0.0
    for thr in sorted(set(s.tolist()), reverse=True):
        pred = s >= thr
        tp = (pred & t).sum().item()
        rec, prec = tp / t.sum().item(), tp / pred.sum().item()
        ap += (rec - prev_rec) * prec
        prev_rec = rec
    return ap


def test_auroc_auprc_hand_case() -> None:
    # positives 0.9, 0.7, 0.2; negatives 0.8, 0.1, 0.1 -> wins 3 + 2 + 2 = 7 of 9
    assert metrics.auroc(SCORE, TRUE).item() == pytest.approx(7 / 9)
    assert metrics.auprc(SCORE, TRUE).item() == pytest.approx(
        1 / 3 * 1 + 1 / 3 * 2 / 3 + 1 / 3 * 3 / 4
    )


def test_threshold_free_metrics_with_ties_batched() -> None:
    g = torch.Generator().manual_seed(0)
    scores = torch.randint(0, 4, (5, 7, 7), generator=g).double()
    scores = scores + scores.transpose(1, 2)
    truth = (torch.rand(5, 7, 7, generator=g) > 0.6).double()
    truth = torch.triu(truth, 1) + torch.triu(truth, 1).transpose(1, 2)
    roc, ap = metrics.auroc(scores, truth), metrics.auprc(scores, truth)
    assert roc.shape == ap.shape == (5,)
    for b in range(5):
        s, t = edge_vector(scores[b]), edge_vector(truth[b]) > 0
        assert roc[b].item() == pytest.approx(_brute_auroc(s, t))
        assert ap[b].item() == pytest.approx(_brute_ap(s, t))


def test_summary_has_one_true_edge_convention() -> None:
    """Every metric of the summary calls a pair a true edge iff w > threshold: a weighted
    target, its binary mask and the mask times the weights rank and count alike."""
    gen = torch.Generator().manual_seed(3)
    target = to_adjacency(torch.rand(3, 15, generator=gen, dtype=torch.float64), 6)
    pred = to_adjacency(torch.rand(3, 15, generator=gen, dtype=torch.float64), 6)
    thr = 0.4
    binary = (target > thr).double()
    out = metrics.summary(pred, target, threshold=thr)
    assert tuple(out) == metrics.SUMMARY
    for name, fn in (("auroc", metrics.auroc), ("auprc", metrics.auprc),
                     ("f1_at_k", metrics.f1_at_k)):  # fmt: skip
        assert torch.equal(out[name], fn(pred, binary))
        assert torch.equal(out[name], fn(pred, binary * target))
    assert torch.equal(out["f1"], metrics.f1(pred, target, threshold=thr))
    assert torch.equal(out["l1_sum_empty"], edge_vector(target).sum(-1))
    picked = metrics.summary(pred, target, threshold=thr, names=("auroc", "mae"))
    assert list(picked) == ["auroc", "mae"]
    with pytest.raises(ValueError, match=r"names must be among .*got \['mse'\]"):
        metrics.summary(pred, target, threshold=thr, names=("mse",))
