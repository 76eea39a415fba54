"""Shared pytest configuration.

One intra-op thread: on the 2-core project machines two threads make small torch
models many times slower (shared/docs/STACK.md §3.3).
"""

from __future__ import annotations

try:
    import torch
except ImportError:  # pragma: no cover - torch is a hard dependency
    torch = None

if torch is not None:
    torch.set_num_threads(1)
