"""scripts/results_doc.py: docs/results.md is its template with the commands' tables pasted in."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import results_doc  # noqa: E402


def test_includes_are_pasted_without_their_heading(tmp_path: Path) -> None:
    (tmp_path / "a.md").write_text("### a (3 s)\n\n| x |\n|---|\n| 1 |\n")
    page = results_doc.render("# Page\n\n{{include:a.md}}\n\nafter\n", root=tmp_path)
    assert page == "# Page\n\n| x |\n|---|\n| 1 |\n\nafter\n"


def test_a_missing_table_is_an_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"results/physical\.md"):
        results_doc.render("{{include:results/physical.md}}\n", root=tmp_path)


def test_the_template_includes_only_files_that_a_named_command_writes() -> None:
    paths = results_doc.included(results_doc.TEMPLATE.read_text())
    protocols = {"formation", "flocking", "physical", "flocking-outages", "size"}
    assert {f"results/{p}.md" for p in protocols} <= set(paths)
    for path in paths:
        if path.startswith("results/"):
            assert Path(path).stem in protocols, path
        else:  # committed outputs of the benchmarks and scripts
            assert (ROOT / path).is_file(), path
