"""A run with a model server that is not there, not right, dies, or answers without looking.

- before the first episode every server is checked: a bad URL, an unreachable server, an
  unknown model or a structured mode the server does not honour stop the run at once;
- during the run, K transport failures in a row of one role stop it (or, with
  ``on_failure="fallback"``, the rules answer for that role for the rest of the run);
- a server whose answers are schema-valid but ungrounded (first enum values, one-item
  lists, the prompt's example text) costs rejections and a few guarded steps, and the
  episode still succeeds;
- Ctrl-C stops ``maconav run`` during a call and says how to resume.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from maconav.config import LLMConfig, RoleLLMConfig, RunConfig
from maconav.eval.llm_runtime import llm_runtime
from maconav.eval.runner import run_episode, run_suite
from maconav.llm.errors import ServerCheckError, ServerDownError
from maconav.llm.testing import (
    FaultServer,
    ReceivedRequest,
    ServerReply,
    allow_network,
    chat_completion,
    error_body,
    minimal_completion,
    ungrounded_completion,
)

OFF = RoleLLMConfig(enabled=False)
EXECUTOR_ONLY = {"planner": OFF, "observer": OFF, "global_reflector": OFF}


def config(url: str, model: str = "m", **llm: object) -> RunConfig:
    return RunConfig(suite="chain-3", llm=LLMConfig(base_url=url, model=model, **llm))


@pytest.mark.parametrize(("url", "model", "models", "why"), [
    ("not-a-url", "m", [], "'not-a-url' is not an http(s) URL"),
    ("http://127.0.0.1:9/v1", "m", [], "cannot reach the LLM server at http://127.0.0.1:9/v1"),
    (None, "x", ["served-model"], "does not serve model 'x'; it serves: served-model"),
])
def test_a_wrong_server_stops_the_run_before_any_episode(tmp_path: Path, url: str | None,
                                                         model: str, models: list[str],
                                                         why: str) -> None:
    with FaultServer(default=minimal_completion, models=models) as server, allow_network():
        started = time.monotonic()
        with pytest.raises(ServerCheckError, match="planner, observer, executor, "
                                                   "global_reflector: ") as caught:
            run_suite(config(url or server.base_url, model), tmp_path / "run")
        assert time.monotonic() - started < 5
        assert server.requests == []  # nothing got as far as a chat request
    assert why in str(caught.value) and "\n" not in str(caught.value)
    assert not (tmp_path / "run").exists()


def test_a_structured_mode_the_server_rejects_is_named() -> None:
    def no_json_schema(request: ReceivedRequest) -> ServerReply:
        if request.json().get("response_format", {}).get("type") == "json_schema":
            return ServerReply(error_body("json_schema is not supported"), status=500)
        return minimal_completion(request)

    with FaultServer(default=no_json_schema) as server, allow_network():
        with pytest.raises(ServerCheckError, match="rejected a request in structured mode "
                                                   "json_schema .HTTP 500.; llama-cpp-python"):
            run_suite(config(server.base_url, roles=EXECUTOR_ONLY))
        assert len(server.requests) == 1  # one attempt: the check does not retry
        run_suite(config(server.base_url, structured_mode="json_object_schema",
                         roles=EXECUTOR_ONLY, max_attempts=1))


def dies_after(n: int):  # noqa: ANN201
    """A server that answers ``n`` requests, then fails every one with HTTP 500."""
    seen = []

    def answer(request: ReceivedRequest) -> ServerReply:
        seen.append(request)
        if len(seen) <= n:
            return minimal_completion(request)
        return ServerReply(error_body("gone"), status=500)
    return answer


def test_a_server_that_dies_mid_run_stops_it(tmp_path: Path) -> None:
    with FaultServer(default=dies_after(4)) as server, allow_network():
        with pytest.raises(ServerDownError, match="the executor server failed 3 calls in a row"):
            run_suite(config(server.base_url, roles=EXECUTOR_ONLY, max_attempts=1)
                      .model_copy(update={"episodes": 2}), tmp_path / "r")
        # the check and three answers, then three calls that failed: no fourth
        assert len(server.requests) == 4 + 3


def test_fallback_finishes_the_run_on_the_rules_and_says_so() -> None:
    rules = run_episode(RunConfig(suite="chain-3"), 0)
    with FaultServer(default=dies_after(3)) as server, allow_network():
        run = config(server.base_url, roles=EXECUTOR_ONLY, max_attempts=1,
                     on_failure="fallback")
        runtime = llm_runtime(run.llm)
        assert runtime is not None
        result = run_episode(run, 0, runtime=runtime)
        runtime.close()
        sent = len(server.requests)
    usage = result.llm["executor"]
    assert result.actions == rules.actions
    assert sent == 3 + 3 and usage.offline == usage.fallbacks - 3 > 0


def test_an_ungrounded_model_costs_a_few_steps_not_the_episode() -> None:
    """Every role on a server that answers schema-valid JSON without looking."""
    rules = run_episode(RunConfig(suite="chain-3"), 0)
    with FaultServer(default=ungrounded_completion) as server, allow_network():
        run = config(server.base_url, schedule="economy")
        runtime = llm_runtime(run.llm)
        assert runtime is not None
        result = run_episode(run, 0, runtime=runtime)
        runtime.close()
    assert result.metrics.success and len(result.actions) <= 3 * result.oracle_actions
    # a few wasted steps per subtask: four (seed 0: 167 against the rules' 155; seeds 0-4
    # all take 12 more, benchmarks/ungrounded.py)
    assert len(result.actions) <= len(rules.actions) + 4 * 3
    roles = result.llm
    assert roles["planner"].rejected > 0 and roles["observer"].rejected > 0
    assert roles["planner"].guarded == 3  # each subtask: a verifier that denies the evidence
    assert roles["observer"].guarded > 0  # benched after rejections in a row


def test_ctrl_c_stops_a_run_during_a_call(tmp_path: Path) -> None:
    hang = ServerReply(chat_completion("{}"), delay_s=60)
    with FaultServer(default=minimal_completion) as server:
        server.push(ServerReply(chat_completion('{"answer": "yes"}')), hang)
        env = {**os.environ, "MACONAV_ALLOW_NETWORK": "1"}
        out, url = tmp_path / "run", server.base_url
        proc = subprocess.Popen(
            [sys.executable, "-m", "maconav.cli", "run", "--llm", url, "--model",
             "m", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
            start_new_session=True)
        deadline = time.monotonic() + 60
        while len(server.requests) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(server.requests) == 2, "the run never got to its first model call"
        time.sleep(0.5)  # well inside the 60 s the call hangs
        interrupted = time.monotonic()
        os.kill(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=10)
        stopped = time.monotonic() - interrupted
    assert proc.returncode == 130 and stopped < 2
    text = stderr.decode()
    assert f"finished episodes are in {out}" in text
    assert f"resume with: maconav run --llm {url} --model m --out {out}" in text


def test_a_passed_server_check_is_not_asked_again() -> None:
    from maconav.eval.llm_runtime import check_servers

    with FaultServer(default=minimal_completion) as server, allow_network():
        llm = LLMConfig(base_url=server.base_url, model="m")
        check_servers(llm)
        asked = len(server.requests)
        check_servers(llm)  # the CLI's preflight, then run_suite's
        assert len(server.requests) == asked > 0
