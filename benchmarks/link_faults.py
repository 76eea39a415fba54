"""Link-failure detection on FormationEnv: recall, false alarms and delay per identifier.

Every episode (n = 50, p = 0.2, slots on a 4 m ring) gets scheduled outages of 10 % of its
nominal links, each lasting 5 windows and starting within the two windows after the 3 baseline
windows. Thresholds (collapse ratio, confirm windows, baseline kind, smoothing over the last
1 or 2 windows) are chosen per identifier and window length on the calibration seeds only
(highest mean recall with <= 5 % mean false alarms), then frozen and scored on the test seeds.
One rollout per (seed, window) feeds every identifier, so they see the same trajectories.

    .venv/bin/python benchmarks/link_faults.py            # writes benchmarks/results/link_faults.md
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time
from pathlib import Path

import numpy as np
import torch

from training.monitor import (
    Identify,
    LinkMonitor,
    MonitorConfig,
    MonitoredEpisode,
    MonitorResult,
    NominalLeastSquares,
    detection_metrics,
    learned_identifier,
)

RATIOS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
CONFIRMS = (1, 2)
BASELINES = ("population", "link")
SMOOTHS = (1, 2)


def rollout(cfg: MonitorConfig, checkpoint: str | None) -> dict[str, MonitorResult]:
    """One episode; the raw weights of every identifier per window (thresholds applied later)."""
    ep = MonitoredEpisode(cfg)
    idents: dict[str, Identify] = {
        "least-squares": NominalLeastSquares(ep.nominal, ep.env.dt, ridge=cfg.ridge)
    }
    if checkpoint is not None:
        idents["learned (weights)"] = learned_identifier(checkpoint, "weights")
        try:  # models with pair logits (the motion encoder) also report per-pair probabilities
            idents["learned (probability)"] = learned_identifier(checkpoint, "probability")
        except ValueError:
            pass
    i, j = ep.links.T
    weights: dict[str, list[np.ndarray]] = {k: [] for k in idents}
    ends = []
    for t, states, _, _ in ep:
        ends.append(t)
        for name, fn in idents.items():
            adj = fn(states)
            weights[name].append(0.5 * (adj[i, j] + adj[j, i]))
    empty = np.zeros((len(ends), len(i)), dtype=bool)
    return {
        k: MonitorResult(ep.links, np.asarray(ends), empty, ep.outages, cfg.window,
                         cfg.baseline_windows, np.stack(w))
        for k, w in weights.items()
    }  # fmt: skip


def replay(
    raw: MonitorResult, ratio: float, confirm: int, baseline: str, smooth: int = 1
) -> MonitorResult:
    """Alarms of a LinkMonitor with these thresholds on recorded weights."""
    n = int(raw.links.max()) + 1
    stream = iter(raw.weights)

    def identify(_: np.ndarray) -> np.ndarray:
        adj = np.zeros((n, n))
        adj[raw.links[:, 0], raw.links[:, 1]] = next(stream)
        return adj + adj.T

    nominal = np.zeros((n, n))
    nominal[raw.links[:, 0], raw.links[:, 1]] = 1.0
    mon = LinkMonitor(nominal + nominal.T, identify=identify, collapse_ratio=ratio,
                      confirm_windows=confirm, baseline_windows=raw.baseline_windows,
                      baseline=baseline, smooth_windows=smooth)  # type: ignore[arg-type]  # fmt: skip
    active = []
    for _ in raw.weights:
        mon.update(np.zeros(0))
        active.append(mon.active.copy())
    return dataclasses.replace(raw, active=np.stack(active))


def calibrate(
    raws: list[MonitorResult], smooths: tuple[int, ...] = SMOOTHS
) -> tuple[float, int, str, int]:
    """Highest mean recall over the calibration episodes with mean false-alarm rate <= 5 %
    (ties: fewer false alarms, then less smoothing); if no setting gets there, the one with the
    fewest false alarms."""
    scored = []
    for r, c, b, k in itertools.product(RATIOS, CONFIRMS, BASELINES, smooths):
        ms = [detection_metrics(replay(raw, r, c, b, k)) for raw in raws]
        recall = float(np.mean([m["recall"] for m in ms]))
        false_alarms = float(np.mean([m["false_alarm_rate"] for m in ms]))
        ok = false_alarms <= 0.05
        key = (ok, recall if ok else 0.0, -false_alarms, -k)
        scored.append((key, (r, c, b, k)))
    return max(scored)[1]


def table(args: argparse.Namespace, rows: list, ckpt: str | None, elapsed: float) -> str:
    """The markdown report of :func:`main`'s rows."""
    lines = [
        "# Link-failure detection (benchmarks/link_faults.py)",
        "",
        "`.venv/bin/python benchmarks/link_faults.py "
        f"--windows {' '.join(map(str, args.windows))} --calibration-seed "
        f"{' '.join(map(str, args.calibration_seed))} --seeds {' '.join(map(str, args.seeds))} "
        f"--smooth {' '.join(map(str, args.smooth))}` ({elapsed:.0f} s, learned checkpoint: "
        f"`{ckpt}`)",
        "",
        "FormationEnv n = 50, p = 0.2, ring radius 4 m, σ = 4 m/s² noise; 10 % of the nominal "
        "links (≈ 22) down for 5 windows each. Thresholds (collapse ratio, confirm windows, "
        "baseline kind, smoothing: the weight compared is the mean of the link's last k windows) "
        "chosen on the calibration seeds; metrics are means over the test seeds (delay p90: mean "
        "of per-seed p90).",
        "",
        "| identifier | window (steps / s) | collapse ratio | confirm | baseline | smoothing | "
        "recall (≤ 3 windows) | false-alarm rate | links with a false alarm | delay median | "
        "delay p90 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, d, (r, c, b, k), m in rows:
        lines.append(
            f"| {name} | {d} / {d * 0.04:.0f} | {r} | {c} | {b} | {k} | {m['recall']:.3f} | "
            f"{m['false_alarm_rate']:.4f} | {m['false_alarm_links']:.3f} | "
            f"{m['delay_median']:.1f} | {m['delay_p90']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    """Calibrate, test and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, nargs="+", default=[500, 1000, 2000])
    ap.add_argument("--calibration-seed", type=int, nargs="+", default=[100, 101, 102],
                    help="seeds whose episodes choose the thresholds (pooled)")  # fmt: skip
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--smooth", type=int, nargs="+", default=list(SMOOTHS),
                    help="smoothing windows the calibration may choose from")  # fmt: skip
    ap.add_argument("--checkpoint", default=None, help="learned identifier (default: shipped)")
    ap.add_argument("--out", default="benchmarks/results/link_faults.md")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ckpt = args.checkpoint
    for cand in ("checkpoints/motion.pt", "checkpoints/formation.pt"):
        ckpt = ckpt or (cand if Path(cand).is_file() else None)
    started = time.perf_counter()
    rows = []
    for d in args.windows:
        base = MonitorConfig(window=d, rerun="none")
        cals = [rollout(dataclasses.replace(base, seed=s), ckpt) for s in args.calibration_seed]
        chosen = {k: calibrate([c[k] for c in cals], tuple(args.smooth)) for k in cals[0]}
        tests = [rollout(dataclasses.replace(base, seed=s), ckpt) for s in args.seeds]
        for name, setting in chosen.items():
            ms = [detection_metrics(replay(t[name], *setting)) for t in tests]
            mean = {k: float(np.nanmean([m[k] for m in ms])) for k in ms[0]}
            rows.append((name, d, setting, mean))
            r, c, b, k = setting
            print(f"{name:21s} d={d:5d} ({d * 0.04:5.0f} s) ratio={r} confirm={c} {b:10s} "
                  f"smooth={k} recall={mean['recall']:.3f} FA={mean['false_alarm_rate']:.4f} "
                  f"FA-links={mean['false_alarm_links']:.3f} delay med={mean['delay_median']:.1f} "
                  f"p90={mean['delay_p90']:.1f}", flush=True)  # fmt: skip
    elapsed = time.perf_counter() - started
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(table(args, rows, ckpt, elapsed))
    print(f"wrote {args.out} ({elapsed:.0f} s)")


if __name__ == "__main__":
    main()
