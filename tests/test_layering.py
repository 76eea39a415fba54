"""The dependency rule between the three packages, checked in fresh interpreters.

envs      -> numpy, gymnasium, pettingzoo, pymunk; never torch or rerun
identifier-> torch only; never envs, pymunk, pettingzoo or rerun
training  -> joins them; the only importer of rerun
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

FORBIDDEN = {
    "envs": {"torch", "rerun", "identifier", "training"},
    "identifier": {"envs", "pymunk", "pettingzoo", "rerun", "training", "gymnasium"},
}


def _modules_after_import(package: str) -> set[str]:
    code = (
        "import json, sys\n"
        f"import {package}\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    return set(json.loads(out.strip().splitlines()[-1]))


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_does_not_import_forbidden_modules(package: str) -> None:
    loaded = _modules_after_import(package)
    assert package in loaded
    leaked = FORBIDDEN[package] & loaded
    assert not leaked, f"import {package} pulled in {sorted(leaked)}"


def test_rerun_is_imported_only_under_training() -> None:
    """No source file outside training/ mentions an import of rerun."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    offenders = []
    for package in ("envs", "identifier"):
        for path in (root / package).rglob("*.py"):
            text = path.read_text()
            if "import rerun" in text or "from rerun" in text:
                offenders.append(str(path.relative_to(root)))
    assert offenders == []
