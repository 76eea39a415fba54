"""Bad-input cases for checkpoints, datasets, run configurations, run directories and the CLI.

Same form as `bad_input_cases`: ``(what, call, exception, pattern)``. A ``SystemExit`` case
is matched against what the command printed on stderr (whitespace collapsed).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import torch
from bad_input_cases import Case

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint, save_checkpoint
from training import cli
from training.core.dataset import open_dataset
from training.core.dataset_writer import DatasetWriter
from training.core.runtime import RunDirError, RunLock
from training.offline import OfflineConfig, train_offline
from training.online import EvalConfig, OnlineConfig, train_online
from training.record import RecordConfig, record
from training.viewer import RerunLogger
from training.windows import EpisodeConfig


def _reads(s: int) -> IdentifierConfig:
    """The default identifier with pre_layers (s, 8, 2): it reads s state dims per robot."""
    return IdentifierConfig().replace(encoder={"pre_layers": (s, 8, 2)})


TINY = {
    "steps": 2,
    "window": 4,
    "eval_every": 0,
    "checkpoint_every": 0,
    "rerun": "none",
    "progress": False,
    "device": "cpu",
    "episodes": EpisodeConfig(n_robots=(5,), max_cycles=20),
    "evaluation": EvalConfig(n_robots=(6,), desired_distance=(0.7,), windows_per_episode=1),
    "identifier": IdentifierConfig().replace(
        calibration={"kind": "pairwise"}, solver={"iterations": 30, "grad_iterations": 3}
    ),
}


def _online(tmp: Path, **kw: object) -> OnlineConfig:
    return OnlineConfig(run_root=str(tmp / "runs"), **{"name": "bad", **TINY, **kw})  # type: ignore[arg-type]


def _train(tmp: Path, **kw: object) -> None:
    train_online(_online(tmp, **kw))


def _episodes(**kw: object) -> EpisodeConfig:
    return dataclasses.replace(TINY["episodes"], **kw)  # type: ignore[arg-type]


def _finished_run(tmp: Path, name: str = "bad", **kw: object) -> Path:
    return train_online(dataclasses.replace(_online(tmp, **kw), name=name)).run_dir


def _resume_with(tmp: Path, **kw: object) -> None:
    run_dir = _finished_run(tmp)
    train_online(OnlineConfig(resume=str(run_dir), rerun="none", progress=False, **kw))  # type: ignore[arg-type]


def _resume_foreign_checkpoint(tmp: Path) -> None:
    run_dir = _finished_run(tmp)
    other = _finished_run(tmp, name="other", env="formation")
    shutil.copy(other / "checkpoint.pt", run_dir / "checkpoint.pt")
    train_online(OnlineConfig(resume=str(run_dir), rerun="none", progress=False))


def _in_use(tmp: Path) -> None:
    run_dir = _finished_run(tmp)
    with RunLock(run_dir):
        train_online(OnlineConfig(resume=str(run_dir), rerun="none", progress=False))


def _checkpoint(tmp: Path, kind: str) -> None:
    path = tmp / f"{kind}.pt"
    save_checkpoint(path, GraphIdentifier())
    data = torch.load(path, weights_only=True)
    if kind == "truncated":
        path.write_bytes(path.read_bytes()[:200])
    elif kind == "version":
        data["format_version"] = 99
        torch.save(data, path)
    elif kind == "foreign":  # someone else's file: a plain state_dict
        torch.save(torch.nn.Linear(2, 2).state_dict(), path)
    elif kind == "tampered":  # one weight changed, checksum kept
        data["model"]["encoder.skip.weight"][0, 0] = 0.75
        torch.save(data, path)
    elif kind == "legacy huge weight":  # no checksum (older file) and a weight of 2.3e37
        del data["checksum"]
        data["model"]["encoder.skip.weight"][0, 0] = 2.3e37
        torch.save(data, path)
    load_checkpoint(path)


def _dataset(tmp: Path, kind: str) -> None:
    path = tmp / f"ds-{kind}"
    path.mkdir()
    meta = path / "metadata.json"
    if kind == "foreign":
        meta.write_text('{"format": "something-else", "format_version": 1}')
    elif kind == "version":
        meta.write_text('{"format": "swarmgraph-dataset", "format_version": 99}')
    elif kind == "truncated":
        meta.write_text('{"format": "swarmgraph-dat')
    else:
        base = {"format": "swarmgraph-dataset", "format_version": 1, "window_length": 4}
        chunk = {"file": "../../etc/passwd", "n_robots": 5, "n_windows": 1, "bytes": 10}
        extra = {"state_dim": 2, "chunks": [chunk]} if kind == "escape" else {"chunks": []}
        meta.write_text(json.dumps({**base, **extra}))
    open_dataset(path)


def _gaussian(tmp: Path, **kw: object) -> Path:
    cfg = RecordConfig(
        source="gaussian",
        n_episodes=4,
        samples=20,
        out=str(tmp / "ds"),
        progress=False,
        episodes=EpisodeConfig(n_robots=(5,)),
    )
    return record(dataclasses.replace(cfg, **kw))


def _offline(tmp: Path, **kw: object) -> None:
    base = OfflineConfig(datasets=(str(_gaussian(tmp)),), run_root=str(tmp / "runs"), steps=1)
    train_offline(dataclasses.replace(base, progress=False, device="cpu", **kw))


def _writer_add(states: object, adj: object) -> None:
    DatasetWriter(Path("unused"), chunk_size=4, max_chunk_bytes=2**20).add(states, adj)


def _someones_folder(tmp: Path) -> None:
    (tmp / "home").mkdir()
    (tmp / "home" / "thesis.tex").write_text("years of work")
    _gaussian(tmp, out=str(tmp / "home"), overwrite=True)


def _cli(*args: str) -> None:
    cli.parse(list(args))


def _cli_main(tmp: Path, *args: str) -> None:
    cli.main([*args, "--run-root", str(tmp / "runs"), "--rerun", "none", "--no-progress"])


TRAINING_CASES: list[Case] = [
    # -- checkpoints -----------------------------------------------------------------------
    (
        "checkpoint truncated",
        lambda t: _checkpoint(t, "truncated"),
        ValueError,
        r"cannot read checkpoint .*truncated\.pt: truncated or corrupt \(PytorchStreamReader",
    ),
    (
        "checkpoint version",
        lambda t: _checkpoint(t, "version"),
        ValueError,
        r"version\.pt has format_version 99; this version reads 1",
    ),
    (
        "checkpoint foreign",
        lambda t: _checkpoint(t, "foreign"),
        ValueError,
        r"foreign\.pt is not a 'swarmgraph-checkpoint' file \(format = None\)",
    ),
    (
        "checkpoint tampered",
        lambda t: _checkpoint(t, "tampered"),
        ValueError,
        r"tampered\.pt is corrupt: its checksum [0-9a-f]{12}\.\.\. does not match its contents",
    ),
    (
        "checkpoint legacy huge weight",
        lambda t: _checkpoint(t, "legacy huge weight"),
        ValueError,
        r"weight\.pt is corrupt: weight 'encoder\.skip\.weight' reaches \|w\| = 2\.3e\+37",
    ),
    (
        "checkpoint missing",
        lambda t: load_checkpoint(t / "nope.pt"),
        FileNotFoundError,
        r"No such file or directory: '.*nope\.pt'",
    ),
    (
        "checkpoint of another run",
        lambda t: _resume_foreign_checkpoint(t),
        ValueError,
        (
            r"does not belong to the run in its directory \(env: 'formation'"
            r" in the checkpoint, 'flocking' in config\.json"
        ),
    ),
    # -- datasets --------------------------------------------------------------------------
    (
        "dataset foreign",
        lambda t: _dataset(t, "foreign"),
        ValueError,
        (
            r"ds-foreign/metadata\.json' is not a"
            r" swarmgraph-dataset file \(format = 'something-else'\)"
        ),
    ),
    (
        "dataset version",
        lambda t: _dataset(t, "version"),
        ValueError,
        r"ds-version/metadata\.json' has format_version 99; this swarmgraph reads version 1",
    ),
    (
        "dataset truncated",
        lambda t: _dataset(t, "truncated"),
        ValueError,
        r"ds-truncated/metadata\.json' is not valid JSON: Unterminated string",
    ),
    (
        "dataset missing key",
        lambda t: _dataset(t, "missing"),
        ValueError,
        r"ds-missing/metadata\.json' lacks the 'state_dim' field",
    ),
    (
        "dataset chunk outside",
        lambda t: _dataset(t, "escape"),
        ValueError,
        r"chunk file '\.\./\.\./etc/passwd' is not a chunk name \(chunk-NNNNN\.npz\)",
    ),
    (
        "dataset not a directory",
        lambda t: open_dataset(t / "nowhere"),
        FileNotFoundError,
        r"dataset '.*nowhere' is not a directory",
    ),
    (
        "dataset writer strings",
        lambda t: _writer_add(np.array([[["1", "2"]]] * 2), np.zeros((2, 2))),
        ValueError,
        r"^states must hold real numbers, got dtype <U1",
    ),
    (
        "dataset writer NaN",
        lambda t: _writer_add(np.zeros((2, 3, 2)), np.full((2, 2), np.nan)),
        ValueError,
        r"^adj must be finite \(in float32\), got 4 non-finite values",
    ),
    (
        "record overwrite a foreign folder",
        lambda t: _someones_folder(t),
        ValueError,
        (
            r"refusing to overwrite '.*home': it is not a swarmgraph dataset \(no"
            r" metadata\.json\) and holds other files \(thesis\.tex\)"
        ),
    ),
    (
        "record n_episodes 0",
        lambda t: _gaussian(t, n_episodes=0),
        ValueError,
        r"^n_episodes must be an int >= 1, got 0",
    ),
    (
        "record sigma NaN",
        lambda t: _gaussian(t, sigma=float("nan")),
        ValueError,
        r"^sigma must be a finite float >= 0, got nan",
    ),
    # -- online training configuration -----------------------------------------------------
    (
        "train steps 0",
        lambda t: _train(t, steps=0),
        ValueError,
        r"^steps must be an int >= 1, got 0",
    ),
    (
        "train steps bool",
        lambda t: _train(t, steps=True),
        ValueError,
        r"^steps must be an int >= 1, got True",
    ),
    (
        "train lr NaN",
        lambda t: _train(t, lr=float("nan")),
        ValueError,
        r"^lr must be a finite float > 0, got nan",
    ),
    (
        "train ema_decay 1",
        lambda t: _train(t, ema_decay=1.0),
        ValueError,
        r"^ema_decay must be in \[0, 1\) \(0 disables\), got 1\.0",
    ),
    (
        "train window > episode",
        lambda t: _train(t, window=500),
        ValueError,
        r"^episodes\.max_cycles must be an int >= window \(500\), got 20",
    ),
    (
        "train robots < 2",
        lambda t: _train(t, episodes=_episodes(n_robots=(1,))),
        ValueError,
        r"^episodes\.n_robots must be a non-empty list of ints >= 2, got \(1,\)",
    ),
    (
        "train desired distance range",
        lambda t: _train(t, episodes=_episodes(desired_distance=(0.6, 1.5))),
        ValueError,
        (
            r"^episodes\.desired_distance cannot work, got \(0\.6,"
            r" 1\.5\): desired_distance must be < comm_radius"
        ),
    ),
    (
        "train spawn range",
        lambda t: _train(t, episodes=_episodes(spawn_size=(2.0, 13.0))),
        ValueError,
        r"^episodes\.spawn_size cannot work, got \(2\.0, 13\.0\): spawn_size must be in \(0, ",
    ),
    (
        "train team does not spawn",
        lambda t: _train(t, episodes=_episodes(n_robots=(5, 3000))),
        ValueError,
        r"^episodes\.n_robots cannot work: 3000 robots do not spawn 0\.11 m apart in a 2 m square",
    ),
    (
        "train held-out value",
        lambda t: _train(t, evaluation=EvalConfig(desired_distance=(1.3,))),
        ValueError,
        (
            r"^evaluation\.desired_distance cannot work, got \(1\.3,\):"
            r" desired_distance must be < comm_radius"
        ),
    ),
    (
        "train model input size",
        lambda t: _train(t, identifier=_reads(4)),
        ValueError,
        (
            r"^identifier\.encoder\.pre_layers must be a tuple starting at 2 \(the"
            r" windows hold x, y positions\), got \(4, 8, 2\)"
        ),
    ),
    (
        "train run name",
        lambda t: _train(t, name="../elsewhere"),
        ValueError,
        (
            r"^name must be a plain directory name \(no '/', not"
            r" '\.' or '\.\.'\), got '\.\./elsewhere'"
        ),
    ),
    (
        "train resume missing",
        lambda t: _train(t, resume=str(t / "nope")),
        FileNotFoundError,
        r"resume must be an existing run directory, got '.*nope'",
    ),
    (
        "train resume not a run",
        lambda t: (t / "empty").mkdir() or _train(t, resume=str(t / "empty")),
        FileNotFoundError,
        r"resume '.*empty': no config\.json, not a run directory",
    ),
    (
        "train resume conflicting flag",
        lambda t: _resume_with(t, steps=9),
        ValueError,
        (
            r"a resumed run keeps its configuration, and these flags"
            r" differ from it: --steps 9 \(the run has 2\)"
        ),
    ),
    (
        "train name taken",
        lambda t: _finished_run(t) and _train(t),
        FileExistsError,
        r"^run directory '.*bad' already holds a run \(config\.json, checkpoint\.pt, .*\); pass",
    ),
    (
        "train run dir in use",
        lambda t: _in_use(t),
        RunDirError,
        r"directory '.*bad' is in use by another trainer or recorder \(it holds the directory",
    ),
    (
        "rerun sink spec",
        lambda t: RerunLogger.from_spec("tcp:1", run_dir=t, recording_id="x"),
        ValueError,
        r"invalid Rerun sink spec 'tcp:1'; valid forms: save, save:PATH, serve",
    ),
    (
        "rerun serve port 0",
        lambda t: _train(t, rerun="serve:0"),
        ValueError,
        r"invalid Rerun sink spec 'serve:0'",
    ),
    (
        "cuda without a GPU",
        lambda t: _train(t, device="cuda"),
        ValueError,
        r"device='cuda' was requested but torch\.cuda\.is_available\(\) is False",
    ),
    # -- offline training ------------------------------------------------------------------
    (
        "offline no datasets",
        lambda t: train_offline(OfflineConfig(datasets=())),
        ValueError,
        r"datasets must name at least one dataset directory, got \(\)",
    ),
    (
        "offline heldout fraction",
        lambda t: _offline(t, heldout_fraction=1.5),
        ValueError,
        r"heldout_fraction must be in \[0, 1\), got 1\.5",
    ),
    (
        "offline batch size 0",
        lambda t: _offline(t, batch_size=0),
        ValueError,
        r"^batch_size must be >= 1, got 0",
    ),
    (
        "offline cache_mb",
        lambda t: _offline(t, cache_mb=-1.0),
        ValueError,
        r"^cache_mb must be a finite float > 0, got -1\.0",
    ),
    (
        "offline input size",
        lambda t: _offline(t, identifier=_reads(3)),
        ValueError,
        (
            r"identifier\.encoder\.pre_layers must start at the datasets' state"
            r" dim, got \(3, 8, 2\), but .* holds s = 2"
        ),
    ),
    # -- command line ----------------------------------------------------------------------
    (
        "cli unknown env",
        lambda t: _cli("train", "--env", "swimming"),
        SystemExit,
        (
            r"invalid choice 'swimming' for argument '--env'\."
            r" Expected one of \('flocking', 'formation'\)"
        ),
    ),
    (
        "cli non-int steps",
        lambda t: _cli("train", "--steps", "many"),
        SystemExit,
        r"Error parsing --steps: invalid literal for int\(\) with base 10: 'many'",
    ),
    (
        "cli unknown command",
        lambda t: _cli("fly"),
        SystemExit,
        r"Unrecognized options: fly .*Available subcommands: train, record",
    ),
    (
        "cli unknown flag",
        lambda t: _cli("train", "--warp-speed", "9"),
        SystemExit,
        r"Unrecognized options: --warp-speed",
    ),
    (
        "cli refused value",
        lambda t: _cli_main(t, "train", "--steps", "0"),
        SystemExit,
        r"^swarmgraph: error: steps must be an int >= 1, got 0$",
    ),
    (
        "cli taken name",
        lambda t: _finished_run(t) and _cli_main(t, "train", "--name", "bad"),
        SystemExit,
        r"^swarmgraph: error: run directory '.*bad' already holds a run",
    ),
]
