"""Data parallelism for offline training: torchrun setup and the gradient all-reduce.

A plain run is world size 1 and touches no `torch.distributed` state. Under
``torchrun --nproc_per_node N`` (``WORLD_SIZE`` > 1) every process builds the same model
from the same seed, takes a disjoint shard of each minibatch, and averages gradients
with one all-reduce before the optimiser step, so the replicas stay identical.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
import torch.distributed as dist

from training.core.runtime import resolve_device


@dataclass(frozen=True)
class World:
    """This process's place in the data-parallel group.

    Attributes:
        rank: process index, 0 … size − 1 (rank 0 writes files).
        size: number of processes.
        device: the device this process computes on.
    """

    rank: int = 0
    size: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        """True on the process that writes checkpoints, metrics and progress bars."""
        return self.rank == 0


def init_world(device: str) -> World:
    """Resolve the device and, when ``WORLD_SIZE`` > 1, join the torchrun process group.

    Uses only the torchrun environment variables (``RANK``, ``WORLD_SIZE``,
    ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``). Backend: nccl on CUDA, gloo on CPU.
    """
    resolved = resolve_device(device)
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1:
        return World(0, 1, resolved)
    rank = int(os.environ["RANK"])
    if resolved.type == "cuda":
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        resolved = torch.device("cuda", local)
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if resolved.type == "cuda" else "gloo")
    return World(rank, size, resolved)


def close_world(world: World, *, failed: bool = False) -> None:
    """Leave the process group (no-op for a single process).

    Args:
        world: this process's group membership.
        failed: this process is leaving on an exception: skip the final barrier (the
            others may be inside an all-reduce), so it exits and torchrun stops the rest.
    """
    if world.size > 1 and dist.is_initialized():
        if not failed:
            dist.barrier()
        dist.destroy_process_group()


def broadcast_parameters(model: torch.nn.Module, world: World) -> None:
    """Copy rank 0's parameters and buffers to every process (no-op for one process)."""
    if world.size == 1:
        return
    with torch.no_grad():
        for tensor in [*model.parameters(), *model.buffers()]:
            dist.broadcast(tensor.data, src=0)


def gradient_allreduce(model: torch.nn.Module, weight: float, world: World) -> Callable[[], None]:
    """A `train_step` ``after_backward`` hook: grads ← Σ_ranks weight_r · grad_r.

    With ``weight = local windows / minibatch windows`` the result is exactly the gradient
    of the whole minibatch's mean loss. Parameters without a gradient get a zero one, so
    every process updates the same set of parameters. One flat all-reduce per step.
    """

    def hook() -> None:
        params = list(model.parameters())
        for p in params:
            if p.grad is None:
                p.grad = torch.zeros_like(p)
        flat = torch.cat([p.grad.reshape(-1) for p in params]) * weight  # type: ignore[union-attr]
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        offset = 0
        for p in params:
            k = p.numel()
            p.grad.copy_(flat[offset : offset + k].view_as(p))  # type: ignore[union-attr]
            offset += k

    return hook


def allreduce_sum(values: list[float], world: World) -> list[float]:
    """Sum a few floats over processes (identity for one process)."""
    if world.size == 1:
        return values
    t = torch.tensor(values, dtype=torch.float64, device=world.device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return [float(v) for v in t.cpu()]


def barrier(world: World) -> None:
    """Wait for every process (no-op for one process)."""
    if world.size > 1:
        dist.barrier()
