"""The one parameter update, shared by every training job."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from identifier import GraphIdentifier, SolverState
from identifier.losses import paper_loss
from identifier.model import Identification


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


def pair_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B, n, n) pair logits and target weights -> (B,) mean binary cross-entropy over the
    off-diagonal pairs, the target weights (clipped to [0, 1]) as soft labels."""
    n = logits.shape[-1]
    off = 1.0 - torch.eye(n, dtype=logits.dtype, device=logits.device)
    labels = target.to(logits.dtype).clamp(0.0, 1.0)
    bce = F.binary_cross_entropy_with_logits(logits, labels, reduction="none")
    return (bce * off).sum((1, 2)) / (n * (n - 1))


def _loss(
    out: Identification,
    target: torch.Tensor,
    item_weights: torch.Tensor | None,
    aux_weight: float,
    output_weight: float = 0.0,
) -> torch.Tensor:
    """The (weighted) mean paper loss, plus ``aux_weight`` × the pair-logit term, plus
    ``output_weight`` × the same cross-entropy of the output weights (in (0, 1))."""
    per_item = paper_loss(out.adj, target)
    if item_weights is not None:
        if item_weights.shape != per_item.shape:
            raise ValueError(
                f"item_weights must have shape {tuple(per_item.shape)}, "
                f"got {tuple(item_weights.shape)}"
            )
        per_item = per_item * item_weights.to(per_item)
    loss = per_item.mean()
    if aux_weight > 0 and out.logits is not None:
        loss = loss + aux_weight * pair_bce(out.logits, target).mean()
    if output_weight > 0:
        eps = 1e-6  # the output is a probability-like weight; log(0) never taken
        p = out.adj.clamp(eps, 1.0 - eps)
        loss = loss + output_weight * pair_bce(torch.log(p) - torch.log1p(-p), target).mean()
    return loss


@torch.no_grad()
def clip_grad_norm(params: list[torch.Tensor], max_norm: float) -> torch.Tensor:
    """Scale the gradients of ``params`` in place so their global 2-norm is at most ``max_norm``.

    The same arithmetic as ``torch.nn.utils.clip_grad_norm_`` (per-tensor norms, the norm of
    their stack, ``grad · min(max_norm / (norm + 1e-6), 1)``), so the result is bit for bit
    the same; it skips that function's per-call grouping by device and dtype when every
    gradient shares one (and hands mixed devices or dtypes to it), and the multiplication by 1
    when the norm is below the limit.

    Args:
        params: the parameters (those without a gradient are skipped).
        max_norm: the largest global gradient norm kept.

    Returns:
        The 0-d global norm before clipping.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.tensor(0.0)
    first = grads[0]
    if any(g.device != first.device or g.dtype != first.dtype for g in grads):
        return torch.nn.utils.clip_grad_norm_(params, max_norm)
    total = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
    coef = float(torch.clamp(float(max_norm) / (total + 1e-6), max=1.0))
    if coef != 1.0:  # g·1 = g: below the limit there is nothing to scale
        # A Python float multiplies as the float32 0-d tensor it came from (exactly that
        # value, rounded to the gradients' dtype), without a per-gradient tensor cast.
        torch._foreach_mul_(grads, coef)
    return total


@torch.no_grad()
def grad_norm(params: list[torch.Tensor]) -> torch.Tensor:
    """The 0-d global 2-norm of the gradients of ``params`` (those without one skipped)."""
    grads = [p.grad for p in params if p.grad is not None]
    return torch.nn.utils.get_total_norm(grads) if grads else torch.tensor(0.0)


def _refuse_non_finite(
    norm: torch.Tensor, loss: torch.Tensor, optimizer: torch.optim.Optimizer
) -> None:
    """Raise before the step if the global gradient norm is not finite: Adam would spread one
    NaN to every weight (seed 2 of train-motion lost them all at update 297 that way)."""
    if not bool(torch.isfinite(norm)):
        optimizer.zero_grad(set_to_none=True)
        raise FloatingPointError(
            f"non-finite gradient (global norm {float(norm)!r}) from a finite loss "
            f"{loss.item():.6g}; update skipped, the parameters are unchanged"
        )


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
    aux_weight: float = 0.0,
    output_weight: float = 0.0,
    params: list[torch.Tensor] | None = None,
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
        aux_weight: weight of an auxiliary ranking term for models with pair logits (the motion
            encoder): the mean binary cross-entropy of the logits against the target weights
            (clipped to [0, 1]) over the off-diagonal pairs. 0 (default): the paper loss alone.
        output_weight: the same term on the output weights as probabilities (clamped to
            [1e-6, 1 − 1e-6]), for the solver and calibration after the logits (0: none).
        params: ``list(model.parameters())``, kept by a loop (None: walked here).

    Raises:
        FloatingPointError: a non-finite loss or gradient; parameters and optimiser untouched.
    """
    if not all(m.training for m in model.modules()):  # train() sets each module's flag anew
        model.train()
    optimizer.zero_grad(set_to_none=True)
    out = model.identify(states, state=solver_state)
    loss = _loss(out, target, item_weights, aux_weight, output_weight)
    if not torch.isfinite(loss):
        raise FloatingPointError(f"non-finite training loss {loss.item()!r}; update skipped")
    loss.backward()
    if after_backward is not None:
        after_backward()
    params = list(model.parameters()) if params is None else params
    norm = clip_grad_norm(params, grad_clip) if grad_clip > 0 else grad_norm(params)
    _refuse_non_finite(norm, loss, optimizer)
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
