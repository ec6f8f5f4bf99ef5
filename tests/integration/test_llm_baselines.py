"""The NavGPT-, MapGPT- and CoELA-style baselines on a real llama.cpp server.

The model is random: the point is that each baseline's answer schema goes through a
real server's constrained decoding, that episodes run to their end through real HTTP,
and that the harness books the baselines' calls like the Master's.
"""

from __future__ import annotations

import pytest

from maconav.config import LLMConfig, RunConfig
from maconav.eval.runner import run_suite
from maconav.llm.testing import allow_network
from maconav.master import MasterConfig

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("row", ["navgpt", "mapgpt", "coela"])
def test_llm_baseline_on_llama_cpp(llama_server, tmp_path, row: str) -> None:
    config = RunConfig(suite="chain-3", episodes=1, ablation=row, master=MasterConfig(
        max_steps_base=6, max_steps_per_subtask=3), llm=LLMConfig(
        base_url=llama_server.base_url, model=llama_server.model,
        structured_mode="json_object_schema", timeout=30, max_tokens=160))
    with allow_network():
        _, [result] = run_suite(config, out=tmp_path / row)
    assert result.final_phase in ("DONE", "FAILED") and len(result.actions) <= 15
    usage = result.llm[row]
    assert usage.calls >= 1 and result.metrics.llm_calls == usage.calls
    assert usage.prompt_tokens > 0
    if row == "navgpt":  # one call per step, each answered or fallen back
        assert usage.calls + usage.fallbacks >= len(result.actions) - 1
