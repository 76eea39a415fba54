"""Markdown tables of `training.evaluation` results, with the targets checked per cell."""

from __future__ import annotations

import math
from typing import Any

from training.evaluation.config import EvaluateConfig
from training.evaluation.results import ProtocolResult
from training.evaluation.tuning import describe

REFERENCE = {"empty"}
"""Methods that are references, not baselines (the best baseline is chosen without them):
the empty graph; every fixed statistic (neg_mean_distance, spectral_precision,
acceleration_regression, …) counts as a baseline."""


def _f(x: object, digits: int = 3) -> str:
    if not isinstance(x, float | int) or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{x:.{digits}f}" if abs(x) < 100 else f"{x:.0f}"


def cells(result: ProtocolResult) -> list[dict[str, dict[str, Any]]]:
    """Group rows per cell: a list (cell order) of method -> row."""
    groups: dict[tuple, dict[str, dict[str, Any]]] = {}
    for row in result.rows:
        key = tuple(row[k] for k in result.key_names)
        groups.setdefault(key, {})[str(row["method"])] = row
    return list(groups.values())


def best_baseline(group: dict[str, dict[str, Any]], models: list[str], metric: str) -> str:
    """Name of the baseline with the highest ``metric`` in a cell (references excluded)."""
    names = [m for m in group if m not in models and m not in REFERENCE]
    vals = {m: float(group[m][metric]) for m in names}
    return max(names, key=lambda m: -math.inf if math.isnan(vals[m]) else vals[m])


def formation_target(group: dict[str, dict[str, Any]], models: list[str]) -> str:
    """Issue targets: l1 < empty, ≤ 0.25 × empty for n ≥ 30, AUROC and F1@|E| ≥ best baseline."""
    ours, empty = group[models[0]], group["empty"]
    l1, l1e = float(ours["l1_sum"]), float(empty["l1_sum"])
    misses = []
    if not l1 < l1e:
        misses.append("l1 ≥ empty")
    elif int(ours["n"]) >= 30 and l1 > 0.25 * l1e:
        misses.append(f"l1 = {l1 / l1e:.2f}×empty > 0.25")
    for metric, label in (("auroc", "AUROC"), ("f1_at_k", "F1@\\|E\\|")):
        b = best_baseline(group, models, metric)
        if float(ours[metric]) < float(group[b][metric]) - 1e-9:
            misses.append(f"{label} < {b}")
    return "met" if not misses else "**not met**: " + "; ".join(misses)


def _table(header: list[str], lines: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(line) + " |" for line in lines]
    return "\n".join(out) + "\n"


def _gaussian_md(result: ProtocolResult) -> str:
    models = result.models
    header = ["n", "p"]
    for m in models:
        header += [f"{m} l1_sum", f"{m} AUROC", f"{m} F1@\\|E\\|"]
    header += ["best baseline AUROC", "best baseline F1@\\|E\\|", "empty l1_sum", "target"]
    lines = []
    for g in cells(result):
        first = g[models[0]]
        line = [str(first["n"]), str(first["p"])]
        for m in models:
            line += [_f(g[m]["l1_sum"], 1), _f(g[m]["auroc"]), _f(g[m]["f1_at_k"])]
        ba, bf = best_baseline(g, models, "auroc"), best_baseline(g, models, "f1_at_k")
        line += [f"{_f(g[ba]['auroc'])} ({ba})", f"{_f(g[bf]['f1_at_k'])} ({bf})"]
        target = formation_target(g, models)
        line += [_f(g["empty"]["l1_sum"], 1), target]
        lines.append(line)
    return _table(header, lines)


def physical_target(group: dict[str, dict[str, Any]], models: list[str]) -> str:
    """Issue targets: AUROC ≥ 0.99 at 5000 steps, ≥ 0.95 at 2000, ≥ best baseline always."""
    ours = group[models[0]]
    auc, window = float(ours["auroc"]), int(ours["window"])
    misses = []
    floor = {5000: 0.99, 2000: 0.95}.get(window) if int(ours["stride"]) == 1 else None
    if floor is not None and auc < floor:
        misses.append(f"AUROC < {floor}")
    b = best_baseline(group, models, "auroc")
    if auc < float(group[b]["auroc"]) - 1e-9:
        misses.append(f"AUROC < {b}")
    return "met" if not misses else "**not met**: " + "; ".join(misses)


def _curve_md(result: ProtocolResult, metric: str, label: str, target) -> str:
    """One row per cell of a curve protocol: every model's ``metric``, the best baseline's, the
    acceleration regression's and neg_mean_distance's, and the target check."""
    models = result.models
    keys = [k for k in result.key_names if k != "n"]
    header = [*keys, *[f"{m} {label}" for m in models], f"best baseline {label}"]
    header += [f"acceleration_regression {label}", f"neg_mean_distance {label}", "target"]
    lines = []
    for g in cells(result):
        first = g[models[0]]
        b = best_baseline(g, models, metric)
        line = [str(first[k]) for k in keys]
        line += [_f(g[m][metric]) for m in models]
        line += [f"{_f(g[b][metric])} ({b})"]
        line += [_f(g[m][metric]) for m in ("acceleration_regression", "neg_mean_distance")]
        lines.append([*line, target(g, models)])
    return _table(header, lines)


def outage_target(group: dict[str, dict[str, Any]], models: list[str]) -> str:
    """Issue target: F1@|E| ≥ 0.95 against the degraded graph (windows of at most 100 steps),
    and ≥ the best baseline."""
    ours = group[models[0]]
    f1k = float(ours["f1_at_k"])
    misses = [] if f1k >= 0.95 else ["F1@\\|E\\| < 0.95"]
    b = best_baseline(group, models, "f1_at_k")
    if f1k < float(group[b]["f1_at_k"]) - 1e-9:
        misses.append(f"F1@\\|E\\| < {b}")
    return "met" if not misses else "**not met**: " + "; ".join(misses)


def _size_md(result: ProtocolResult) -> str:
    groups = cells(result)
    lines = []
    for m in result.models:
        ref = {g[m]["p"]: float(g[m]["auroc"]) for g in groups if g[m]["n"] == 20}
        for g in groups:
            row = g[m]
            auc = float(row["auroc"])
            base = ref.get(row["p"], math.nan)
            drop = (base - auc) / base if base == base else math.nan
            n = int(row["n"])
            verdict = "–" if n <= 20 else ("met" if drop <= 0.05 else "**not met**")
            lines.append(
                [
                    m,
                    str(n),
                    str(row["p"]),
                    _f(auc),
                    f"{100 * drop:+.1f} %",
                    _f(row["f1_at_k"]),
                    verdict,
                ]
            )
    header = ["model", "n", "p", "AUROC", "drop vs n=20", "F1@\\|E\\|", "target (≤ 5 %)"]
    return _table(header, lines)


def _flocking_md(result: ProtocolResult) -> str:
    m = result.models[0]
    header = [
        "config",
        "density bin",
        "mean density",
        "windows",
        "ours l1_sum",
        "ours F1@\\|E\\|",
        "ours AUROC",
        *[f"{x} {c}" for x in result.models[1:] for c in ("l1_sum", "F1@\\|E\\|")],
        "best baseline F1@\\|E\\|",
        "neg_mean_distance F1@\\|E\\|",
        "empty l1_sum",
        "target",
    ]
    lines = []
    for g in cells(result):
        ours, empty = g[m], g["empty"]
        bf = best_baseline(g, result.models, "f1_at_k")
        f1k, l1 = float(ours["f1_at_k"]), float(ours["l1_sum"])
        l1e = float(empty["l1_sum"])
        misses = [] if f1k >= 0.97 else ["F1@\\|E\\| < 0.97"]
        if l1 > 0.2 * l1e:
            misses.append(f"l1 = {l1 / l1e:.2f}×empty > 0.2")
        lines.append(
            [
                str(ours["config"]),
                str(ours["density_bin"]),
                _f(ours["density"]),
                str(ours["count"]),
                _f(l1, 1),
                _f(f1k),
                _f(ours["auroc"]),
                *[
                    _f(g[x][c], 1 if c == "l1_sum" else 3)
                    for x in result.models[1:]
                    for c in ("l1_sum", "f1_at_k")
                ],
                f"{_f(g[bf]['f1_at_k'])} ({bf})",
                _f(g["neg_mean_distance"]["f1_at_k"]),
                _f(l1e, 1),
                "met" if not misses else "**not met**: " + "; ".join(misses),
            ]
        )
    return _table(header, lines)


def full_table(result: ProtocolResult) -> str:
    """Every method in every cell: l1_sum, MAE, AUROC, AUPRC, F1@|E|, F1."""
    header = [*result.key_names, "method", "l1_sum", "MAE", "AUROC", "AUPRC", "F1@\\|E\\|", "F1"]
    lines = [
        [str(r[k]) if not isinstance(r[k], float) else _f(r[k]) for k in result.key_names]
        + [str(r["method"])]
        + [
            _f(r[k], 4 if k == "mae" else 3)
            for k in ("l1_sum", "mae", "auroc", "auprc", "f1_at_k", "f1")
        ]
        for r in result.rows
    ]
    return _table(header, lines)


def markdown(result: ProtocolResult, cfg: EvaluateConfig) -> str:
    """The protocol's summary table, then every method's numbers."""
    if result.name == "physical":
        body = _curve_md(result, "auroc", "AUROC", physical_target)
    elif result.name == "flocking-outages":
        body = _curve_md(result, "f1_at_k", "F1@\\|E\\|", outage_target)
    else:
        body = {"flocking": _flocking_md, "size": _size_md}.get(result.name, _gaussian_md)(result)
    tuned = (
        "Baselines tuned on a validation split of this protocol (other seeds): "
        + describe(result.tuned)
        + ".\n\n"
        if result.tuned
        else "Baselines at their default parameters (not tuned).\n\n"
    )
    return (
        f"### {result.name} ({result.seconds:.0f} s)\n\n{tuned}{body}\n"
        f"<details><summary>all methods</summary>\n\n{full_table(result)}\n</details>\n"
    )
