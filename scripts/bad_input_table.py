"""Print the bad-input table of tests/test_bad_input.py as markdown, with the real messages.

.venv/bin/python scripts/bad_input_table.py > docs/bad_input_table.md
"""

from __future__ import annotations

import sys
import tempfile
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_bad_input import CASES


def main() -> None:
    """Run every case and print one markdown row per case."""
    print("| input | exception | message |")
    print("| --- | --- | --- |")
    for what, call, error, _ in CASES:
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                call(Path(tmp))
            except BaseException as exc:
                name = type(exc).__name__
                text = "(argparse usage error, exit 2)" if name == "SystemExit" else str(exc)
            else:
                name, text = "none", "NOT REFUSED"
        text = text.replace("|", "\\|").replace("\n", " ")[:160]
        print(f"| {what} | `{name}` (expected `{error.__name__}`) | {text} |")


if __name__ == "__main__":
    main()
