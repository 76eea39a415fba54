"""Bad input across the public surface: a clear exception naming the argument and the value.

The table (tests/bad_input_cases*.py) is the documentation too: docs/reliability.md lists it
with the messages actually raised (`scripts/bad_input_table.py`). Each row is what a user
might pass, the exception they get, and a pattern its message must match. None may crash,
hang, return NaN or silently fix the input, and every pattern is specific: it matches its
own row's message and no other row's.
"""

from __future__ import annotations

import contextlib
import io
import re
import warnings
from pathlib import Path

import pytest
import torch
from bad_input_cases import ENV_CASES, IDENTIFIER_CASES, Case
from bad_input_cases_training import TRAINING_CASES

CASES: list[Case] = [*ENV_CASES, *IDENTIFIER_CASES, *TRAINING_CASES]
MIN_ROWS = 120


def raised(case: Case, tmp_path: Path) -> tuple[BaseException | None, str]:
    """Run one case; return the exception raised (None if none) and its message.

    A ``SystemExit``'s message is what the command printed on stderr, whitespace collapsed.
    """
    _, call, _, _ = case
    tmp_path.mkdir(parents=True, exist_ok=True)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                call(tmp_path)
            except BaseException as exc:  # SystemExit and KeyboardInterrupt included
                if isinstance(exc, SystemExit):
                    return exc, " ".join(err.getvalue().replace("│", " ").split())
                return exc, str(exc)
    return None, "NOT REFUSED"


MESSAGES: dict[str, str] = {}


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(case: Case, tmp_path: Path) -> None:
    what, _, error, pattern = case
    if what == "cuda without a GPU" and torch.cuda.is_available():
        pytest.skip("a GPU is present")
    exc, message = raised(case, tmp_path)
    assert type(exc) is error, f"{what}: expected {error.__name__}, got {exc!r}"
    if isinstance(exc, SystemExit):
        assert exc.code not in (0, None)
    assert re.search(pattern, message), f"{what}: {message}"
    MESSAGES[what] = message


def test_the_table_is_large_and_its_rows_distinct() -> None:
    names = [c[0] for c in CASES]
    assert len(CASES) >= MIN_ROWS
    assert len(set(names)) == len(names)


def test_every_pattern_is_specific(tmp_path: Path) -> None:
    """A pattern that also accepts another row's message (``"n = 1|1"``) tests nothing."""
    for i, case in enumerate(CASES):
        if case[0] not in MESSAGES:  # run alone: compute the messages here
            MESSAGES[case[0]] = raised(case, tmp_path / str(i))[1]
    loose = []
    for what, _, _, pattern in CASES:
        assert len(pattern) >= 12 and "|" not in pattern.replace(r"\|", ""), what
        others = [w for w, m in MESSAGES.items() if w != what and re.search(pattern, m)]
        if others:
            loose.append(f"{what!r} also matches {others}")
    assert not loose, "\n".join(loose)


def test_docs_list_every_case_in_order() -> None:
    """docs/reliability.md is regenerated (scripts/reliability_doc.py) when the table changes."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "reliability.md").read_text()
    rows = re.findall(r"^\| (.+?) \| `\w+` \(expected `\w+`\) \|", page, flags=re.M)
    assert rows == [c[0] for c in CASES], "run .venv/bin/python scripts/reliability_doc.py"
