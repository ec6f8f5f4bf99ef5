"""docs/configuration.md documents every config field, and its example loads as written."""

from __future__ import annotations

import re
from pathlib import Path

from maconav.config import ExecutorConfig, LLMConfig, RoleLLMConfig, RunConfig, load_config
from maconav.master import MasterConfig

DOC = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"


def example() -> str:
    match = re.search(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert match, "docs/configuration.md has no TOML example"
    return match.group(1)


def test_every_field_is_in_the_example() -> None:
    text = example()
    for model in (RunConfig, MasterConfig, ExecutorConfig, LLMConfig, RoleLLMConfig):
        for name in model.model_fields:
            if name in ("master", "executor", "llm", "roles"):
                continue  # the tables themselves
            assert re.search(rf"^#? ?{name} = ", text, re.M), f"{model.__name__}.{name}"


def test_the_example_loads_and_keeps_the_key_out(tmp_path) -> None:
    path = tmp_path / "run.toml"
    path.write_text(example().replace('# api_key = "..."', 'api_key = "sk-doc-example"'))
    config = load_config(path, environ={})
    assert config.suite == "hazard-mixed" and config.llm.role("observer") is not None
    assert config.llm.role("global_reflector") is None
    assert config.llm.role("observer").model == "qwen2.5-vl-7b-instruct"
    assert "sk-doc-example" not in config.model_dump_json()
