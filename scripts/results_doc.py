"""Regenerate docs/results.md from its template and the tables the commands wrote.

The prose lives in scripts/results_doc.md; every table on the page is pasted, unchanged, from
the file the command named above it wrote: ``results/<protocol>.md`` (``swarmgraph evaluate``),
``benchmarks/results/*.md`` (the benchmarks) and ``docs/motion_ablation.md``
(``scripts/motion_ablation.py``). A template line ``{{include:PATH}}`` is replaced by the file
at PATH (relative to the repository root), its first heading dropped.

    swarmgraph evaluate --graphs 4                 # results/*.md and docs/*.png
    .venv/bin/python scripts/results_doc.py        # writes docs/results.md
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "scripts" / "results_doc.md"
INCLUDE = re.compile(r"^\{\{include:([^}]+)\}\}$", re.M)


def included(template: str) -> list[str]:
    """The paths the template includes, in order."""
    return INCLUDE.findall(template)


def _body(path: Path) -> str:
    """A generated file without its first heading line (the template gives the heading)."""
    lines = path.read_text().strip("\n").splitlines()
    if lines and lines[0].startswith("#"):
        lines = lines[1:]
    return "\n".join(lines).strip("\n")


def render(template: str, root: Path = ROOT) -> str:
    """The page: ``template`` with every include replaced.

    Raises:
        FileNotFoundError: an included file is missing (name it and the command that writes it).
    """
    missing = [p for p in included(template) if not (root / p).is_file()]
    if missing:
        raise FileNotFoundError(
            f"results_doc: included files missing: {missing}; run the command named above "
            "each in scripts/results_doc.md first"
        )
    return INCLUDE.sub(lambda m: _body(root / m.group(1)), template)


def main() -> None:
    """Write docs/results.md."""
    from training.evaluation.results import write_text  # atomic, as the tables were written

    page = render(TEMPLATE.read_text())
    write_text(ROOT / "docs" / "results.md", page)
    print(f"wrote docs/results.md ({len(page.splitlines())} lines)")


if __name__ == "__main__":
    main()
