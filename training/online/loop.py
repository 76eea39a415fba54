"""The online training loop: a team of scripted episodes, one Adam update per env step.

Every env step once the windows are full gives one batch (one window per episode of the
:class:`training.windows.Team`) and one :func:`training.core.step.train_step` against the
envs' ground-truth graphs. Episode ``e`` is ``draw_team(..., episode_rng(seed, e))``, so after
a resume the episode in progress is replayed up to the checkpoint and training continues
exactly as an uninterrupted run would.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from identifier import GraphIdentifier, SolverState, metrics
from training.core.checkpointing import Progress, save_training_state
from training.core.config import to_dict
from training.core.heldout import WindowBatch, evaluate
from training.core.metrics_log import MetricsLog
from training.core.model import average_parameters
from training.core.runtime import Interrupted, StopSignals, episode_rng
from training.core.step import StepOutput, train_step
from training.online.config import OnlineConfig
from training.windows import Team, draw_team

__all__ = ["Model", "TrainingLoop"]


@dataclass
class Model:
    """What is trained: the identifier, its optimiser and its parameter average (or None)."""

    net: GraphIdentifier
    optimizer: torch.optim.Optimizer
    average: GraphIdentifier | None


@dataclass
class TrainingLoop:
    """The loop's state between updates (kept small and explicit).

    Attributes:
        cfg: the run configuration.
        model: what is trained.
        heldout: the held-out windows, one batch per robot count.
        logger: the Rerun logger (or a NullLogger).
        log: the run's metrics log.
        run_dir: the run directory (checkpoints go there).
        progress: where the run stands (a resumed run starts at its checkpoint's).
        solver_state: the warm start of the next window (None: cold).
        last_eval: the latest held-out metrics, with their ``step``.
        seconds: wall time of the loop (``loop``: every update and checkpoint, the held-out
            evaluations excluded) and of the evaluations (``eval``); ``loop_cpu`` and
            ``eval_cpu`` the same in process CPU time.
        provenance: what every checkpoint records of where it comes from
            (:func:`training.core.provenance.provenance`).
    """

    cfg: OnlineConfig
    model: Model
    heldout: list[WindowBatch]
    logger: Any
    log: MetricsLog
    run_dir: Path
    progress: Progress = field(default_factory=Progress)
    solver_state: SolverState | None = None
    last_eval: dict[str, float] = field(default_factory=dict)
    seconds: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(("loop", "eval", "loop_cpu", "eval_cpu"), 0.0)
    )
    provenance: dict[str, Any] = field(default_factory=dict)
    _params: tuple[list[torch.Tensor], list[torch.Tensor]] | None = field(default=None, init=False)

    def _parameter_lists(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """The net's and the average's parameters (the average's empty without one), listed
        once: walking the modules every update costs more than the parameter average itself."""
        if self._params is None:
            average = self.model.average
            self._params = (list(self.model.net.parameters()),
                            [] if average is None else list(average.parameters()))  # fmt: skip
        return self._params

    def run(self) -> None:
        """Train from :attr:`progress` to ``cfg.steps`` updates; SIGINT/SIGTERM checkpoint at
        the next update and raise :class:`training.core.runtime.Interrupted`."""
        cfg, start, start_cpu = self.cfg, time.perf_counter(), time.process_time()
        started_step = self.progress.step
        bar = tqdm(total=cfg.steps, initial=started_step, disable=not cfg.progress, unit="upd",
                   mininterval=0.5)  # fmt: skip  # mininterval: a readable log when piped
        team = Team(cfg.env, length=cfg.window, target=cfg.target,
                    max_cycles=cfg.episodes.max_cycles)  # fmt: skip
        with StopSignals() as stop:  # SIGINT/SIGTERM: checkpoint at the next update
            try:
                while self.progress.step < cfg.steps:
                    self._episode(team, bar, stop, (start, started_step))
            finally:
                bar.close()
                team.close()
            if not self.last_eval or self.last_eval.get("step") != self.progress.step:
                self._evaluate()
            if self.progress.step != started_step:  # a finished run resumed: nothing to save
                self._checkpoint()
        self.seconds["loop"] = time.perf_counter() - start - self.seconds["eval"]
        self.seconds["loop_cpu"] = time.process_time() - start_cpu - self.seconds["eval_cpu"]

    def _episode(
        self, team: Team, bar: tqdm, stop: StopSignals, started: tuple[float, int]
    ) -> None:
        """One team episode (from its replayed part after a resume) until it ends or the run
        has its updates."""
        cfg = self.cfg
        rng = episode_rng(cfg.seed, self.progress.episode)
        team.start(draw_team(cfg.env, cfg.episodes, rng, cfg.envs_per_update))
        skip, t = self.progress.episode_step, 0  # skip > 0 only right after a resume
        while team.running and self.progress.step < cfg.steps:
            team.step()
            t += 1
            if team.ready and t > skip:
                self._update(team, t, bar, started)
                if stop.requested is not None:
                    self._checkpoint()
                    raise Interrupted(stop.requested, self.progress.step, self.run_dir)
        if not team.running:  # the episode ended: the next one starts cold
            self.progress = Progress(self.progress.step, self.progress.episode + 1, 0)
            self.solver_state = None

    def _update(self, team: Team, t: int, bar: tqdm, started: tuple[float, int]) -> None:
        cfg = self.cfg
        for group in self.model.optimizer.param_groups:
            group["lr"] = cfg.lr_at(self.progress.step)
        states_np, target_np = team.windows()
        params, averaged = self._parameter_lists()
        device = params[0].device
        states = torch.from_numpy(states_np).to(device, torch.float32)
        target = torch.from_numpy(target_np).to(device, torch.float32)
        out = train_step(self.model.net, self.model.optimizer, states, target,
                         solver_state=self.solver_state, grad_clip=cfg.grad_clip,
                         params=params)  # fmt: skip
        self.solver_state = out.solver_state  # the next window's warm start
        if self.model.average is not None:
            average_parameters(averaged, params, cfg.ema_decay)
        step = self.progress.step + 1
        self.progress = Progress(step, self.progress.episode, t)
        rate = (step - started[1]) / max(time.perf_counter() - started[0], 1e-9)
        row = self._log_update(step, out, target, team, rate)
        if step % cfg.log_every == 0:
            env = team.env
            self.logger.log_step(step=step, sim_time=env.sim_time,
                                 positions=env.joint_state()[:, :2], true_adj=target_np[0],
                                 pred_adj=out.adj_hat[0].double().cpu().numpy())  # fmt: skip
        bar.update(1)
        bar.set_postfix(loss=f"{out.loss:.3g}", f1=f"{row['f1']:.2f}", ups=f"{rate:.1f}")
        if cfg.eval_every and step % cfg.eval_every == 0:
            self._evaluate()
        if cfg.checkpoint_every and step % cfg.checkpoint_every == 0:
            self._checkpoint()

    def _log_update(
        self, step: int, out: StepOutput, target: torch.Tensor, team: Team, rate: float
    ) -> dict[str, float]:
        """The update's metrics row, to the metrics log and (with ``rate``, updates/s) to
        Rerun."""
        thr = self.cfg.evaluation.threshold
        row = {
            "loss": out.loss,
            "f1": float(metrics.f1(out.adj_hat, target, threshold=thr).mean()),
            "mae": float(metrics.mae(out.adj_hat, target).mean()),
            "alpha": float(out.alpha.mean()),
            "beta": float(out.beta.mean()),
            "solver_iterations": float(out.iterations.float().mean()),
            "n_robots": float(team.env.n_robots),
        }
        self.log.write(step, "train", row)
        self.logger.log_scalars(step, {**row, "steps_per_s": rate}, group="train")
        return row

    def _checkpoint(self) -> None:
        self.log.sync()  # the rows the checkpoint covers are on disk before it is
        save_training_state(
            self.run_dir,
            self.model.net,
            self.model.optimizer,
            self.progress,
            config=to_dict(self.cfg),
            solver_state=self.solver_state,
            average=self.model.average,
            provenance=self.provenance,
        )

    def _evaluate(self) -> None:
        start, start_cpu = time.perf_counter(), time.process_time()
        model = self.model.average if self.model.average is not None else self.model.net
        values = evaluate(model, self.heldout, threshold=self.cfg.evaluation.threshold)
        step = self.progress.step
        self.log.write(step, "eval", values)
        self.logger.log_scalars(step, values, group="eval")
        self.last_eval = {**values, "step": step}
        self.seconds["eval"] += time.perf_counter() - start
        self.seconds["eval_cpu"] += time.process_time() - start_cpu


def data_description(cfg: OnlineConfig) -> str:
    """The run's training windows in words, generated from its config (checkpoint provenance)."""
    ep = cfg.episodes
    draw = (
        f"desired distance U{list(ep.desired_distance)} m, spawn square U{list(ep.spawn_size)} m"
        if cfg.env == "flocking"
        else f"Erdős–Rényi p U{list(ep.edge_probability)}"
    )
    return (
        f"online {cfg.env} episodes under the scripted policy: n in {list(ep.n_robots)}, "
        f"{draw}, {ep.max_cycles} steps each, {cfg.envs_per_update} episodes per update, "
        f"windows of {cfg.window} steps (target: {cfg.target} graph), one update per env step"
    )
