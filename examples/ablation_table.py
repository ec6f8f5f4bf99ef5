"""An ablation table and its report from Python, as ``maconav ablate`` and
``maconav report`` make them.

    python examples/ablation_table.py [suite] [episodes] [workers]

Runs the rows ``full``, ``no-planner`` and ``no-executor`` on the same episodes (in
``workers`` processes), prints the paper's columns with 95% bootstrap intervals, says
which metrics each row moved beyond the full row's intervals, and writes a Markdown
report with figures to ``runs/example-ablation/report/``. Worker processes re-import
this file, which is why everything runs under ``if __name__ == "__main__"``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from maconav.config import RunConfig
from maconav.eval.ablation_tables import moved_beyond, run_ablations, too_few_to_compare
from maconav.eval.metrics import format_table
from maconav.eval.report import write_report


def main(suite: str = "chain-3", episodes: int = 10, workers: int = 2) -> Path:
    out = Path("runs/example-ablation")
    config = RunConfig(suite=suite, episodes=episodes)
    rows = run_ablations(config, ["full", "no-planner", "no-executor"], out, workers=workers)
    print(format_table({r.name: r.metrics for r in rows}, {r.name: r.intervals for r in rows}))
    full = rows[0]
    for row in rows[1:]:
        too_few = too_few_to_compare(row, full)  # tiny runs give intervals like [155, 155]
        print(f"{row.name}: {too_few}" if too_few is not None else
              f"{row.name}: beyond full's intervals: {', '.join(moved_beyond(row, full))}")
    report = write_report([out / r.name for r in rows], out / "report")
    print(f"report: {report}")
    return report


if __name__ == "__main__":
    args = sys.argv[1:]
    main(args[0] if args else "chain-3", int(args[1]) if len(args) > 1 else 10,
         int(args[2]) if len(args) > 2 else 2)
