"""Paper loss (eq. 8) and the adjoint graph, against hand-computed cases."""

from __future__ import annotations

import torch

from identifier.losses import adjoint, paper_loss


def test_adjoint_hand_case() -> None:
    # Path 0-1-2 plus isolated 3; weights 2 (0-1) and 1 (1-2).
    w = torch.zeros(4, 4, dtype=torch.float64)
    w[0, 1] = w[1, 0] = 2.0
    w[1, 2] = w[2, 1] = 1.0
    star = adjoint(w)
    expected = torch.tensor(
        [
            [0.0, 0.0, 1.0, 1.0],  # row 0: degree 2, non-edges {2, 3}
            [0.0, 0.0, 0.0, 3.0],  # row 1: degree 3, non-edge {3}
            [0.5, 0.0, 0.0, 0.5],  # row 2: degree 1, non-edges {0, 3}
            [0.0, 0.0, 0.0, 0.0],  # row 3: degree 0
        ],
        dtype=torch.float64,
    )
    assert torch.equal(star, expected)
    assert torch.allclose(star.sum(-1)[:3], w.sum(-1)[:3])


def test_paper_loss_hand_case_and_batch() -> None:
    w = torch.zeros(3, 3)
    w[0, 1] = w[1, 0] = 1.0
    w_hat = torch.zeros(3, 3)
    # empty prediction: first term = 1; adjoint of W has [0,2] = 1, [1,2] = 1 -> second = 2.
    assert torch.allclose(paper_loss(w_hat[None], w[None]), torch.tensor([3.0]))
    assert paper_loss(w[None], w[None]).item() == 0.0
    batch = torch.stack([w, w_hat])
    assert paper_loss(batch, batch.flip(0)).shape == (2,)
