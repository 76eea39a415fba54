"""Training-state checkpoints: the model checkpoint plus optimiser, counters and warm start.

The file format is `identifier.checkpoint`'s (loaded with ``weights_only=True``, so it
never executes code); training adds its own keys next to the model's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from identifier import GraphIdentifier, IdentifierConfig, SolverState
from identifier.checkpoint import load_checkpoint, save_checkpoint
from training.core.config import from_dict, to_dict
from training.core.resume import config_mismatch

CHECKPOINT_NAME = "checkpoint.pt"


@dataclass(frozen=True)
class Progress:
    """Where a run stands: enough to continue exactly where it stopped.

    Attributes:
        step: optimiser updates done.
        episode: index of the episode in progress.
        episode_step: env steps already taken in that episode.
    """

    step: int = 0
    episode: int = 0
    episode_step: int = 0


def _state_to_dict(state: SolverState | None) -> dict | None:
    if state is None:
        return None
    return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}


def save_training_state(
    run_dir: Path,
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    progress: Progress,
    *,
    config: dict,
    solver_state: SolverState | None,
    average: GraphIdentifier | None = None,
    provenance: dict[str, Any] | None = None,
) -> Path:
    """Write ``run_dir/checkpoint.pt`` atomically and return its path.

    With ``average`` (a parameter average of ``model``), the checkpoint's model entry, the
    one `GraphIdentifier.from_checkpoint` loads, is the average; the raw training weights
    are kept beside it for resuming. ``provenance`` (seed, command, commit, data, created:
    :func:`training.core.provenance.provenance`) is written as top-level entries.
    """
    path = run_dir / CHECKPOINT_NAME
    extra = {} if average is None else {"train_model": model.state_dict()}
    save_checkpoint(
        path,
        model if average is None else average,
        **extra,
        run_config=config,
        optimizer=optimizer.state_dict(),
        progress=dataclasses.asdict(progress),
        solver_state=_state_to_dict(solver_state),
        **(provenance or {}),
    )
    return path


def _check_belongs(path: Path, data: dict, config: object) -> None:
    """Refuse a checkpoint whose saved run config is not ``config`` (another env, model...)."""
    try:
        written = to_dict(from_dict(type(config), dict(data["run_config"])))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{str(path)!r} holds another kind of run ({exc})") from exc
    expected = to_dict(config)
    wrong = config_mismatch(written, expected)
    model_cfg = to_dict(from_dict(IdentifierConfig, dict(data["identifier_config"])))
    if "identifier" in written and model_cfg != written["identifier"]:
        wrong.append("identifier_config: the model's config is not the run's identifier")
    if wrong:
        raise ValueError(
            f"{str(path)!r} does not belong to the run in its directory ({'; '.join(wrong)}); "
            "refusing to resume from it"
        )


def load_training_state(
    run_dir: Path,
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    average: GraphIdentifier | None = None,
    *,
    config: object | None = None,
) -> tuple[Progress, SolverState | None, dict]:
    """Restore model, optimiser (and parameter average) in place from ``run_dir/checkpoint.pt``.

    Args:
        run_dir: the run directory.
        model: the model to restore (training weights).
        optimizer: its optimiser.
        average: the parameter average to restore, if the run keeps one.
        config: the run's configuration (from its ``config.json``); the checkpoint's saved
            run config must match it (env, identifier, ...) before anything is loaded.

    Returns:
        the progress counters, the solver warm start and the run's saved config dict.

    Raises:
        FileNotFoundError: if the run directory holds no checkpoint.
        ValueError: if the file is not a swarmgraph training checkpoint, or belongs to
            another run than ``config``.
    """
    path = run_dir / CHECKPOINT_NAME
    if not path.is_file():
        raise FileNotFoundError(f"--resume {str(run_dir)!r}: no {CHECKPOINT_NAME} in it")
    data = load_checkpoint(path)
    for key in ("run_config", "optimizer", "progress"):
        if key not in data:
            raise ValueError(f"{str(path)!r} is a model checkpoint without training state ({key})")
    if config is not None:
        _check_belongs(path, data, config)
    if average is not None:
        if "train_model" not in data:
            raise ValueError(f"{str(path)!r} holds no parameter average to resume")
        model.load_state_dict(data["train_model"])
        average.load_state_dict(data["model"])
    else:
        model.load_state_dict(data["model"])
    optimizer.load_state_dict(data["optimizer"])
    raw = data.get("solver_state")
    state = SolverState(**raw) if raw is not None else None
    return Progress(**data["progress"]), state, data["run_config"]
