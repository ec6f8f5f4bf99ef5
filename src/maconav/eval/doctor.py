"""``maconav doctor``: what a model server can do, and what a run on it would cost in time.

Measured against the server, once each:

- which structured-output modes it honours (one tiny request per mode, as the run's
  check does), and the latency of each;
- decoding speed (tokens/s): a 1-token and a 64-token free-text reply, the difference
  in tokens over the difference in time;
- prompt speed (tokens/s): a reply of 1 token to a prompt of about 1000 tokens;
- the context length: from ``/models`` when the server says (vLLM's ``max_model_len``),
  else from the error a far too long prompt gets (llama.cpp names its window).

The minutes per 100 actions then come from what the LLM stack sends on one chain-3
episode under each schedule (every role on the mirror, which answers as the rules:
calls per action, prompt and reply sizes in characters), priced at the measured speeds
with the server's own characters-per-token ratio. It is a floor: re-asks, and a model
that wanders more than the rules, cost more.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from typing import get_args

from pydantic import BaseModel

from maconav.agents.llm import LLM_ROLES, MirrorBackend, Schedule, install_llm_agents
from maconav.agents.llm.mirror import mirror_answer
from maconav.config import RunConfig, StructuredMode
from maconav.eval.ablation_rows import get_ablation
from maconav.llm.accounting import CallLedger
from maconav.llm.errors import LLMError, ServerCheckError, TransportError
from maconav.llm.openai import OpenAICompatibleClient
from maconav.llm.preflight import check_url, probe, probe_client, public_url
from maconav.tasks.suites import get_suite

_FILLER = "The robot keeps a map of lattice vertices and explores frontiers. "
_WINDOW = re.compile(r"context (?:window|length)[^0-9]{0,20}(\d{3,7})", re.IGNORECASE)


@dataclass
class Diagnosis:
    """What :func:`diagnose` measured."""

    server: str
    model: str
    modes: dict[str, str] = field(default_factory=dict)  # mode → "yes, 0.8 s" or why not
    decode_tps: float | None = None
    prompt_tps: float | None = None
    chars_per_token: float | None = None
    context: int | None = None
    minutes_per_100: dict[str, float] = field(default_factory=dict)

    def table(self) -> str:
        """One Markdown table of everything."""
        rows = [("server", self.server), ("model", self.model)]
        rows += [(f"structured mode {m}", v) for m, v in self.modes.items()]
        rows += [("decoding", _rate(self.decode_tps)),
                 ("prompt processing", _rate(self.prompt_tps)),
                 ("context length", f"{self.context} tokens" if self.context else "unknown")]
        rows += [(f"minutes per 100 actions, {s}", f"{v:.1f}")
                 for s, v in self.minutes_per_100.items()]
        width = max(len(k) for k, _ in rows)
        lines = [f"| {'':{width}} | measured |", f"|{'-' * (width + 2)}|----------|"]
        return "\n".join(lines + [f"| {k:{width}} | {v} |" for k, v in rows])


def _rate(tps: float | None) -> str:
    return f"{tps:.0f} tokens/s" if tps else "not measured"


def _free(client: OpenAICompatibleClient, text: str, max_tokens: int
          ) -> tuple[int, int, float]:
    """(prompt tokens, completion tokens, seconds) of a free-text reply, cut off or not."""
    status, data, seconds = client.post({"messages": [{"role": "user", "content": text}],
                                         "temperature": 0.0, "max_tokens": max_tokens})
    usage = data.get("usage") if isinstance(data, dict) else None
    if status != 200 or not isinstance(usage, dict):
        message = data.get("error", {}).get("message", "") if isinstance(data, dict) else ""
        raise TransportError(f"HTTP {status}: {message}", status=status)
    return int(usage.get("prompt_tokens") or 0), int(usage.get("completion_tokens") or 0), \
        seconds


def diagnose(base_url: str, model: str, api_key: str | None = None, timeout: float = 120.0,
             suite: str = "chain-3") -> Diagnosis:
    """Measure the server (see the module docstring); ServerCheckError if it is not there."""
    check_url(base_url)
    where = public_url(base_url)
    found = Diagnosis(server=where, model=model)
    client = probe_client(base_url, model, "prompt", api_key, timeout)
    try:
        client.list_models()
    except LLMError as error:
        raise ServerCheckError(f"cannot reach the LLM server at {where}: {error}") from None
    found.context = _listed_context(client, model)
    for mode in get_args(StructuredMode):
        tried = probe_client(base_url, model, mode, api_key, timeout)
        started = time.perf_counter()
        try:
            probe(tried, where, mode)
            found.modes[mode] = f"yes, {time.perf_counter() - started:.1f} s"
        except ServerCheckError as error:
            found.modes[mode] = "no: " + str(error).split(f"mode {mode} ")[-1][:70]
        finally:
            tried.close()
    try:
        _, one, one_s = _free(client, "Count from one to one hundred.", 1)
        _, many, many_s = _free(client, "Count from one to one hundred.", 64)
        if many > one and many_s > one_s:
            found.decode_tps = (many - one) / (many_s - one_s)
        text = _FILLER * 70
        prompt, _, long_s = _free(client, text, 1)
        found.prompt_tps = prompt / max(long_s - one_s, 1e-6)  # less the 1-token overhead
        found.chars_per_token = len(text) / max(prompt, 1)
        if found.context is None:
            found.context = _context_from_error(client, len(text) * 60)
    except LLMError:
        pass  # no free text: speeds stay unmeasured
    finally:
        client.close()
    if found.decode_tps and found.prompt_tps and found.chars_per_token:
        for schedule in Schedule:
            found.minutes_per_100[schedule.value] = _minutes(found, suite, schedule)
    return found


def _listed_context(client: OpenAICompatibleClient, model: str) -> int | None:
    """A context length ``/models`` states for ``model`` (vLLM: ``max_model_len``)."""
    response = client._http.get(f"{client.base_url}/models")  # listed once more, with fields
    try:
        for entry in response.json().get("data") or []:
            if entry.get("id") == model:
                for key in ("max_model_len", "context_length", "context_window", "n_ctx"):
                    if isinstance(entry.get(key), int):
                        return int(entry[key])
    except (ValueError, AttributeError):
        return None
    return None


def _context_from_error(client: OpenAICompatibleClient, chars: int) -> int | None:
    """The window a server names when refusing a prompt of ``chars`` characters."""
    try:
        _free(client, ("word " * (chars // 5)), 1)
    except LLMError as error:
        match = _WINDOW.search(str(error))
        return int(match.group(1)) if match else None
    return None


def _minutes(found: Diagnosis, suite: str, schedule: Schedule) -> float:
    """Minutes per 100 actions of the LLM stack on one episode, at the measured speeds."""
    assert found.decode_tps and found.prompt_tps and found.chars_per_token
    backend, ledger = MirrorBackend(), CallLedger()
    spec = get_suite(suite)
    master = get_ablation("full").build(RunConfig(suite=suite), spec.cell_size)
    install_llm_agents(master, dict.fromkeys(LLM_ROLES, backend), ledger, schedule=schedule)
    with spec.make_robot(0) as robot:
        robot.reset()
        record = master.run_episode(robot, robot.env.mission)
    seconds = 0.0
    for request in backend.requests:
        prompt = sum(len(m.text()) for m in request.messages) / found.chars_per_token
        answer = mirror_answer(request)
        text = answer.model_dump_json() if isinstance(answer, BaseModel) else answer
        seconds += prompt / found.prompt_tps + len(text) / found.chars_per_token / found.decode_tps
    return 100 * seconds / max(record.num_actions, 1) / 60
