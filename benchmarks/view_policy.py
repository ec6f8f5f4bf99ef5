"""Every-step against on-demand views: SR, KPA, NL, panoramas per action, mission_s.

Runs ``maconav eval --json`` for each suite and view policy (rule-based stack, the
Limo timing profile) and prints a Markdown table with the relative change of
``mission_s``:

    python benchmarks/view_policy.py [--suites indoor-mixed,chain-3] [--episodes 200]
        [--out runs/view-policy]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

POLICIES = ("every-step", "on-demand")


def evaluate(suite: str, policy: str, episodes: int, out: Path) -> dict[str, float]:
    done = subprocess.run(
        [sys.executable, "-m", "maconav.cli", "eval", "--suite", suite, "--episodes",
         str(episodes), "--view-policy", policy, "--json", "--out", str(out / f"{suite}-{policy}")],
        capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", default="indoor-mixed,chain-3")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("runs/view-policy"))
    args = parser.parse_args()
    print("| suite | view policy | SR % | KPA % | NL | panoramas / action | view turns "
          "| mission_s | Δ mission_s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for suite in args.suites.split(","):
        base = None
        for policy in POLICIES:
            m = evaluate(suite, policy, args.episodes, args.out)
            base = base or m["mission_s"]
            change = f"{100 * (m['mission_s'] / base - 1):+.1f} %"
            print(f"| {suite} | {policy} | {100 * m['SR']:.1f} | {100 * m['KPA']:.1f} "
                  f"| {m['NL']:.1f} | {m['panoramas_per_action']:.3f} | {m['view_turns']:.1f} "
                  f"| {m['mission_s']:.0f} | {change} |", flush=True)


if __name__ == "__main__":
    main()
