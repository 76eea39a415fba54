"""The one parameter update, shared by online and offline training."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from identifier import GraphIdentifier, SolverState
from identifier.losses import paper_loss


@dataclass(frozen=True)
class StepOutput:
    """What one update produced (all tensors detached).

    Attributes:
        loss: mean (weighted) paper loss over the batch, before the update.
        adj_hat: (B, n, n) identified adjacency, before the update.
        alpha: (B,) solver α predicted by the encoder.
        beta: (B,) solver β predicted by the encoder.
        iterations: (B,) solver iterations used.
        solver_state: the solver's final dual state, for warm-starting the next window.
    """

    loss: float
    adj_hat: torch.Tensor
    alpha: torch.Tensor
    beta: torch.Tensor
    iterations: torch.Tensor
    solver_state: SolverState | None


def train_step(
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    states: torch.Tensor,
    target: torch.Tensor,
    *,
    solver_state: SolverState | None = None,
    grad_clip: float = 0.0,
    after_backward: Callable[[], None] | None = None,
    item_weights: torch.Tensor | None = None,
) -> StepOutput:
    """Identify ``states``, score against ``target`` with the paper's loss, take one step.

    Args:
        model: the identifier being trained.
        optimizer: its optimiser.
        states: (B, n, d, s) trajectory windows, metres.
        target: (B, n, n) ground-truth weighted adjacency.
        solver_state: optional warm start from the previous window (same n and B).
        grad_clip: clip the global gradient norm to this value (0 disables).
        after_backward: called after ``loss.backward()`` and before clipping, e.g. to
            all-reduce gradients across data-parallel processes (offline training).
        item_weights: optional (B,) weights of the items' losses (e.g. 1/|E| to score each
            graph relative to the empty graph); the loss is then ``mean(weights · loss)``.

    Raises:
        FloatingPointError: if the loss is not finite; the parameters are left untouched.
    """
    model.train()
    optimizer.zero_grad(set_to_none=True)
    out = model.identify(states, state=solver_state)
    per_item = paper_loss(out.adj, target)
    if item_weights is not None:
        if item_weights.shape != per_item.shape:
            raise ValueError(
                f"item_weights must have shape {tuple(per_item.shape)}, "
                f"got {tuple(item_weights.shape)}"
            )
        per_item = per_item * item_weights.to(per_item)
    loss = per_item.mean()
    if not torch.isfinite(loss):
        raise FloatingPointError(f"non-finite training loss {loss.item()!r}; update skipped")
    loss.backward()
    if after_backward is not None:
        after_backward()
    if grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
    optimizer.step()
    state = out.solver_state
    return StepOutput(
        loss=float(loss.detach()),
        adj_hat=out.adj.detach(),
        alpha=out.alpha.detach(),
        beta=out.beta.detach(),
        iterations=state.iterations.detach() if state is not None else torch.zeros(0),
        solver_state=state,
    )
