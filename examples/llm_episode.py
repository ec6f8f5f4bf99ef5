"""Run one chain-3 episode with every LLM role on an OpenAI-compatible server.

    python examples/llm_episode.py BASE_URL MODEL [STRUCTURED_MODE] [SEED]
    python examples/llm_episode.py http://127.0.0.1:8080/v1 qwen2.5-7b-instruct json_schema
    python examples/llm_episode.py mirror mirror          # no server: the rule-based answers

The key, if the server needs one, comes from $MACONAV_API_KEY (else $OPENAI_API_KEY).
Prints the Master's trace as it happens, then the judge's verdict and what the model
calls cost, per role.
"""

from __future__ import annotations

import sys

from maconav.config import LLMConfig, RunConfig
from maconav.eval.llm_runtime import llm_runtime
from maconav.eval.runner import run_episode
from maconav.types import CallRecord, TraceEvent


def main(base_url: str, model: str, mode: str = "json_schema", seed: int = 0) -> None:
    config = RunConfig(suite="chain-3", seed_offset=seed, llm=LLMConfig(
        base_url=base_url, model=model, structured_mode=mode, schedule="economy"))  # type: ignore[arg-type]
    runtime = llm_runtime(config.llm)
    assert runtime is not None
    calls: list[CallRecord] = []

    def show(event: TraceEvent) -> None:
        print(f"t={event.t:3d} {event.phase:>10} → {event.next_phase:<10} "
              f"[{event.agent}] {event.summary}")

    try:
        result = run_episode(config, 0, on_event=show, runtime=runtime, on_calls=calls.extend)
    finally:
        runtime.close()
    m = result.metrics
    print(f"\n{result.instruction}\n{result.final_phase}: {result.reason}; success {m.success}, "
          f"NL {m.NL} (L* {result.oracle_actions}), SPL {m.spl or 0:.3f}")
    for role, usage in result.llm.items():
        print(f"{role:17} {usage.calls:4d} calls  {usage.prompt_tokens:7d} + "
              f"{usage.completion_tokens:5d} tokens  {usage.reasks} re-asks  "
              f"{usage.fallbacks} fall-backs  {usage.cached} skipped  {usage.latency_s:.1f} s")
    problems = [c for c in calls if c.error]
    for call in problems[:5]:
        print(f"  t={call.step} {call.role} {call.status}: {call.error}")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2], *sys.argv[3:4], *[int(a) for a in sys.argv[4:5]])
