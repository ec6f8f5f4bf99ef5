"""One chain-3 episode with every LLM role on a local llama.cpp server and a tiny model.

    python benchmarks/llama_episode.py [--schedule paper|economy] [--random] [--max-tokens N]

Writes the test suite's tiny random-weight GGUF (``tests/integration/tiny_model.py``;
``--random`` drops its bias towards short JSON), starts llama-cpp-python's server on
127.0.0.1, runs the episode through real HTTP (``json_object_schema`` mode) and prints
each role's calls, re-asks, fall-backs and tokens, and the first error of each kind.
Needs ``pip install -e '.[llama]'``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "integration"))

from conftest import running_llama_server  # noqa: E402
from tiny_model import write_tiny_gguf  # noqa: E402

from maconav.config import LLMConfig, RunConfig  # noqa: E402
from maconav.eval.runner import run_suite  # noqa: E402
from maconav.llm.testing import allow_network  # noqa: E402
from maconav.master import MasterConfig  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--schedule", choices=("paper", "economy"), default="paper")
    parser.add_argument("--random", action="store_true", help="no bias towards short JSON")
    parser.add_argument("--max-tokens", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="llama-episode-"))
    model = write_tiny_gguf(work / "tiny.gguf", json_bias=not args.random)
    with running_llama_server(model, work) as server, allow_network():
        config = RunConfig(
            suite="chain-3", episodes=1, seed_offset=args.seed,
            master=MasterConfig(max_steps_base=20, max_steps_per_subtask=15),
            llm=LLMConfig(base_url=server.base_url, model=server.model,
                          structured_mode="json_object_schema", timeout=30,
                          max_tokens=args.max_tokens, schedule=args.schedule))
        metrics, [result] = run_suite(config, out=work / "run")
    print(f"{result.final_phase}: {result.reason}; NL {result.metrics.NL}, "
          f"{metrics.llm_calls_per_step:.2f} calls/step")
    for role, usage in result.llm.items():
        print(f"{role:17} calls {usage.calls:4d}  re-asks {usage.reasks:4d}  fall-backs "
              f"{usage.fallbacks:3d}  skipped {usage.cached:4d}  tokens "
              f"{usage.prompt_tokens} + {usage.completion_tokens}  {usage.latency_s:.1f} s")
    first: dict[tuple[str, str], str] = {}
    for line in (work / "run" / "traces" / "episode-00000.calls.jsonl").open():
        call = json.loads(line)
        if call["error"]:
            first.setdefault((call["role"], call["status"]), call["error"][:120])
    for (role, status), error in first.items():
        print(f"  {role} {status}: {error}")
    print(f"run directory: {work / 'run'}")


if __name__ == "__main__":
    main()
