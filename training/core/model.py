"""The model every job trains: built from the run seed alone, and its parameter average."""

from __future__ import annotations

import copy
from pathlib import Path

import torch

from identifier import GraphIdentifier, IdentifierConfig
from training.core.runtime import model_generator

__all__ = ["average_parameters", "parameter_average", "seeded_model", "update_average"]


def seeded_model(
    config: IdentifierConfig,
    seed: int,
    *,
    init: str | Path | None = None,
    device: torch.device | None = None,
) -> GraphIdentifier:
    """A :class:`GraphIdentifier` initialised from ``seed`` only (the global torch generator
    is left as it was).

    Args:
        config: the architecture.
        seed: the run's one seed (:func:`training.core.runtime.model_generator`).
        init: start from this checkpoint's weights instead (same architecture; fine-tuning).
        device: where the model lives (None: the CPU).
    """
    with torch.random.fork_rng(devices=[]):  # nn.Linear init draws from the global generator
        torch.manual_seed(int(model_generator(seed).initial_seed()))
        model = GraphIdentifier(config)
    if init is not None:
        model.load_state_dict(GraphIdentifier.from_checkpoint(init).state_dict())
    return model if device is None else model.to(device)


def parameter_average(model: GraphIdentifier) -> GraphIdentifier:
    """A frozen copy of ``model`` to hold the exponential moving average of its parameters."""
    average = copy.deepcopy(model)
    for p in average.parameters():
        p.requires_grad_(False)
    return average


def update_average(average: GraphIdentifier, model: GraphIdentifier, decay: float) -> None:
    """``average ← decay·average + (1 − decay)·model``, parameter by parameter."""
    average_parameters(list(average.parameters()), list(model.parameters()), decay)


@torch.no_grad()
def average_parameters(
    targets: list[torch.Tensor], sources: list[torch.Tensor], decay: float
) -> None:
    """:func:`update_average` on the two models' parameter lists (a loop keeps them, so it
    does not walk the modules every update): one ``torch._foreach_lerp_``, the same ``lerp``
    per element as a loop over the parameters."""
    if len(targets) != len(sources):
        raise ValueError(
            f"average has {len(targets)} parameters and model {len(sources)}: not the same model"
        )
    torch._foreach_lerp_(targets, sources, 1.0 - decay)
