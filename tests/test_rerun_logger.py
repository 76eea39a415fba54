"""RerunLogger: what it writes (read back from the .rrd), its sinks, and its failure modes."""

from __future__ import annotations

import datetime
import os
import pathlib
import re
import socket
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from typing import Any

import numpy as np
import psutil
import pytest
import rerun.chunk as rc

from training.viewer import NullLogger, RerunLogger

RERUN_CLI = pathlib.Path(sys.executable).parent / "rerun"
THRESHOLD = 0.05
TRAIL = 3
# Two episodes: 5 robots for steps 0-4, then 3 robots for steps 5-6 (trail must reset).
EPISODES = ((5, range(0, 5)), (3, range(5, 7)))
DT = 0.1
STEP_ENTITIES = (
    "/world/robots",
    "/world/trails",
    "/world/edges/true",
    "/world/edges/identified",
    "/graph/identified",
    "/adjacency/true",
    "/adjacency/identified",
    "/adjacency/error",
)
METRICS = ("loss", "mae", "f1", "auroc", "alpha", "beta", "solver_iterations", "steps_per_s")


def _sym(rng: np.random.Generator, n: int, density: float) -> np.ndarray:
    a = rng.random((n, n)) * (rng.random((n, n)) < density)
    a = np.triu(a, 1)
    return a + a.T


def _synthetic_run() -> list[dict[str, Any]]:
    rng = np.random.default_rng(1234)
    steps = []
    for n, step_range in EPISODES:
        for t in step_range:
            true_adj = _sym(rng, n, 0.6)
            # Near-threshold weights exercise the strict ">" comparison.
            pred_adj = np.clip(true_adj + 0.1 * _sym(rng, n, 1.0) - 0.05, 0.0, None)
            pred_adj[0, 1] = pred_adj[1, 0] = THRESHOLD  # exactly at threshold: not an edge
            steps.append(
                {
                    "step": t,
                    "sim_time": t * DT,
                    "positions": rng.random((n, 2)) * 10.0,
                    "true_adj": true_adj,
                    "pred_adj": pred_adj,
                }
            )
    return steps


def _expected_edges(adj: np.ndarray) -> set[tuple[str, str]]:
    n = adj.shape[0]
    return {
        (f"robot_{i}", f"robot_{j}")
        for i in range(n)
        for j in range(i + 1, n)
        if adj[i, j] > THRESHOLD
    }


def _metrics(t: int) -> dict[str, float]:
    return {name: float(k + 1) / (t + 1) for k, name in enumerate(METRICS)}


class Rrd:
    """Rows of an .rrd recording, per entity: list of (step, sim_time, {column: value})."""

    def __init__(self, path: pathlib.Path) -> None:
        reader = rc.RrdReader(str(path))
        self.recordings = reader.recordings()
        self.blueprints = reader.blueprints()
        self.rows: dict[str, list[tuple[int | None, Any, dict[str, Any]]]] = defaultdict(list)
        self.static: dict[str, dict[str, Any]] = defaultdict(dict)
        for chunk in reader.stream(store=self.recordings[0]):
            batch = chunk.to_record_batch()
            names = batch.schema.names
            cols = {n: batch.column(n).to_pylist() for n in names if ":" in n}
            if chunk.is_static:
                for n, v in cols.items():
                    self.static[chunk.entity_path][n] = v[-1]
                continue
            steps = batch.column("step").to_pylist() if "step" in names else [None] * len(batch)
            sims = (
                batch.column("sim_time").to_pylist() if "sim_time" in names else [None] * len(batch)
            )
            for r in range(batch.num_rows):
                self.rows[chunk.entity_path].append(
                    (steps[r], sims[r], {n: v[r] for n, v in cols.items()})
                )

    def by_step(self, entity: str, column: str) -> dict[int, Any]:
        return {s: c[column] for s, _, c in self.rows[entity] if c.get(column) is not None}


@pytest.fixture(scope="module")
def run() -> list[dict[str, Any]]:
    return _synthetic_run()


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory, run: list[dict[str, Any]]) -> pathlib.Path:
    run_dir = tmp_path_factory.mktemp("run")
    with RerunLogger.from_spec(
        "save",
        run_dir=run_dir,
        recording_id="test-rec-1",
        trail_length=TRAIL,
        edge_threshold=THRESHOLD,
    ) as logger:
        logger.log_config({"env": "flocking", "n_robots": 5, "lr": 1e-3})
        for s in run:
            logger.log_step(**s)
            logger.log_scalars(s["step"], _metrics(s["step"]))
    path = run_dir / "recording.rrd"
    assert logger.path == path and path.is_file()
    return path


@pytest.fixture(scope="module")
def data(rrd: pathlib.Path) -> Rrd:
    return Rrd(rrd)


def test_ids_blueprint_and_verify(rrd: pathlib.Path, data: Rrd) -> None:
    assert [(r.application_id, r.recording_id) for r in data.recordings] == [
        ("swarmgraph", "test-rec-1")
    ]
    assert len(data.blueprints) == 1
    proc = subprocess.run([str(RERUN_CLI), "rrd", "verify", str(rrd)], capture_output=True)
    assert proc.returncode == 0, proc.stderr.decode()


def test_every_entity_and_time_line(data: Rrd, run: list[dict[str, Any]]) -> None:
    want_steps = [s["step"] for s in run]
    for entity in STEP_ENTITIES:
        rows = sorted(data.rows[entity], key=lambda r: r[0])
        assert [s for s, _, _ in rows] == want_steps, entity
        sims = [sim for _, sim, _ in rows]
        assert sims == [datetime.timedelta(seconds=t * DT) for t in want_steps], entity
    for name in METRICS:
        assert f"/metrics/train/{name}" in data.rows
    assert "/config" in data.static


def test_graph_edges_match_prediction(data: Rrd, run: list[dict[str, Any]]) -> None:
    edges = data.by_step("/graph/identified", "GraphEdges:edges")
    nodes = data.by_step("/graph/identified", "GraphNodes:node_ids")
    kinds = data.by_step("/graph/identified", "GraphEdges:graph_type")
    for s in run:
        got = {(e["first"], e["second"]) for e in edges[s["step"]]}
        assert got == _expected_edges(s["pred_adj"]), s["step"]
        n = s["positions"].shape[0]
        assert nodes[s["step"]] == [f"robot_{i}" for i in range(n)]
        assert kinds[s["step"]] == [1]  # undirected


def test_world_edges_and_robots(data: Rrd, run: list[dict[str, Any]]) -> None:
    robots = data.by_step("/world/robots", "Points2D:positions")
    labels = data.by_step("/world/robots", "Points2D:labels")
    for name, key in (("true", "true_adj"), ("identified", "pred_adj")):
        strips = data.by_step(f"/world/edges/{name}", "LineStrips2D:strips")
        for s in run:
            pos = s["positions"].astype(np.float32)
            want = {
                (pos[int(a[6:])].tobytes(), pos[int(b[6:])].tobytes())
                for a, b in _expected_edges(s[key])
            }
            got = {
                (np.float32(seg[0]).tobytes(), np.float32(seg[1]).tobytes())
                for seg in strips[s["step"]]
            }
            assert got == want, (name, s["step"])
    for s in run:
        np.testing.assert_allclose(robots[s["step"]], s["positions"], rtol=1e-6)
        assert labels[s["step"]] == [f"robot_{i}" for i in range(len(s["positions"]))]


def test_trails_follow_and_reset(data: Rrd, run: list[dict[str, Any]]) -> None:
    trails = data.by_step("/world/trails", "LineStrips2D:strips")
    history: list[np.ndarray] = []
    for s in run:
        if history and history[-1].shape != s["positions"].shape:
            history = []  # robot count changed: a new episode
        history = [*history, s["positions"]][-TRAIL:]
        want = np.stack(history, axis=1)  # (n, T, 2)
        np.testing.assert_allclose(np.array(trails[s["step"]]), want, rtol=1e-6)


def test_heatmaps_equal_adjacency(data: Rrd, run: list[dict[str, Any]]) -> None:
    for entity, fn in (
        ("/adjacency/true", lambda s: s["true_adj"]),
        ("/adjacency/identified", lambda s: s["pred_adj"]),
        ("/adjacency/error", lambda s: s["pred_adj"] - s["true_adj"]),
    ):
        tensors = data.by_step(entity, "Tensor:data")
        for s in run:
            (t,) = tensors[s["step"]]
            got = np.array(t["buffer"], dtype=np.float64).reshape(t["shape"])
            np.testing.assert_allclose(got, fn(s), rtol=1e-6, atol=1e-6, err_msg=entity)


def test_scalars_round_trip(data: Rrd, run: list[dict[str, Any]]) -> None:
    for name in METRICS:
        path = f"/metrics/train/{name}"
        got = data.by_step(path, "Scalars:scalars")
        assert {k: v[0] for k, v in got.items()} == pytest.approx(
            {s["step"]: _metrics(s["step"])[name] for s in run}
        )
        assert data.static[path]["SeriesLines:names"] == [f"train/{name}"]


def test_config_document(data: Rrd) -> None:
    doc = data.static["/config"]
    assert doc["TextDocument:media_type"] == ["text/markdown"]
    assert '"env": "flocking"' in doc["TextDocument:text"][0]


def test_step_cost_n50(tmp_path: pathlib.Path) -> None:
    rng = np.random.default_rng(0)
    n = 50
    adj = _sym(rng, n, 0.3)
    with RerunLogger.from_spec(
        f"save:{tmp_path / 'n50.rrd'}", run_dir=tmp_path, recording_id="perf"
    ) as logger:
        costs = []
        for t in range(40):
            t0 = time.perf_counter()
            logger.log_step(
                step=t, sim_time=t * DT, positions=rng.random((n, 2)), true_adj=adj, pred_adj=adj
            )
            costs.append(time.perf_counter() - t0)
    median_ms = 1e3 * float(np.median(costs[5:]))
    print(f"log_step n=50: median {median_ms:.2f} ms")
    assert median_ms < 30.0  # a few ms on a quiet machine; loose for shared CI cores


@pytest.mark.parametrize("spec", ["", "bogus", "save2", "connect", "connect:", "none:x", "serve:x"])
def test_bad_spec_raises(tmp_path: pathlib.Path, spec: str) -> None:
    with pytest.raises(ValueError, match=re.escape(repr(spec))) as err:
        RerunLogger.from_spec(spec, run_dir=tmp_path, recording_id="r")
    assert "save:PATH" in str(err.value) and "connect:URL" in str(err.value)


def test_none_writes_nothing(tmp_path: pathlib.Path, run: list[dict[str, Any]]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with RerunLogger.from_spec("none", run_dir=tmp_path, recording_id="r") as logger:
            assert isinstance(logger, NullLogger)
            logger.log_config({"a": 1})
            logger.log_step(**run[0])
            logger.log_scalars(0, {"loss": 1.0})
    assert list(tmp_path.iterdir()) == []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_connect_dead_url_warns_not_raises(
    tmp_path: pathlib.Path, run: list[dict[str, Any]]
) -> None:
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    with pytest.warns(RuntimeWarning, match="continuing without the viewer"):
        logger = RerunLogger.from_spec(f"connect:{url}", run_dir=tmp_path, recording_id="r")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        logger.log_step(**run[0])
        logger.log_scalars(0, {"loss": 1.0})
        logger.close()


def test_serve_on_busy_port_warns_not_raises(tmp_path: pathlib.Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.warns(RuntimeWarning, match="continuing without the viewer"):
            logger = RerunLogger.from_spec(f"serve:{port}", run_dir=tmp_path, recording_id="r")
    assert isinstance(logger, NullLogger)
    logger.log_scalars(0, {"loss": 1.0})
    logger.close()


class _Broken:
    """A stream whose every call fails, like a sink that died."""

    def __init__(self) -> None:
        self.calls = 0

    def __getattr__(self, name: str) -> Any:
        def fail(*args: Any, **kwargs: Any) -> None:
            self.calls += 1
            raise ConnectionError("viewer went away")

        return fail


def test_failure_warns_once_then_noop(run: list[dict[str, Any]]) -> None:
    broken = _Broken()
    logger = RerunLogger(broken)  # type: ignore[arg-type]
    with pytest.warns(RuntimeWarning) as record:
        logger.log_step(**run[0])
        logger.log_scalars(0, {"loss": 1.0})
        logger.log_config({"a": 1})
        logger.log_step(**run[1])
        logger.close()
    msgs = [str(w.message) for w in record if issubclass(w.category, RuntimeWarning)]
    assert msgs == [
        "rerun logging failed: ConnectionError: viewer went away; continuing without the viewer"
    ]
    assert broken.calls == 2  # the failing set_time, then the flush attempted by close()


def test_serve_listens_on_loopback_only(
    tmp_path: pathlib.Path, run: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    logger = RerunLogger.from_spec("serve", run_dir=tmp_path, recording_id="r")
    server = logger._server
    try:
        assert server is not None
        out = capsys.readouterr().out
        web_port = int(re.search(r"http://127\.0\.0\.1:(\d+)/\?url=", out).group(1))  # type: ignore[union-attr]
        grpc_port = int(re.search(r"rerun\+http://127\.0\.0\.1:(\d+)/proxy", out).group(1))  # type: ignore[union-attr]
        listening = [
            c.laddr
            for c in psutil.Process(server.pid).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        ]
        assert {a.port for a in listening} == {web_port, grpc_port}
        assert {a.ip for a in listening} == {"127.0.0.1"}
        logger.log_step(**run[0])
        # The viewer dies mid-run: logging goes on without raising.
        server.kill()
        server.wait(timeout=5)
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            for s in run[1:]:
                logger.log_step(**s)
                logger.log_scalars(s["step"], {"loss": 1.0})
            logger.close()
        msgs = [str(w.message) for w in record]
        assert len(msgs) <= 1 and all("continuing without the viewer" in m for m in msgs), msgs
    finally:
        if server is not None and server.poll() is None:
            server.kill()
            server.wait(timeout=5)


def test_default_spec_path_env_free(tmp_path: pathlib.Path) -> None:
    """``save:PATH`` creates parent folders and writes exactly that file."""
    target = tmp_path / "sub" / "x.rrd"
    RerunLogger.from_spec(f"save:{target}", run_dir=tmp_path, recording_id="r").close()
    assert target.is_file() and not (tmp_path / "recording.rrd").exists()
    assert os.path.getsize(target) > 0
