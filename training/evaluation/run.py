"""`swarmgraph evaluate`: the paper's protocols for a checkpoint and every baseline.

Writes ``<out_dir>/<protocol>.csv`` (every method, every cell, mean and std of every metric),
``<out_dir>/<protocol>.md`` (ours vs the comparison checkpoints vs the best baseline vs the
empty graph, with the targets of docs/results.md checked per cell) and the figures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from identifier import GraphIdentifier
from training.evaluation.config import EvaluateConfig
from training.evaluation.methods import Method, baseline_methods, identifier_method
from training.evaluation.protocols import (
    Cell,
    flocking_cells,
    formation_cells,
    outage_cells,
    physical_cells,
    size_cells,
)
from training.evaluation.results import ProtocolResult, score, write_csv, write_text
from training.evaluation.tuning import tune, validation_config

__all__ = ["load_models", "main", "run", "run_protocol", "summary"]

SHIPPED = {"size": "checkpoints/formation_small.pt"}
"""Protocols whose "ours" is not the default checkpoint."""
DEFAULT_CHECKPOINT = "checkpoints/motion.pt"
FLOCKING_TYPE = ("flocking", "flocking-outages")
"""Protocols with weighted (bump) ground truth: edges are weights above ``cfg.threshold``."""


def _cells(name: str, cfg: EvaluateConfig) -> tuple[tuple[str, ...], Iterator[Cell]]:
    if name == "formation":
        return ("n", "p"), formation_cells(cfg)
    if name == "size":
        return ("n", "p"), size_cells(cfg)
    if name == "physical":
        return ("n", "p", "window", "stride"), physical_cells(cfg)
    if name == "flocking":
        return ("config", "density_bin", "density"), flocking_cells(cfg)
    if name == "flocking-outages":
        return ("config", "start", "window"), outage_cells(cfg)
    raise ValueError(f"unknown protocol {name!r}")


def load_models(name: str, cfg: EvaluateConfig) -> dict[str, GraphIdentifier]:
    """The learned methods of a protocol: ``ours`` (+ the comparison checkpoints)."""
    path = cfg.checkpoint or SHIPPED.get(name, DEFAULT_CHECKPOINT)
    models = {"ours": GraphIdentifier.from_checkpoint(path)}
    extras = cfg.flocking_compare if name in FLOCKING_TYPE else cfg.compare
    for extra in extras:
        if Path(extra).is_file() and Path(extra).resolve() != Path(path).resolve():
            models[Path(extra).stem] = GraphIdentifier.from_checkpoint(extra)
    return models


def run_protocol(name: str, cfg: EvaluateConfig) -> ProtocolResult:
    """Run one protocol: every learned method and baseline on every cell."""
    start = time.perf_counter()
    key_names, cells = _cells(name, cfg)
    models = load_models(name, cfg)
    methods: dict[str, Method] = {
        k: identifier_method(m, cfg.iterations) for k, m in models.items()
    }
    threshold = cfg.threshold if name in FLOCKING_TYPE else 0.5
    tuned: dict[str, dict[str, Any]] = {}
    if cfg.tune_baselines:
        _, validation = _cells(name, validation_config(name, cfg))
        tuned, _ = tune(name, cfg, list(validation), threshold)
        print(f"[{name}] baselines tuned ({time.perf_counter() - start:.0f} s)", flush=True)
    methods.update(baseline_methods(name, cfg.iterations, tuned))
    result = ProtocolResult(name, key_names, models=list(models), tuned=tuned)
    for cell in cells:
        keep = _is_example(name, cell, cfg)
        for method, fn in methods.items():
            pred = fn(cell.states)
            values = score(pred, cell.target, threshold)
            row: dict[str, Any] = {**cell.keys, "method": method, "count": len(pred)}
            for k, v in values.items():
                finite = v[np.isfinite(v)]
                row[k] = float(finite.mean()) if finite.size else math.nan
                row[f"{k}_std"] = float(finite.std()) if finite.size else math.nan
            result.rows.append(row)
            if keep:
                i = len(pred) // 2
                result.examples[method] = (pred[i].numpy(), cell.target[i].numpy())
        print(f"[{name}] {cell.keys} done ({time.perf_counter() - start:.0f} s)", flush=True)
    result.seconds = time.perf_counter() - start
    return result


def _is_example(name: str, cell: Cell, cfg: EvaluateConfig) -> bool:
    if name == "formation":
        n = 50 if 50 in cfg.n_values else max(cfg.n_values)
        return cell.keys["n"] == n and cell.keys["p"] == cfg.p_values[len(cfg.p_values) // 2]
    if name == "flocking":
        return str(cell.keys["config"]).startswith("1") and cell.keys["density_bin"] == "0.20-0.40"
    return False


def run(cfg: EvaluateConfig) -> list[ProtocolResult]:
    """Run every selected protocol; write CSV, markdown and figures. Returns the results."""
    from training.evaluation.report import markdown

    out = Path(cfg.out_dir)
    results = []
    for name in cfg.protocols:
        result = run_protocol(name, cfg)
        write_csv(result, out / f"{name}.csv")
        text = markdown(result, cfg)
        write_text(out / f"{name}.md", text)
        results.append(result)
        if cfg.figures_dir is not None:
            from training.evaluation.figures import protocol_figures

            protocol_figures(result, Path(cfg.figures_dir))
    return results


def summary(results: list[ProtocolResult], cfg: EvaluateConfig) -> str:
    """One line per protocol: where its files went and how long it took."""
    return "\n".join(
        f"{r.name}: {len(r.rows)} rows -> {cfg.out_dir}/{r.name}.csv, .md ({r.seconds:.0f} s)"
        for r in results
    )


def main(cfg: EvaluateConfig) -> str:
    """`swarmgraph evaluate`: run every selected protocol; the lines to print."""
    return summary(run(cfg), cfg)
