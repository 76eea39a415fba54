"""Regenerate docs/reliability.md. Every number on the page is measured by this command (the
functions of scripts/reliability_measure.py and scripts/bad_input_table.py, named above
each table) or read from a file that says which command wrote it, and quoted as such.

    .venv/bin/python scripts/reliability_doc.py          # writes docs/reliability.md
"""

from __future__ import annotations

import math
import platform
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "scripts"))

import bad_input_table  # noqa: E402
import reliability_measure as measure  # noqa: E402
import test_crash_resume  # noqa: E402
from test_bad_input import CASES  # noqa: E402

from training.core.runtime import MIN_FREE_BYTES  # noqa: E402

COMMAND = ".venv/bin/python scripts/reliability_doc.py"
LINK_FAULTS = ROOT / "benchmarks" / "results" / "link_faults.md"
TEMPLATE = ROOT / "scripts" / "reliability_doc.md"


def _link_faults() -> dict[str, str]:
    """The link-fault table and its command, quoted from benchmarks/results/link_faults.md."""
    text = LINK_FAULTS.read_text()
    command = re.search(r"^`(\.venv/bin/python benchmarks/link_faults\.py[^`]*)`", text, re.M)
    table = [line for line in text.splitlines() if line.startswith("|")]
    header = [c.strip() for c in table[0].strip("|").split("|")]
    at_recall, at_false = header.index("recall (≤ 3 windows)"), header.index("false-alarm rate")
    verdicts = []
    for line in table[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        recall, false_alarms = cells[at_recall], cells[at_false]
        met = float(recall) >= 0.9 and float(false_alarms) <= 0.05
        verdicts.append(
            f"- {cells[0]}, d = {cells[1]}: recall {recall}, false alarms {false_alarms}: "
            f"{'met' if met else 'missed'}"
        )
    return {
        "link_command": command.group(1) if command else "(no command recorded)",
        "link_table": "\n".join(table),
        "link_verdicts": "\n".join(verdicts),
    }


def _standard_error() -> str:
    """√(k_d / (k_p · d · dt)), the coupling's relative standard error before the graph factor."""
    rows = [(1.0, 2.0, d, 0.04) for d in (500, 1000, 2000)] + [(5.0, 1.0, 250, 0.04)]
    return ", ".join(
        f"{math.sqrt(kd / (kp * d * dt)):.3f} at d = {d} (k_p = {kp:g}, k_d = {kd:g})"
        for kp, kd, d, dt in rows
    )


def build() -> str:
    """The page, measured now."""
    started = time.perf_counter()
    values = {
        "command": COMMAND,
        "machine": f"{platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, {sys.platform}",
        "n_cases": str(len(CASES)),
        "bad_input_table": "\n".join(bad_input_table.rows()),
        "min_free_mib": f"{MIN_FREE_BYTES / 2**20:.0f}",
        "kills": str(test_crash_resume.KILLS),
        "crash_steps": str(test_crash_resume.STEPS),
        "crash_every": str(test_crash_resume.EVERY),
        "refusals": "\n".join(measure.refusals()),
        "bit_flips": "\n".join(measure.bit_flips()),
        "metrics_cuts": "\n".join(measure.metrics_cut_kills()),
        "standard_error": _standard_error(),
        **_link_faults(),
    }
    values["elapsed"] = f"{time.perf_counter() - started:.0f}"
    page = TEMPLATE.read_text()
    for key, value in values.items():
        page = page.replace("{{" + key + "}}", value)
    missing = re.findall(r"\{\{(\w+)\}\}", page)
    if missing:
        raise KeyError(f"template fields without a value: {missing}")
    return page


def main() -> None:
    """Write docs/reliability.md."""
    page = build()
    (ROOT / "docs" / "reliability.md").write_text(page)
    print(f"wrote docs/reliability.md ({len(page.splitlines())} lines)")


if __name__ == "__main__":
    main()
