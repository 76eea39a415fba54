"""Identifiers the link monitor plugs in: ``(n, d, s) window -> (n, n) weighted adjacency``.

:class:`NominalLeastSquares` (physics-informed, restricted to the nominal links) and
:func:`learned_identifier` (a :class:`identifier.GraphIdentifier` checkpoint).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from training.monitor.links import F64, Identify, nominal_links

__all__ = ["NominalLeastSquares", "learned_identifier"]


class NominalLeastSquares:
    """Per-link coupling of the consensus law, by least squares on the nominal links only.

    Model (one coupling ``w_ij`` per nominal link, gains shared by the robots, centred per robot
    so the formation slots drop out): ``a_i(t) = Σ_{j∈N(i)} w_ij (q_j − q_i)(t) − k_q q_i(t) −
    k_v v_i(t) + b_i + noise`` with accelerations from velocity differences (``s >= 4``) or
    second differences of positions (``s == 2``). An outage removes the term from the controller,
    so its ``w_ij`` collapses toward 0. Healthy links estimate ``k_p a_ij`` (1/s²).

    Args:
        nominal_adj: (n, n) symmetric fault-free graph; its links are the unknowns.
        dt: Seconds per env step.
        ridge: Tikhonov weight, relative to the mean diagonal of the normal matrix.
    """

    def __init__(self, nominal_adj: Any, dt: float, *, ridge: float = 1e-6) -> None:
        if not dt > 0 or not ridge >= 0:
            raise ValueError(f"dt must be > 0 and ridge >= 0, got dt={dt!r}, ridge={ridge!r}")
        self.links = nominal_links(nominal_adj)
        self.n, self.dt, self.ridge = int(np.shape(nominal_adj)[0]), float(dt), float(ridge)
        e = self.links.shape[0]
        self._cols = [  # per robot: (neighbour ids, sign-free edge columns + shared gains)
            (np.r_[self.links[self.links[:, 0] == i, 1], self.links[self.links[:, 1] == i, 0]],
             np.r_[np.flatnonzero(self.links[:, 0] == i), np.flatnonzero(self.links[:, 1] == i),
                   e, e + 1])
            for i in range(self.n)
        ]  # fmt: skip

    def couplings(self, states: F64) -> F64:
        """(E,) estimated couplings of :attr:`links` (1/s²) from an (n, d, s) window."""
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 3 or x.shape[0] != self.n or x.shape[2] not in (2, 4) or x.shape[1] < 4:
            raise ValueError(f"states must be (n={self.n}, d >= 4, 2 or 4), got {x.shape}")
        q = x[..., :2]
        v = x[..., 2:4] if x.shape[2] == 4 else np.diff(q, axis=1) / self.dt
        acc = np.diff(v, axis=1) / self.dt  # (n, T, 2)
        t = acc.shape[1]
        q, v = q[:, :t], v[:, :t]
        q, v, acc = (a - a.mean(axis=1, keepdims=True) for a in (q, v, acc))
        p = self.links.shape[0] + 2
        gram, rhs = np.zeros((p, p)), np.zeros(p)
        for i, (nbrs, cols) in enumerate(self._cols):
            feats = np.concatenate([q[nbrs] - q[i], -q[i][None], -v[i][None]])  # (k, T, 2)
            f = feats.reshape(len(cols), 2 * t)
            gram[np.ix_(cols, cols)] += f @ f.T
            rhs[cols] += f @ acc[i].reshape(-1)
        gram[np.diag_indices(p)] += self.ridge * gram.diagonal().mean() + 1e-12
        return np.linalg.solve(gram, rhs)[:-2]

    def __call__(self, states: F64) -> F64:
        """(n, d, s) window -> (n, n) symmetric adjacency of the couplings (clipped at 0)."""
        w = np.clip(self.couplings(states), 0.0, None)
        adj = np.zeros((self.n, self.n))
        adj[self.links[:, 0], self.links[:, 1]] = adj[self.links[:, 1], self.links[:, 0]] = w
        return adj


def learned_identifier(checkpoint: str | Path, output: str = "probability") -> Identify:
    """A :class:`identifier.GraphIdentifier` checkpoint as an ``Identify`` (positions only).

    Args:
        checkpoint: the model's checkpoint file.
        output: ``"probability"``: σ(s_ij) of the model's pair logits, each pair's own evidence
            (models with pair logits: the motion encoder); ``"weights"``: Algorithm 1's
            weights, which share each robot's degree barrier, so one link's collapse also
            moves its neighbours' weights (benchmarks/results/link_faults.md: 4 to 5 times
            the false alarms of the probabilities at d = 1000 and 2000 steps).

    Raises:
        ValueError: ``output`` is neither, or ``"probability"`` for a model without pair logits.
    """
    import torch

    from identifier import GraphIdentifier

    if output not in ("probability", "weights"):
        raise ValueError(f"output must be 'probability' or 'weights', got {output!r}")
    model = GraphIdentifier.from_checkpoint(checkpoint).eval()
    if output == "probability" and model.config.encoder.kind != "motion":
        raise ValueError(
            f"output = 'probability' needs a model with pair logits (the motion encoder); "
            f"{checkpoint} has encoder {model.config.encoder.kind!r}: use output = 'weights'"
        )
    s = model.config.state_dim

    def identify(states: F64) -> F64:
        with torch.no_grad():
            # float64 in: the model casts to its dtype and keeps these for its fixed statistics
            x = torch.as_tensor(np.asarray(states)[..., :s], dtype=torch.float64)[None]
            if output == "weights":
                return model(x)[0].double().numpy()
            logits = model.identify(x).logits
            if logits is None:  # checked above: the motion encoder always returns them
                raise RuntimeError(f"{checkpoint} returned no pair logits")
            return torch.sigmoid(logits[0].double()).fill_diagonal_(0.0).numpy()

    return identify
