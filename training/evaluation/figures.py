"""Matplotlib figures of the evaluation (Agg backend, imported lazily): paper Figs. 3–7."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from training.evaluation.report import cells
from training.evaluation.results import ProtocolResult

CURVES = (
    "paper_baseline",
    "kalofolias",
    "partial_correlation_centred",
    "acceleration_regression",
    "reciprocal_regression",
    "attractive_regression",
    "equal_gain_posterior",
    "spectral_precision",
    "neg_mean_distance",
    "empty",
)
"""Baselines drawn in the line plots next to the learned methods."""


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)


def lines_by_group(
    result: ProtocolResult,
    group_key: str,
    x_key: str,
    metric: str,
    path: Path,
    log: bool,
    where: dict[str, Any] | None = None,
    log_x: bool = False,
) -> None:
    """One panel per value of ``group_key``: ``metric`` against ``x_key`` for every method
    (only the cells whose keys match ``where``)."""
    plt = _plt()
    groups = [g for g in cells(result) if all(g["empty"][k] == v for k, v in (where or {}).items())]
    values = list(dict.fromkeys(g["empty"][group_key] for g in groups))
    fig, axes = plt.subplots(1, len(values), figsize=(4.2 * len(values), 3.4), squeeze=False)
    methods = [*result.models, *CURVES]
    for ax, value in zip(axes[0], values, strict=True):
        sub = [g for g in groups if g["empty"][group_key] == value]
        for m in methods:
            if m not in sub[0]:
                continue
            xs = np.array([float(g[m][x_key]) for g in sub])
            ys = np.array([float(g[m][metric]) for g in sub])
            style = "-o" if m in result.models else ("k--" if m == "empty" else "-.")
            ax.plot(xs, ys, style, label=m, markersize=4, linewidth=1.4)
        ax.set_title(f"{group_key} = {value}")
        ax.set_xlabel(x_key)
        ax.set_ylabel(metric)
        if log:
            ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
            ticks = sorted({float(g["empty"][x_key]) for g in sub})
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def panels(result: ProtocolResult, path: Path, threshold: float) -> None:
    """Ŵ, W, Ŵ − W and the thresholded Ŵ for one example window (paper Figs. 4–6)."""
    plt = _plt()
    names = [
        m
        for m in (*result.models, "paper_baseline", "partial_correlation_centred")
        if m in result.examples
    ]
    if not names:
        return
    fig, axes = plt.subplots(len(names), 4, figsize=(13, 3.1 * len(names)), squeeze=False)
    for row, m in zip(axes, names, strict=True):
        pred, target = result.examples[m]
        scale = max(float(np.abs(target).max()), 1e-12)
        shown = [pred, target, pred - target, (pred > threshold).astype(float)]
        titles = [f"{m}: Ŵ", "W (truth)", "Ŵ − W", f"Ŵ > {threshold}"]
        for ax, img, title in zip(row, shown, titles, strict=True):
            signed = title == "Ŵ − W"
            vmax = max(float(np.abs(img).max()), scale) if signed else None
            im = ax.imshow(
                img,
                cmap="RdBu_r" if signed else "viridis",
                vmin=-vmax if signed and vmax else None,
                vmax=vmax,
            )
            ax.set_title(title, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
            fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def protocol_figures(result: ProtocolResult, out: Path) -> list[Path]:
    """The figures of one protocol, written under ``out``; returns their paths."""
    paths: list[Path] = []
    if result.name in ("formation", "size"):
        for metric, log in (("mae", True), ("auroc", False)):
            p = out / f"{result.name}_{metric}_vs_n.png"
            lines_by_group(result, "p", "n", metric, p, log)
            paths.append(p)
        if result.name == "formation":
            p = out / "formation_panels.png"
            panels(result, p, 0.5)
            paths.append(p)
    elif result.name == "physical":
        p = out / "physical_auroc_vs_window.png"
        lines_by_group(result, "p", "window", "auroc", p, False, {"stride": 1}, log_x=True)
        paths.append(p)
    elif result.name == "flocking-outages":
        for start in dict.fromkeys(r["start"] for r in result.rows):
            p = out / f"outages_f1_at_k_vs_window_start{start}.png"
            lines_by_group(result, "config", "window", "f1_at_k", p, False, {"start": start})
            paths.append(p)
    elif result.name == "flocking":
        for metric, log in (("mae", True), ("f1_at_k", False)):
            p = out / f"flocking_{metric}_vs_density.png"
            lines_by_group(result, "config", "density", metric, p, log)
            paths.append(p)
        p = out / "flocking_panels.png"
        panels(result, p, 0.1)
        paths.append(p)
    return paths
