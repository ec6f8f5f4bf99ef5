"""How often a model copies the prompt's example reply instead of answering.

A reply copies when one of its free-text fields (summary, reason, evidence, why,
correction) repeats the example's text word for word, or its ``<placeholder>``. The
other fields are enums of the situation's own values (a grammar lets nothing else
through), so copying them is not measured; the planner's decomposition has none.

``live``: the requests of one chain-3 episode (every role on the mirror, seed 0), up
to ``--per-role`` of each kind spread over the episode, are sent to a server with the
system prompts of the current tree, or of git revision ``--prompts-rev`` (the examples
live in the system parts), and the copies counted against that revision's examples:

    python benchmarks/llm_copy_rate.py live --llm http://127.0.0.1:8931/v1 \
        --model gemma-3-270m --structured-mode json_object_schema --prompts-rev 76ad7e1

``cassette``: the copies in the replies a run recorded (``--cassette FILE``):

    python benchmarks/llm_copy_rate.py cassette runs/gemma.cassette.jsonl

``recount``: the copies in the replies a ``live --out FILE`` saved.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

from llm_calls import run_episode

from maconav.agents.llm import MirrorBackend, Schedule
from maconav.agents.llm.grounding import copies
from maconav.llm.accounting import CallLedger
from maconav.llm.openai import OpenAICompatibleClient
from maconav.llm.schema import example_strings
from maconav.llm.types import ChatRequest, Message

#: The prompt each answer model is asked with.
PROMPTS = {"PlanAnswer": "planner_decompose", "VerifyAnswer": "planner_verify",
           "SceneAnswer": "observer", "MoveAnswer": "executor",
           "ReviewAnswer": "global_reflector"}
ROOT = Path(__file__).resolve().parents[1]
#: The answers' free-text fields (``Short`` in the answer models).
FREE_TEXT = frozenset({"summary", "reason", "evidence", "why", "correction"})


def examples_of(rev: str | None) -> dict[str, dict[str, str]]:
    """Per answer kind, the free-text fields of its prompt's example reply."""
    return {k: {f: t for f, t in example_strings(system_part(p, rev)).items() if f in FREE_TEXT}
            for k, p in PROMPTS.items()}


def system_part(prompt: str, rev: str | None) -> str:
    """The system part of a prompt file, now or at git revision ``rev``."""
    path = f"src/maconav/prompts/{prompt}.md"
    text = (subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout if rev
            else (ROOT / path).read_text(encoding="utf-8"))
    return text.partition("\n---\n")[0].strip()


def kind(output: str) -> str:
    """The answer model's base name (``SceneAnswer`` for a per-call ``SceneAnswer``)."""
    return next((k for k in PROMPTS if output.startswith(k)), output)


def episode_requests(per_role: int) -> list[ChatRequest]:
    """Up to ``per_role`` requests of each answer kind from one mirrored chain-3 episode."""
    backend = MirrorBackend()
    run_episode("chain-3", 0, backend, CallLedger(), Schedule.PAPER)
    by_kind: dict[str, list[ChatRequest]] = {}
    for request in backend.requests:
        assert request.output is not None
        by_kind.setdefault(kind(request.output.__name__), []).append(request)
    chosen = []
    for requests in by_kind.values():
        stride = max(1, len(requests) // per_role)
        chosen += requests[::stride][:per_role]
    return chosen


def table(rows: Counter[tuple[str, str]]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for (name, what), n in sorted(rows.items()):
        out.setdefault(name, {})[what] = n
    return out


def live(args: argparse.Namespace) -> dict[str, Any]:
    rows: Counter[tuple[str, str]] = Counter()
    examples = examples_of(args.prompts_rev)
    client = OpenAICompatibleClient(args.llm, args.model, structured_mode=args.structured_mode,
                                    timeout=args.timeout)
    replies = []
    for request in episode_requests(args.per_role):
        assert request.output is not None
        name = kind(request.output.__name__)
        system = system_part(PROMPTS[name], args.prompts_rev)
        messages = [Message.system(system), *request.messages[1:]]
        rows[(name, "asked")] += 1
        try:
            decoding = request.decoding.model_copy(update={"max_tokens": args.max_tokens})
            reply = client.complete(request.model_copy(update={"messages": messages,
                                                               "decoding": decoding}))
        except Exception as error:  # noqa: BLE001 (an unusable reply is data here)
            rows[(name, f"unusable ({type(error).__name__})")] += 1
            continue
        data = json.loads(reply.text)
        replies.append({"kind": name, "text": reply.text})
        rows[(name, "copied")] += bool(copies(examples[name], data))
    client.close()
    return {"prompts": args.prompts_rev or "current", "model": args.model,
            "roles": table(rows), "replies": replies}


def from_cassette(args: argparse.Namespace) -> dict[str, Any]:
    rows: Counter[tuple[str, str]] = Counter()
    examples = examples_of(args.prompts_rev)
    for line in Path(args.cassette).read_text(encoding="utf-8").splitlines():
        entry = json.loads(line)
        name = kind(entry["request"].get("output") or "")
        if name not in PROMPTS:
            continue
        rows[(name, "replies")] += 1
        text = (entry.get("reply") or {}).get("text")
        try:
            data = json.loads(text) if text else None
        except ValueError:
            data = None
        rows[(name, "copied")] += bool(data is not None and copies(examples[name], data))
    return {"prompts": args.prompts_rev or "current", "roles": table(rows)}


def recount(args: argparse.Namespace) -> dict[str, Any]:
    saved = json.loads(Path(args.saved).read_text(encoding="utf-8"))
    rev = saved["prompts"] if saved["prompts"] != "current" else None
    examples, rows = examples_of(rev), Counter[tuple[str, str]]()
    for name, counts in saved["roles"].items():
        rows[(name, "asked")] = counts["asked"]
        for what, n in counts.items():
            if what.startswith("unusable"):
                rows[(name, what)] = n
        rows[(name, "copied")] += 0
    for reply in saved["replies"]:
        rows[(reply["kind"], "copied")] += bool(copies(examples[reply["kind"]],
                                                       json.loads(reply["text"])))
    return {"prompts": saved["prompts"], "model": saved["model"], "roles": table(rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    lv = sub.add_parser("live")
    lv.add_argument("--llm", required=True)
    lv.add_argument("--model", required=True)
    lv.add_argument("--structured-mode", default="json_object_schema")
    lv.add_argument("--timeout", type=float, default=120.0)
    lv.add_argument("--per-role", type=int, default=6)
    lv.add_argument("--max-tokens", type=int, default=128)
    lv.add_argument("--out", type=Path, help="also write the replies here (JSON)")
    cas = sub.add_parser("cassette")
    cas.add_argument("cassette", type=Path)
    for p in (lv, cas):
        p.add_argument("--prompts-rev", help="git revision of the prompts (default: the tree)")
    rc = sub.add_parser("recount")
    rc.add_argument("saved", type=Path)
    args = parser.parse_args()
    run = {"live": live, "cassette": from_cassette, "recount": recount}[args.command]
    result = run(args)
    if args.command == "live" and args.out is not None:
        args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")
    result.pop("replies", None)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
