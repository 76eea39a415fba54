"""Print the bad-input table of tests/test_bad_input.py as markdown, with the real messages.

.venv/bin/python scripts/bad_input_table.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_bad_input import CASES, raised


def rows() -> list[str]:
    """One markdown row per case: input, exception (and the one expected), message."""
    out = ["| input | exception | message |", "| --- | --- | --- |"]
    for i, case in enumerate(CASES):
        what, _, error, _ = case
        with tempfile.TemporaryDirectory() as tmp:
            exc, text = raised(case, Path(tmp) / str(i))
        name = type(exc).__name__ if exc is not None else "none"
        text = text.replace(tmp, "TMP").replace("|", "\\|").replace("\n", " ")[:160]
        out.append(f"| {what} | `{name}` (expected `{error.__name__}`) | {text} |")
    return out


def main() -> None:
    """Print the table."""
    print("\n".join(rows()))


if __name__ == "__main__":
    main()
