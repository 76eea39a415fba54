"""`swarmgraph train`: identify the interaction graph online, against a live env, into Rerun.

The env runs under its scripted policy through `envs.TrajectoryWindow`; every env step
once the window is full gives one window and one Adam update of the identifier against
the env's ground-truth graph. Episodes are randomised from the run seed; every random
draw is a pure function of (seed, episode index), so ``--resume`` replays the episode in
progress up to the checkpoint and continues exactly as an uninterrupted run would.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

import envs
from identifier import GraphIdentifier, SolverState, metrics

from .checkpointing import CHECKPOINT_NAME, Progress, load_training_state, save_training_state
from .config import OnlineConfig, to_dict
from .heldout import WindowBatch, build_heldout, evaluate
from .metrics_log import MetricsLog
from .resume import resumed_config
from .runtime import (
    Interrupted,
    RunLock,
    StopSignals,
    atomic_write,
    episode_rng,
    model_generator,
    new_run_dir,
    prepare_run_dir,
    resolve_device,
)
from .step import train_step
from .validation import check_online
from .windows import draw_team, make_env


@dataclass
class TrainResult:
    """What a finished run leaves behind."""

    run_dir: Path
    step: int
    final_eval: dict[str, float]
    recording: Path | None
    history: list[dict] = field(default_factory=list)


def build_model(cfg: OnlineConfig, device: torch.device) -> GraphIdentifier:
    """The identifier, initialised from the run seed only."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(model_generator(cfg.seed).initial_seed()))
        model = GraphIdentifier(cfg.identifier)
    return model.to(device)


def parameter_average(model: GraphIdentifier) -> GraphIdentifier:
    """A frozen copy of ``model`` to hold the exponential moving average of its parameters."""
    average = copy.deepcopy(model)
    for p in average.parameters():
        p.requires_grad_(False)
    return average


@torch.no_grad()
def update_average(average: GraphIdentifier, model: GraphIdentifier, decay: float) -> None:
    """``average ← decay·average + (1 − decay)·model``, parameter by parameter."""
    for pa, p in zip(average.parameters(), model.parameters(), strict=True):
        pa.lerp_(p, 1.0 - decay)


def _open_logger(cfg: OnlineConfig, run_dir: Path, start_step: int):
    from .rerun_logger import RerunLogger

    spec = cfg.rerun
    if spec == "save" and start_step > 0:  # keep the first part of a resumed run's recording
        spec = f"save:{run_dir / f'recording-from-{start_step}.rrd'}"
    return RerunLogger.from_spec(
        spec,
        run_dir=run_dir,
        recording_id=cfg.run_name,
        edge_threshold=cfg.evaluation.threshold,
    )


def train_online(cfg: OnlineConfig, *, logger=None) -> TrainResult:
    """Run online training as configured; see the module docstring.

    Args:
        cfg: the run configuration.
        logger: an injected `training.rerun_logger.RerunLogger` (tests); by default one
            is opened from ``cfg.rerun``.
    """
    check_online(cfg)
    device = resolve_device(cfg.device)
    if cfg.resume is not None:
        run_dir = Path(cfg.resume)
    else:
        run_dir, fresh = new_run_dir(cfg.run_root, cfg.name, cfg.run_name)
        if fresh is not None:
            cfg = dataclasses.replace(cfg, name=fresh)
    prepare_run_dir(run_dir)
    with RunLock(run_dir):  # one trainer per run directory
        if cfg.resume is not None:
            cfg = resumed_config(cfg, run_dir)
            check_online(cfg)
        return _train(cfg, run_dir, device, logger)


def _train(cfg: OnlineConfig, run_dir: Path, device: torch.device, logger) -> TrainResult:
    model = build_model(cfg, device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    average = parameter_average(model) if cfg.ema_decay > 0 else None
    progress, solver_state = Progress(), None
    if cfg.resume is not None and (run_dir / CHECKPOINT_NAME).is_file():
        progress, solver_state, _ = load_training_state(
            run_dir, model, optimizer, average, config=cfg
        )
    elif cfg.resume is not None:
        print(f"{run_dir}: no checkpoint yet; the run restarts from step 0", file=sys.stderr)
    text = json.dumps(to_dict(cfg), indent=2).encode()
    atomic_write(run_dir / "config.json", lambda f: f.write(text))
    log = MetricsLog(run_dir / "metrics.jsonl", resume_step=progress.step)
    heldout = build_heldout(
        cfg.env,
        cfg.evaluation,
        seed=cfg.seed,
        length=cfg.window,
        target=cfg.target,
        max_cycles=cfg.episodes.max_cycles,
    )
    own_logger = logger is None
    logger = logger if logger is not None else _open_logger(cfg, run_dir, progress.step)
    logger.log_config(to_dict(cfg))
    loop = _Loop(cfg, model, optimizer, device, heldout, logger, log, run_dir)
    loop.average, loop.progress, loop.solver_state = average, progress, solver_state
    logged = log.logged(progress.step, "eval")  # resuming a finished run: its last eval row
    if logged is not None:
        loop.last_eval = {**logged, "step": progress.step}
    try:
        with StopSignals() as loop.stop:  # SIGINT/SIGTERM: checkpoint at the next update
            loop.run()
    finally:
        if own_logger:
            logger.close()
        log.close()
    recording = getattr(logger, "path", None)
    return TrainResult(run_dir, loop.progress.step, loop.last_eval, recording, log.rows)


class _Loop:
    """The training loop's state between updates (kept small and explicit)."""

    def __init__(self, cfg, model, optimizer, device, heldout, logger, log, run_dir) -> None:
        self.cfg: OnlineConfig = cfg
        self.model: GraphIdentifier = model
        self.optimizer = optimizer
        self.device = device
        self.heldout: list[WindowBatch] = heldout
        self.logger = logger
        self.log: MetricsLog = log
        self.run_dir: Path = run_dir
        self.progress = Progress()
        self.last_eval: dict[str, float] = {}
        self.solver_state: SolverState | None = None
        self.average: GraphIdentifier | None = None
        self.stop: StopSignals | None = None

    def run(self) -> None:
        """Train from ``self.progress`` (and its warm start) to ``cfg.steps`` updates."""
        cfg = self.cfg
        bar = tqdm(
            total=cfg.steps,
            initial=self.progress.step,
            disable=not cfg.progress,
            unit="upd",
            mininterval=0.5,  # a readable log when stdout is a file
        )
        started, started_step = time.perf_counter(), self.progress.step
        team: list = []  # (env, policy) pairs, rebuilt when the robot count changes
        while self.progress.step < cfg.steps:
            rng = episode_rng(cfg.seed, self.progress.episode)
            episodes = draw_team(cfg.env, cfg.episodes, rng, cfg.envs_per_update)
            n = episodes[0].n_robots
            if not team or team[0][0].n_robots != n:  # possible_agents is fixed per instance
                for env, _ in team:
                    env.close()
                team = [make_env(cfg.env, n, cfg.episodes.max_cycles) for _ in episodes]
            wins = []
            for (env, _), episode in zip(team, episodes, strict=True):
                win = envs.TrajectoryWindow(env, length=cfg.window, target=cfg.target)
                win.reset(seed=episode.seed, options=episode.options)
                wins.append(win)
            skip = self.progress.episode_step  # > 0 only right after a resume
            t = 0
            while wins[0].agents and self.progress.step < cfg.steps:
                for (env, policy), win in zip(team, wins, strict=True):
                    win.step(policy(env))
                t += 1
                if not wins[0].ready or t <= skip:
                    continue
                self._update(team, wins, t, bar, started, started_step)
            if not wins[0].agents:  # the episode ended: the next one starts cold
                self.progress = Progress(self.progress.step, self.progress.episode + 1, 0)
                self.solver_state = None
        bar.close()
        for env, _ in team:
            env.close()
        if not self.last_eval or self.last_eval.get("step") != self.progress.step:
            self._evaluate()
        if self.progress.step != started_step:  # a finished run resumed has nothing to save
            self._checkpoint()

    def _update(self, team, wins, t, bar, started, started_step) -> None:
        cfg = self.cfg
        for group in self.optimizer.param_groups:
            group["lr"] = cfg.lr_at(self.progress.step)
        windows = [win.window() for win in wins]
        states_np = np.stack([w[0] for w in windows])
        target_np = np.stack([w[1] for w in windows])
        states = torch.from_numpy(states_np).to(self.device, torch.float32)
        target = torch.from_numpy(target_np).to(self.device, torch.float32)
        env = team[0][0]
        out = train_step(
            self.model,
            self.optimizer,
            states,
            target,
            solver_state=self.solver_state,
            grad_clip=cfg.grad_clip,
        )
        self.solver_state = out.solver_state  # the next window's warm start
        if self.average is not None:
            update_average(self.average, self.model, cfg.ema_decay)
        step = self.progress.step + 1
        self.progress = Progress(step, self.progress.episode, t)
        thr = cfg.evaluation.threshold
        f1 = float(metrics.f1(out.adj_hat, target, threshold=thr).mean())
        rate = (step - started_step) / max(time.perf_counter() - started, 1e-9)
        row = {
            "loss": out.loss,
            "f1": f1,
            "mae": float(metrics.mae(out.adj_hat, target).mean()),
            "alpha": float(out.alpha.mean()),
            "beta": float(out.beta.mean()),
            "solver_iterations": float(out.iterations.float().mean()),
            "n_robots": float(env.n_robots),
        }
        self.log.write(step, "train", row)
        self.logger.log_scalars(step, {**row, "steps_per_s": rate}, group="train")
        if step % cfg.log_every == 0:
            self.logger.log_step(
                step=step,
                sim_time=env.sim_time,
                positions=env.joint_state()[:, :2],
                true_adj=target_np[0],
                pred_adj=out.adj_hat[0].double().cpu().numpy(),
            )
        bar.update(1)
        bar.set_postfix(loss=f"{out.loss:.3g}", f1=f"{f1:.2f}", ups=f"{rate:.1f}")
        if cfg.eval_every and step % cfg.eval_every == 0:
            self._evaluate()
        if cfg.checkpoint_every and step % cfg.checkpoint_every == 0:
            self._checkpoint()
        if self.stop is not None and self.stop.requested is not None:
            self._checkpoint()
            bar.close()
            raise Interrupted(self.stop.requested, step, self.run_dir)

    def _checkpoint(self) -> None:
        self.log.sync()  # the rows the checkpoint covers are on disk before it is
        save_training_state(
            self.run_dir,
            self.model,
            self.optimizer,
            self.progress,
            config=to_dict(self.cfg),
            solver_state=self.solver_state,
            average=self.average,
        )

    def _evaluate(self) -> None:
        model = self.average if self.average is not None else self.model
        values = evaluate(model, self.heldout, threshold=self.cfg.evaluation.threshold)
        step = self.progress.step
        self.log.write(step, "eval", values)
        self.logger.log_scalars(step, values, group="eval")
        self.last_eval = {**values, "step": step}


def summary(result: TrainResult) -> str:
    """The lines `swarmgraph train` prints when it ends."""
    ev = result.final_eval
    lines = [
        f"run directory: {result.run_dir}",
        f"updates: {result.step}",
        "held-out: "
        + ", ".join(
            f"{k}={ev[k]:.4g}" for k in ("f1", "f1_at_k", "auroc", "mae", "l1_sum", "l1_sum_empty")
        ),
    ]
    if result.recording is not None:
        lines.append(f"open the recording: .venv/bin/rerun {result.recording}")
    return "\n".join(lines)


__all__ = ["TrainResult", "summary", "train_online"]
