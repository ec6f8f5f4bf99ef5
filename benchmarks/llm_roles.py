"""Per-role counts of recorded LLM episodes: what a model was asked and what came of it.

    python benchmarks/llm_roles.py RUN_DIR:CASSETTE [RUN_DIR:CASSETTE ...] [--json]

Each run directory's call records (``traces/episode-*.calls.jsonl``) are paired, call by
call, with the cassette the run recorded (``--cassette-mode record`` appends one entry per
call that reached the model, in order), which tells the planner's decompositions from its
verifications and gives each reply's text. Per role (planner split into ``decompose`` and
``verify``): ``calls`` (requests that reached the model), ``json`` (replies that parse as
JSON), ``valid`` (schema-valid and possible: not refused as ``reply``), ``accepted``
(grounded, used), ``rejected`` (valid but ungrounded), ``fallbacks`` (asks the rules
answered, ``benched`` of them without a call), ``guarded`` (guard hand-overs and
benchings), and what the accepted answers chose: for the executor how many were the path
planner's own vertex (the first offered), for the verifier how many said done. Also each
episode's outcome, minutes (wall clock) and seconds per call (the calls' mean latency).
"""

from __future__ import annotations

import argparse
import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

KINDS = {"PlanAnswer": "planner (decompose)", "VerifyAnswer": "planner (verify)",
         "SceneAnswer": "observer", "MoveAnswer": "executor",
         "ReviewAnswer": "global_reflector"}
#: The executor prompt marks the map executor's own choice among the options.
_PLANNERS_CHOICE = re.compile(r"v(\d+) [^\n]*\(the path planner's choice\)")


def kind(output: str) -> str:
    return next((v for k, v in KINDS.items() if output.startswith(k)), output)


def load(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]


def user_text(request: dict[str, Any]) -> str:
    first_user = next(m for m in request["messages"] if m["role"] == "user")
    return " ".join(p.get("text", "") for p in first_user["content"])


def episode(run: Path, cassette: Path) -> dict[str, Any]:
    [calls_file] = sorted((run / "traces").glob("episode-*.calls.jsonl"))
    records, entries = load(calls_file), iter(load(cassette))
    rows: dict[str, Counter[str]] = {}
    decomposed = False  # the planner decomposes once, at its first ask; then it verifies
    latency = 0.0
    for record in records:
        role = record["role"]
        entry = next(entries) if record["status"] in ("ok", "reask", "error") else None
        if entry is not None:
            name = kind(entry["request"]["output"])
            assert name.startswith(role), (run, record, entry["request"]["output"])
        elif role == "planner":
            name = "planner (verify)" if decomposed else "planner (decompose)"
        else:
            name = role
        if role == "planner" and record["status"] in ("ok", "fallback"):
            decomposed = True
        row = rows.setdefault(name, Counter())
        status, failure = record["status"], record.get("failure")
        row["cached"] += status == "cached"
        if status == "guarded":
            row["guarded"] += 1
        elif status == "fallback":
            row["fallbacks"] += 1
            row["benched"] += failure == "benched"
            row["offline"] += failure == "offline"
        if entry is None:
            continue
        latency += record["latency_s"]
        row["calls"] += 1
        text = (entry.get("reply") or {}).get("text") or ""
        try:
            data = json.loads(text)
            row["json"] += 1
        except ValueError:
            data = None
        row["valid"] += failure != "reply"
        row["rejected"] += failure == "grounding"
        if status == "ok":
            row["accepted"] += 1
            if name == "executor" and data is not None:
                own = _PLANNERS_CHOICE.search(user_text(entry["request"]))
                row["planner's own"] += bool(own and int(own.group(1)) == data.get("vertex"))
            if name == "planner (verify)" and data is not None:
                row["said done"] += bool(data.get("done"))
    leftover = sum(1 for _ in entries)
    assert leftover == 0, f"{cassette}: {leftover} cassette entries without a call record"
    [result] = load(run / "episodes.jsonl")
    m, calls = result["metrics"], sum(v["calls"] for v in rows.values())
    return {"run": str(run), "seed": result.get("seed"), "roles": {k: dict(v) for k, v in
                                                               rows.items()},
            "success": m["success"], "kpa": f"{m['key_points_reached']}/{m['key_points']}",
            "actions": m["NL"], "collisions": m["collisions"],
            "minutes": round(m["wall_s"] / 60, 1), "calls": calls,
            "s_per_call": round(latency / calls, 1) if calls else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", help="RUN_DIR:CASSETTE")
    parser.add_argument("--json", action="store_true", help="one JSON object per episode")
    args = parser.parse_args()
    total: dict[str, Counter[str]] = {}
    print("| seed | success | KPA | actions | collisions | minutes | calls | s per call |")
    print("|---|---|---|---|---|---|---|---|")
    for spec in args.runs:
        run, _, cassette = spec.partition(":")
        one = episode(Path(run), Path(cassette))
        if args.json:
            print(json.dumps(one))
        print(f"| {one['seed']} | {one['success']} | {one['kpa']} | {one['actions']} | "
              f"{one['collisions']} | {one['minutes']} | {one['calls']} | "
              f"{one['s_per_call']} |")
        for name, row in one["roles"].items():
            total.setdefault(name, Counter()).update(row)
    print()
    columns = ("calls", "json", "valid", "accepted", "rejected", "fallbacks", "benched",
               "offline", "guarded", "cached", "planner's own", "said done")
    print("| role | " + " | ".join(columns) + " |")
    print("|---|" + "---|" * len(columns))
    for name in sorted(total, key=lambda n: list(KINDS.values()).index(n)
                       if n in KINDS.values() else 99):
        print(f"| {name} | " + " | ".join(str(total[name].get(c, 0)) for c in columns) + " |")


if __name__ == "__main__":
    main()
