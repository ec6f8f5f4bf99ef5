"""Where the stack's extra path goes: a per-episode regret breakdown against L*.

For every action t of a successful episode the oracle's distance-to-go d_t (actions to
completion, Stop included, from the true pose and verifier progress; one reverse BFS per
episode) tells what the action bought: an optimal action lowers it by one, so its waste is
``1 − (d_t − d_{t+1})`` and the wastes add up to exactly NL − L*. Each action's waste goes
to what the executor was doing, read from its logged reason and reflection events:

- ``explore``: heading for a frontier while the focused target was not yet on the map
  (exploring rooms whose contents are unseen);
- ``detour``: on the way to a known target that then was reached, by a longer way than
  the oracle's (map gaps, the order of interchangeable targets);
- ``false target``: on the way to a mapped target that was given up before it counted
  (a look-alike the verifier rejected, a hallucination forgotten);
- ``confirm``: a MoveForward pressed against a target already faced, so the verifier
  sees an action (a confirmation move);
- ``look again``: turns taken because nothing reachable was left to explore;
- ``reflection``: an action chosen after a veto (the alternative), or one that failed;
- ``other``: the rest (e.g. stepping on through a doorway subtask).

    python benchmarks/regret.py --suite chain-3 --episodes 50 [--json-out FILE]
    python benchmarks/regret.py --summarise FILE    # the summary of a --json-out file
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import Counter
from typing import Any

from maconav.config import RunConfig, load_config
from maconav.eval.ablation_rows import get_ablation
from maconav.eval.metrics import episode_metrics
from maconav.tasks.oracle import oracle_for, shortest_plan
from maconav.tasks.suites import get_suite
from maconav.types import EpisodeRecord, OutcomeStatus, StepRecord

CATEGORIES = ("explore", "detour", "false target", "confirm", "look again", "reflection",
              "other")


def _target(step: StepRecord) -> str | None:
    """The vertex a path step heads for, from its reason ``… (vertex vN)``."""
    if "(vertex v" not in step.reason:
        return None
    return step.reason.split("(vertex v", 1)[1].split(")", 1)[0]


def categorise(record: EpisodeRecord) -> list[str]:
    """One category per step (see the module docstring)."""
    steps = record.steps
    out = []
    for t, step in enumerate(steps):
        reason = step.reason
        if any(e.kind == "veto" for e in step.reflections) or (
                step.outcome.status is OutcomeStatus.BLOCKED and "confirm" not in reason):
            out.append("reflection")
        elif reason.startswith("exploring for"):
            out.append("explore")
        elif reason.startswith("path to"):
            out.append("false target" if _given_up(steps, t) else "detour")
        elif "confirm by pressing on" in reason:
            out.append("confirm")
        elif "looking again" in reason:
            out.append("look again")
        else:
            out.append("other")
    return out


def _given_up(steps: list[StepRecord], t: int) -> bool:
    """Whether the target step ``t`` heads for is abandoned: the same subtask later
    explores again or heads for another vertex before its focus moves on."""
    subtask, target = steps[t].subtask, _target(steps[t])
    for later in steps[t + 1:]:
        if later.subtask != subtask:
            return False
        if later.reason.startswith("exploring for"):
            return True
        if later.reason.startswith("path to") and _target(later) != target:
            return True
    return False


def episode_regret(suite_name: str, seed: int, ablation: str = "full",
                   config: RunConfig | None = None) -> dict[str, Any]:
    """``config`` (its executor settings) defaults to the stack's defaults."""
    suite = get_suite(suite_name)
    config = (config or RunConfig()).model_copy(update={"suite": suite_name,
                                                         "ablation": ablation})
    navigator = get_ablation(ablation).navigator_for(config, suite.cell_size)
    with suite.make_robot(seed) as robot:
        robot.reset()
        judge = robot.judge
        judge.oracle_actions = len(shortest_plan(judge))
        record = navigator.run_episode(robot, robot.env.mission)
        metrics = episode_metrics(judge.report())
        out: dict[str, Any] = {"seed": seed, "success": metrics.success, "NL": metrics.NL,
                               "L*": judge.oracle_actions, "spl": metrics.spl}
        if not metrics.success:
            return out
        oracle = oracle_for(judge)
        n = len(record.steps)
        to_go = [oracle.distance_to_go(judge.states[t], t) for t in range(n)] + [0]
        waste = Counter({c: 0 for c in CATEGORIES})
        for t, category in enumerate(categorise(record)):
            waste[category] += 1 - (to_go[t] - to_go[t + 1])
    assert sum(waste.values()) == metrics.NL - judge.oracle_actions, seed
    out["waste"] = dict(waste)
    return out


def summarise(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [e for e in episodes if e["success"]]
    regret = sum(e["NL"] - e["L*"] for e in ok)
    waste = {c: sum(e["waste"][c] for e in ok) for c in CATEGORIES}
    each = sorted((e["NL"] - e["L*"] for e in ok), reverse=True)
    return {
        "episodes": len(episodes), "successes": len(ok),
        "SPL": round(sum(e["spl"] or 0.0 for e in episodes) / len(episodes), 3),
        "mean_L*": round(statistics.mean(e["L*"] for e in ok), 1),
        "mean_regret": round(regret / len(ok), 1),
        "median_regret": statistics.median(each),
        "optimal_episodes": sum(1 for r in each if r == 0),
        "worst_fifth_share": round(sum(each[:len(each) // 5]) / regret, 3) if regret else 0.0,
        "waste_per_episode": {c: round(w / len(ok), 2) for c, w in waste.items()},
        "waste_share": {c: round(w / regret, 3) if regret else 0.0 for c, w in waste.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="chain-3")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed-offset", type=int, default=0)
    parser.add_argument("--ablation", default="full")
    parser.add_argument("--config", help="TOML run configuration (e.g. its [executor] "
                        "table); $MACONAV_* variables apply as in maconav eval")
    parser.add_argument("--json-out", help="write every episode's breakdown here")
    parser.add_argument("--summarise", metavar="FILE", help="summarise a --json-out file")
    args = parser.parse_args()
    if args.summarise:
        with open(args.summarise, encoding="utf-8") as f:
            stored = json.load(f)
        episodes = stored["episodes"]
        args.suite, args.ablation = stored.get("suite", args.suite), stored.get(
            "ablation", args.ablation)
        args.seed_offset, args.episodes = episodes[0]["seed"], len(episodes)
    else:
        config = load_config(args.config)
        episodes = [episode_regret(args.suite, seed, args.ablation, config)
                    for seed in range(args.seed_offset, args.seed_offset + args.episodes)]
    summary = summarise(episodes)
    print(f"{args.suite} ({args.ablation}), seeds {args.seed_offset}.."
          f"{args.seed_offset + args.episodes - 1}: SR {summary['successes']}/"
          f"{summary['episodes']}, SPL {summary['SPL']}, mean L* {summary['mean_L*']}, "
          f"mean regret NL − L* {summary['mean_regret']} actions (median "
          f"{summary['median_regret']}; {summary['optimal_episodes']} episodes optimal; the "
          f"worst fifth of episodes carry {100 * summary['worst_fifth_share']:.0f} %)")
    for c in CATEGORIES:
        print(f"  {c:>13}: {summary['waste_per_episode'][c]:6.2f} actions/episode "
              f"({100 * summary['waste_share'][c]:5.1f} %)")
    print(json.dumps(summary))
    if args.json_out:
        with open(args.json_out, "w", encoding="utf-8") as f:
            json.dump({"suite": args.suite, "ablation": args.ablation, "summary": summary,
                       "episodes": episodes}, f, indent=1)


if __name__ == "__main__":
    main()
