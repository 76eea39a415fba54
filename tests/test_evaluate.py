"""`swarmgraph evaluate` end to end on a reduced protocol, and the shipped checkpoints."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

import envs
from identifier import GraphIdentifier, baselines, metrics
from training.evaluation import EvaluateConfig, run
from training.evaluation.protocols import flocking_episode, physical_cells

ROOT = Path(__file__).resolve().parents[1]
FLOCKING = ROOT / "checkpoints" / "flocking.pt"
FORMATION = ROOT / "checkpoints" / "formation.pt"
MOTION = ROOT / "checkpoints" / "motion.pt"


@pytest.fixture(scope="module")
def reduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A reduced run of every protocol (few graphs, short windows), written to a temp dir,
    with the shipped formation model as "ours" and the flocking model beside it."""
    out = tmp_path_factory.mktemp("results")
    figs = tmp_path_factory.mktemp("figs")
    cfg = EvaluateConfig(
        checkpoint=str(FORMATION),
        compare=(),
        flocking_compare=(str(FLOCKING),),
        graphs=3,
        n_values=(30,),
        p_values=(0.2,),
        samples=2000,
        iterations=1000,
        size_n_values=(20, 40),
        flocking_robots=30,
        flocking_episodes=1,
        flocking_steps=60,
        physical_robots=20,
        physical_episodes=1,
        physical_burn_in=20,
        physical_windows=(100, 200),
        physical_strides=(1, 2),
        outage_robots=20,
        outage_episodes=1,
        outage_windows=(10, 30),
        outage_starts=(0,),
        out_dir=str(out),
        figures_dir=str(figs),
    )
    run(cfg)
    return out, figs


def _by_method(path: Path) -> dict[str, list[dict[str, str]]]:
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        out.setdefault(r["method"], []).append(r)
    return out


def _mean(rows: list[dict[str, str]], key: str) -> float:
    vals = [float(r[key]) for r in rows if r[key] not in ("", "nan")]
    return float(np.mean(vals))


def test_reduced_protocol_writes_everything(reduced: tuple[Path, Path]) -> None:
    out, figs = reduced
    for name in ("formation", "flocking", "physical", "flocking-outages", "size"):
        assert (out / f"{name}.csv").stat().st_size > 0
        text = (out / f"{name}.md").read_text()
        assert "| " in text and "empty" in text
        assert "Baselines tuned on a validation split" in text
    for fig in (
        "formation_mae_vs_n.png",
        "formation_panels.png",
        "flocking_mae_vs_density.png",
        "flocking_panels.png",
        "physical_auroc_vs_window.png",
        "outages_f1_at_k_vs_window_start0.png",
    ):
        assert (figs / fig).read_bytes()[:4] == b"\x89PNG"


def test_curve_protocols_cover_every_cell(reduced: tuple[Path, Path]) -> None:
    """Physical: one row per (p, window, stride) and method; outages: per (config, start,
    window); every baseline of the evaluation is present in every cell."""
    phys = _by_method(reduced[0] / "physical.csv")
    cells = {(r["p"], r["window"], r["stride"]) for r in phys["ours"]}
    assert cells == {("0.2", w, k) for w in ("100", "200") for k in ("1", "2")}
    for name in ("acceleration_regression", "spectral_precision", "neg_mean_distance", "empty"):
        assert {(r["p"], r["window"], r["stride"]) for r in phys[name]} == cells
    outages = _by_method(reduced[0] / "flocking-outages.csv")
    assert {(r["start"], r["window"]) for r in outages["flocking"]} == {("0", "10"), ("0", "30")}
    assert len(outages["ours"]) == 3 * 2  # three flocking configurations


MODELS = {"ours", "flocking"}


def _best_baseline(rows: dict[str, list[dict[str, str]]], metric: str) -> tuple[str, float]:
    """The strongest baseline's mean ``metric`` (models and the empty graph excluded)."""
    scores = {m: _mean(r, metric) for m, r in rows.items() if m not in MODELS | {"empty"}}
    best = max(scores, key=scores.__getitem__)
    return best, scores[best]


def test_formation_model_matches_the_best_baseline(reduced: tuple[Path, Path]) -> None:
    """The shipped formation model ranks edges as well as the strongest baseline (tuned on the
    validation split) and its l1_sum is a small fraction of the empty graph's. Margin 0.005:
    with 3 graphs both sit at AUROC 1.000 up to the rounding of near-tied scores."""
    rows = _by_method(reduced[0] / "formation.csv")
    name, best = _best_baseline(rows, "auroc")
    assert _mean(rows["ours"], "auroc") >= best - 0.005, (name, best)
    assert _mean(rows["ours"], "l1_sum") < 0.1 * _mean(rows["empty"], "l1_sum")


def test_flocking_model_meets_its_targets_against_the_best_baseline(
    reduced: tuple[Path, Path],
) -> None:
    """Flocking: the shipped flocking model reaches F1@|E| ≥ 0.97 and l1_sum ≤ 0.2 × empty, and
    ranks within 0.01 of the strongest baseline (ranking by window-mean distance is within
    0.01 of perfect on these windows: docs/results.md)."""
    rows = _by_method(reduced[0] / "flocking.csv")
    model = rows["flocking"]
    name, best = _best_baseline(rows, "f1_at_k")
    assert _mean(model, "f1_at_k") >= 0.97
    assert _mean(model, "f1_at_k") >= best - 0.01, (name, best)
    assert _mean(model, "l1_sum") <= 0.2 * _mean(rows["empty"], "l1_sum")


def test_shipped_checkpoints_load() -> None:
    for path in (FLOCKING, FORMATION, MOTION):
        model = GraphIdentifier.from_checkpoint(path)
        adj = model(torch.randn(1, 6, 12, 2))
        assert adj.shape == (1, 6, 6)


def test_shipped_flocking_checkpoint_f1_on_fresh_episode() -> None:
    """F1 ≥ 0.9 (threshold 0.1 on truth and prediction, as training.online.heldout.evaluate)."""
    model = GraphIdentifier.from_checkpoint(FLOCKING).eval()
    options = {"desired_distance": 0.7, "comm_radius": 1.2, "spawn_size": 5.0}
    states, adjs = flocking_episode(options, 30, 150, 10, seed=20_251_213)
    with torch.no_grad():
        pred = model(torch.from_numpy(states[::5]).float()).double()
    f1 = metrics.f1(pred, torch.from_numpy(adjs[::5]), threshold=0.1)
    assert float(f1.mean()) >= 0.9


def test_shipped_formation_checkpoint_on_fresh_graphs() -> None:
    """Disconnected and dense ER graphs the model never saw (d = 5000): it ranks every edge
    first where partial correlation is fooled by the extra components, and its l1_sum is a
    small fraction of the empty graph's."""
    rng = np.random.default_rng(20_261_213)
    model = GraphIdentifier.from_checkpoint(FORMATION).eval()
    for n, p in ((12, 0.1), (30, 0.2), (30, 0.4)):
        adjs = [envs.erdos_renyi(n, p, rng) for _ in range(3)]
        xs = [envs.sample_formation_signals(a, 5000, sigma=0.1, rng=rng) for a in adjs]
        states, target = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(adjs))
        with torch.no_grad():
            pred = model(states.float()).double()
        empty = metrics.l1_sum(torch.zeros_like(target), target).sum()
        assert float(metrics.auroc(pred, target).mean()) >= 0.99, (n, p)
        assert float(metrics.l1_sum(pred, target).sum() / empty) <= 0.25, (n, p)


def test_shipped_motion_checkpoint_reads_motion() -> None:
    """Physical formation windows the model never saw (n = 20, p = 0.2, 500 steps, another seed
    than the protocol's): the motion model ranks the edges better than the acceleration
    regression it is fed (measured 0.94 against 0.89) and far better than the first-wave
    formation model, which reads the window as a covariance (0.79)."""
    cfg = EvaluateConfig(
        seed=123, physical_robots=20, physical_windows=(500,), physical_strides=(1,),
        physical_episodes=2, p_values=(0.2,),
    )  # fmt: skip
    (cell,) = physical_cells(cfg)
    truth = (cell.target > 0.1).double()
    motion = GraphIdentifier.from_checkpoint(MOTION).eval()
    first_wave = GraphIdentifier.from_checkpoint(FORMATION).eval()
    with torch.no_grad():
        ours = float(metrics.auroc(motion(cell.states.float()).double(), truth).mean())
        covariance = float(metrics.auroc(first_wave(cell.states.float()).double(), truth).mean())
    regression = float(metrics.auroc(baselines.acceleration_regression(cell.states), truth).mean())
    assert ours >= 0.9
    assert ours >= regression
    assert ours >= covariance + 0.1
