"""The fault matrix: one chain-3 episode (seed 0) per fault, over real HTTP, as a table.

    python benchmarks/llm_faults.py

The faults, the server and the episode are those of ``tests/test_llm_fault_episodes.py``
(the executor on a local scripted server that answers the minimal valid reply, the
other roles rule-based): 429 with ``retry-after-ms`` or ``retry-after``, 503, a reply
hung past the read timeout, broken JSON, JSON that violates the schema,
``finish_reason: length``, a refusal, a hallucinated vertex id, a server down for good,
garbage on every call and a spending cap. Each row shows the records of the episode's
first executor call (status × transport attempts), the executor's re-asks, fall-backs,
rejected and guarded counts, whether every request the server saw is booked, and
whether the episode equals the rule-based one (actions) and succeeds.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Callable
from functools import partial
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_llm_fault_episodes import FAULTS, first_call, run_against  # noqa: E402

from maconav.config import RunConfig  # noqa: E402
from maconav.eval.runner import EpisodeResult, run_episode  # noqa: E402
from maconav.llm.testing import (  # noqa: E402
    FaultServer,
    ServerReply,
    chat_completion,
    minimal_completion,
)
from maconav.types import CallRecord  # noqa: E402


def row(name: str, server: FaultServer, run: Callable[[], tuple[EpisodeResult, list[CallRecord]]],
        rules: EpisodeResult) -> str:
    with server:
        result, calls = run()
        sent = len(server.requests)
    usage = result.llm["executor"]
    first = ", ".join(f"{s}×{n}" for s, n in first_call(calls))
    booked = sent == sum(c.transport_attempts for c in calls if c.is_call)
    same = result.actions == rules.actions
    return (f"| {name} | {first} | {usage.calls} | {usage.reasks} | {usage.fallbacks} | "
            f"{usage.rejected} | {usage.guarded} | {'yes' if booked else 'NO'} | "
            f"{'yes' if same else 'NO'} | {'yes' if result.metrics.success else 'no'} |")


def main() -> None:
    rules = run_episode(RunConfig(suite="chain-3"), 0)
    print(f"rule-based: {len(rules.actions)} actions, success {rules.metrics.success}")
    print("| fault | first executor call (status×HTTP attempts) | calls | re-asks | fall-backs "
          "| rejected | guarded | requests booked | actions = rules | success |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, (faults, _) in FAULTS.items():
        server = FaultServer(faults, default=minimal_completion)
        print(row(name, server, partial(run_against, server), rules), flush=True)
    garbage = ServerReply(chat_completion("not json at all"))
    server = FaultServer(default=lambda request: garbage)
    print(row("garbage on every call (1 re-ask)", server,
              lambda: run_against(server, max_reasks=1), rules), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        prices = Path(tmp) / "prices.json"
        prices.write_text(json.dumps({"fault-server": {"prompt": 1e6, "completion": 1e6}}))
        server = FaultServer(default=minimal_completion)
        print(row("a $5 spending cap at $2 a call", server,
                  lambda: run_against(server, prices=prices, spend_cap_usd=5.0), rules))


if __name__ == "__main__":
    main()
