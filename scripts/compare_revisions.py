"""Behaviour before and after a change: the same seeds give the same outputs, job by job.

    .venv/bin/python scripts/compare_revisions.py [--base 3f92f31] [--checks envs train ...]
        [--checkpoints more.pt ...]

The code of ``--base`` is exported with ``git archive`` into a temporary folder; every check of
`scripts/compare_probe.py` (envs trajectories, shipped checkpoints' outputs, `swarmgraph
train`, `record` + `train-offline`, the Gaussian training, `train-motion`, `evaluate` on every
protocol, `monitor`) then runs once with that code and once with the working tree, each in a
fresh process of this venv, at toy size. The table says, item by item, whether the two digests
are equal (SHA-256 of tensor bytes, metrics rows, CSV text; metadata such as versions, times
and provenance excluded). Exit status 1 if any item differs or is missing.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "scripts" / "compare_probe.py"


def export(rev: str, dest: Path) -> Path:
    """The tree of ``rev`` (git archive) under ``dest``."""
    tar = dest / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(tar), rev], check=True)
    with tarfile.open(tar) as t:
        t.extractall(dest / "tree", filter="data")
    return dest / "tree"


def probe(tree: Path, checks: list[str], out: Path, extra: list[Path]) -> dict:
    """Run the probe with the packages of ``tree``; configs read into one layout."""
    extra_paths = os.pathsep.join(str(p.resolve()) for p in extra)
    env = {**os.environ, "PYTHONPATH": str(tree), "COMPARE_EXTRA_CHECKPOINTS": extra_paths}
    subprocess.run([sys.executable, str(PROBE), str(out), *checks], cwd=tree, env=env, check=True)
    raw = json.loads(out.read_text())
    return {c: {k: _canonical(v) for k, v in items.items()} if isinstance(items, dict) else items
            for c, items in raw.items()}  # fmt: skip


def _canonical(value: object) -> object:
    """A probe's config text (``json:...``) as the digest of the config with every identifier
    config in it read by this tree's code (:meth:`IdentifierConfig.from_dict` takes the flat
    layout of older code and the one by part), so a layout change alone is not a difference."""
    if not (isinstance(value, str) and value.startswith("json:")):
        return value
    from identifier import IdentifierConfig

    def read(raw: dict) -> dict:
        return dataclasses.asdict(IdentifierConfig.from_dict(raw))

    obj = json.loads(value.removeprefix("json:"))
    if isinstance(obj.get("identifier"), dict):
        obj["identifier"] = read(obj["identifier"])
    elif "identifier" not in obj:
        obj = read(obj)
    text = json.dumps(obj, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def main() -> None:
    """Probe both sides and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="3f92f31", help="the revision to compare against")
    ap.add_argument("--checks", nargs="*", default=[], help="subset of the probe's checks")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    ap.add_argument("--checkpoints", type=Path, nargs="*", default=[],
                    help="more checkpoints for both codes (beside checkpoints/*.pt)")  # fmt: skip
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = export(args.base, Path(tmp))
        before = probe(base_tree, args.checks, Path(tmp) / "before.json", args.checkpoints)
        after = probe(ROOT, args.checks, Path(tmp) / "after.json", args.checkpoints)
    assert before.pop("_code") != after.pop("_code"), "both sides imported the same code"
    lines = [f"| check | item | {args.base} vs working tree |", "| --- | --- | --- |"]
    bad = 0
    for check in sorted(set(before) | set(after)):
        a, b = before.get(check, {}), after.get(check, {})
        for item in sorted(set(a) | set(b)):
            same = item in a and item in b and a[item] == b[item] and item != "error"
            bad += not same
            verdict = "equal" if same else f"DIFFERENT ({a.get(item)!r} vs {b.get(item)!r})"
            lines.append(f"| {check} | {item} | {verdict} |")
    lines.append(f"\n{bad} of {len(lines) - 2} items differ")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
