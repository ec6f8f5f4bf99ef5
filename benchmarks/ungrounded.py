"""chain-3 with every role on a server that answers schema-valid but ungrounded JSON.

    python benchmarks/ungrounded.py [--episodes 5] [--schedule economy]

The server is ``maconav.llm.testing.ungrounded_completion`` behind a local fault server
(one-item lists, first enum values, the prompt's example text). For each episode: actions
with the model, with the rules alone and L* (the oracle's), success, and per role the
calls, rejected and guarded counts, so "a weak model costs a few steps" is measured.
"""

from __future__ import annotations

import argparse

from maconav.config import LLMConfig, RunConfig
from maconav.eval.llm_runtime import llm_runtime
from maconav.eval.runner import run_episode
from maconav.llm.testing import FaultServer, allow_network, ungrounded_completion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--schedule", choices=("paper", "economy"), default="economy")
    args = parser.parse_args()
    print("seed  actions  rules  L*  3L*  success  per role: calls/rejected/guarded")
    for i in range(args.episodes):
        rules = run_episode(RunConfig(suite="chain-3"), i)
        with FaultServer(default=ungrounded_completion) as server, allow_network():
            run = RunConfig(suite="chain-3", llm=LLMConfig(base_url=server.base_url,
                                                           model="m", schedule=args.schedule))
            runtime = llm_runtime(run.llm)
            assert runtime is not None
            result = run_episode(run, i, runtime=runtime)
            runtime.close()
        roles = " ".join(f"{role} {u.calls}/{u.rejected}/{u.guarded}"
                         for role, u in sorted(result.llm.items()))
        print(f"{result.seed:4d}  {len(result.actions):7d}  {len(rules.actions):5d}  "
              f"{result.oracle_actions:3d}  {3 * result.oracle_actions:3d}  "
              f"{str(result.metrics.success):7s}  {roles}")


if __name__ == "__main__":
    main()
