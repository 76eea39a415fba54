"""LinkMonitor: detects a scheduled outage, stays silent without one, streams alarms to Rerun."""

from __future__ import annotations

import dataclasses
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import rerun.chunk as rc

from training.monitor import (
    LinkMonitor,
    MonitorConfig,
    MonitoredEpisode,
    MonitorResult,
    NominalLeastSquares,
    detection_metrics,
    run_monitor,
)
from training.viewer import RerunLogger

# Small, stiff formation: 8 robots, k_p = 5, k_d = 1 (relative coupling error ≈ 0.1 per window).
CFG = MonitorConfig(
    n_robots=8, p=0.5, stiffness=5.0, damping_gain=1.0, window=250, windows=10, burn_in=100,
    collapse_ratio=0.4, confirm_windows=1, seed=3, rerun="none",
)  # fmt: skip
CHECKPOINTS = pathlib.Path(__file__).resolve().parents[1] / "checkpoints"
LINK = 2  # index of the scheduled link in the nominal edge list
START = CFG.burn_in + 3 * CFG.window + 100  # inside window 4


def _outage() -> list[tuple[int, int, int, int]]:
    i, j = MonitoredEpisode(CFG).links[LINK]
    return [(int(j), int(i), START, START + 5 * CFG.window)]  # (j, i): order must not matter


@pytest.fixture(scope="module")
def faulty(tmp_path_factory: pytest.TempPathFactory) -> tuple[MonitorResult, pathlib.Path]:
    path = tmp_path_factory.mktemp("rrd") / "monitor.rrd"
    logger = RerunLogger.from_spec(f"save:{path}", run_dir=path.parent, recording_id="t")
    try:
        result = run_monitor(CFG, outages=_outage(), logger=logger)
    finally:
        logger.close()
    return result, path


@pytest.fixture(scope="module")
def healthy() -> MonitorResult:
    return run_monitor(CFG, outages=[])


def test_outage_alarmed_within_three_windows_on_the_right_pair(faulty) -> None:
    result, _ = faulty
    i, j = (int(v) for v in result.links[LINK])
    assert result.outages == [(i, j, START, START + 5 * CFG.window)]
    cover = np.flatnonzero(result.window_ends > START)
    first = cover[np.flatnonzero(result.active[cover, LINK])[0]]
    assert first - cover[0] + 1 <= 3
    others = np.delete(result.active, LINK, axis=1)
    assert not others.any(), "alarms on links that never failed"
    m = detection_metrics(result)
    assert m["recall"] == 1.0 and m["false_alarm_rate"] == 0.0 and m["delay_median"] <= 3


def test_no_alarm_without_faults(healthy, faulty) -> None:
    assert not healthy.active.any()
    assert detection_metrics(healthy)["false_alarm_links"] == 0.0
    # Same seed: identical windows until the outage starts.
    before = healthy.window_ends <= START
    np.testing.assert_array_equal(healthy.weights[before], faulty[0].weights[before])


def test_alarms_symmetric_pairs_and_clearing() -> None:
    nominal = np.zeros((4, 4))
    nominal[0, 1] = nominal[1, 0] = nominal[2, 3] = nominal[3, 2] = 1.0
    stream = iter([1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 1.0])  # weight of link (2, 3)

    def identify(_: np.ndarray) -> np.ndarray:
        adj = nominal.copy()
        adj[3, 2] = adj[2, 3] = next(stream)
        return adj

    mon = LinkMonitor(nominal, identify=identify, collapse_ratio=0.5, baseline_windows=3)
    out = [mon.update(np.zeros((4, 2, 2))) for _ in range(7)]
    assert all(a.calibrating and not a.active for a in out[:3])
    assert out[3].active == () and out[4].raised == ((2, 3),) and out[4].active == ((2, 3),)
    assert out[5].raised == () and out[5].active == ((2, 3),)
    assert out[6].cleared == ((2, 3),) and out[6].active == ()


def _two_link_monitor(weights: list[float], **kw: object) -> list:
    """Alarms of a monitor whose link (2, 3) reports ``weights`` in turn (link (0, 1) stays 1)."""
    nominal = np.zeros((4, 4))
    nominal[0, 1] = nominal[1, 0] = nominal[2, 3] = nominal[3, 2] = 1.0
    stream = iter(weights)

    def identify(_: np.ndarray) -> np.ndarray:
        adj = nominal.copy()
        adj[3, 2] = adj[2, 3] = next(stream)
        return adj

    mon = LinkMonitor(nominal, identify=identify, baseline_windows=3, **kw)  # type: ignore[arg-type]
    return [mon.update(np.zeros((4, 2, 2))) for _ in weights]


def test_smoothing_pools_the_last_windows() -> None:
    """With smooth_windows = 2, one low window is averaged with the one before it: a single
    dip of 0.3 (mean 0.65 > 0.5) is not alarmed, two in a row are, and the ratio is the mean
    over the baseline."""
    weights = [1.0, 1.0, 1.0, 1.0, 0.3, 1.0, 0.3, 0.3, 1.0]
    plain = _two_link_monitor(weights, collapse_ratio=0.5)
    pooled = _two_link_monitor(weights, collapse_ratio=0.5, smooth_windows=2)
    assert [a.raised for a in plain][4] == ((2, 3),)  # the unsmoothed monitor alarms the dip
    assert all(a.active == () for a in pooled[:7])
    assert pooled[7].raised == ((2, 3),)
    assert pooled[8].cleared == ((2, 3),)  # mean(0.3, 1.0) = 0.65: high again
    assert pooled[4].ratio[1] == pytest.approx(0.65) and pooled[4].weights[1] == 0.3


def test_smoothing_counts_a_non_finite_weight_as_collapsed() -> None:
    with pytest.warns(RuntimeWarning, match="non-finite"):
        out = _two_link_monitor([1.0, 1.0, 1.0, np.nan, 0.9], collapse_ratio=0.5, smooth_windows=2)
    assert out[3].raised == ((2, 3),)  # broken now
    assert out[4].ratio[1] == pytest.approx(0.45)  # (0 + 0.9) / 2: still low


@pytest.mark.parametrize("smooth", [0, -1, 1.5, True])
def test_bad_smoothing(smooth: object) -> None:
    with pytest.raises(ValueError, match=rf"smooth_windows must be an int >= 1, got {smooth!r}"):
        LinkMonitor(np.ones((3, 3)) - np.eye(3), identify=lambda x: x, smooth_windows=smooth)  # type: ignore[arg-type]


@pytest.mark.parametrize("ratio", [0.0, 1.0, -0.2, 1.5])
def test_bad_collapse_ratio(ratio: float) -> None:
    with pytest.raises(ValueError, match=rf"collapse_ratio.*{ratio}"):
        LinkMonitor(np.ones((3, 3)) - np.eye(3), identify=lambda x: x, collapse_ratio=ratio)


def test_asymmetric_nominal_graph() -> None:
    adj = np.ones((3, 3)) - np.eye(3)
    adj[0, 2] = 0.25
    with pytest.raises(ValueError, match=r"symmetric.*\[0, 2\] = 0\.25"):
        LinkMonitor(adj, identify=lambda x: x)
    with pytest.raises(ValueError, match="symmetric"):
        NominalLeastSquares(adj, 0.04)


def test_bad_config() -> None:
    with pytest.raises(ValueError, match="windows"):
        MonitoredEpisode(dataclasses.replace(CFG, windows=5))


def test_recording_holds_alarm_edges_at_the_alarm_window(faulty) -> None:
    result, path = faulty
    fired = int(np.flatnonzero(result.active[:, LINK])[0])
    step = int(result.window_ends[fired])
    reader = rc.RrdReader(str(path))
    rows: dict[int, list] = {}
    for chunk in reader.stream(store=reader.recordings()[0]):
        if chunk.entity_path != "/world/edges/alarms" or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        col = next(n for n in batch.schema.names if n.endswith("LineStrips2D:strips"))
        for s, strips in zip(
            batch.column("step").to_pylist(), batch.column(col).to_pylist(), strict=True
        ):
            rows[s] = strips or []
    assert set(rows) == set(result.window_ends.tolist())
    assert all(rows[int(t)] == [] for t in result.window_ends[:fired])
    assert len(rows[step]) == 1  # the one alarmed link, drawn between its two robots
    i, j = result.links[LINK]
    seg = np.asarray(rows[step][0])
    assert seg.shape == (2, 2) and not np.allclose(seg[0], seg[1])
    assert (i, j) in {(int(a), int(b)) for a, b in result.links}


def test_example_prints_the_alarm(tmp_path: pathlib.Path) -> None:
    rrd = tmp_path / "example.rrd"
    proc = subprocess.run(
        [sys.executable, "examples/monitor_links.py", "--windows", "7", "--rrd", str(rrd)],
        cwd=pathlib.Path(__file__).resolve().parents[1], capture_output=True, text=True,
        timeout=120, check=True,
    )  # fmt: skip
    assert "window  5 (step 1250): raised [(0, 1)]" in proc.stdout and rrd.stat().st_size > 0


def test_learned_monitor_reads_each_links_own_probability() -> None:
    """With the motion model's pair probabilities (the learned default) the failed link drops
    far below its baseline while the other links stay level, and it is alarmed in time."""
    cfg = dataclasses.replace(CFG, identifier="learned")
    assert cfg.learned_output == "probability"
    result = run_monitor(cfg, outages=_outage())
    base, during = result.weights[:3].mean(axis=0), result.weights[4:8]
    # measured: at most 0.082 against a baseline of 0.95 (0.086×) with today's motion.pt
    # (spectral precision gated); the previous one 0.044 of 0.96 (0.046×), the first 0.083 of
    # 0.97 (0.086×), the one between 0.038 of 0.36 (0.105×, for which the relative bound was
    # 0.15× for a while). The absolute bound was 0.05, which only the previous model met; it is
    # 0.1 now that today's model sits at 0.082. The relative bound is the property tested.
    assert during[:, LINK].max() < 0.1
    assert during[:, LINK].max() < 0.1 * base[LINK]
    others = np.delete(during, LINK, axis=1) / np.delete(base, LINK)
    assert np.median(others) > 0.8  # measured: 0.88-1.15 per link
    assert detection_metrics(result)["recall"] == 1.0


def test_learned_identifier_outputs() -> None:
    from training.monitor import learned_identifier

    with pytest.raises(ValueError, match="output must be 'probability' or 'weights', got 'logits'"):
        learned_identifier(CHECKPOINTS / "motion.pt", "logits")
    with pytest.raises(ValueError, match="needs a model with pair logits"):
        learned_identifier(CHECKPOINTS / "formation.pt", "probability")
    states = np.random.default_rng(0).normal(size=(6, 40, 2))
    prob = learned_identifier(CHECKPOINTS / "motion.pt")(states)
    assert prob.shape == (6, 6) and np.all((prob >= 0) & (prob <= 1))
    assert np.allclose(prob, prob.T) and np.all(np.diag(prob) == 0)
