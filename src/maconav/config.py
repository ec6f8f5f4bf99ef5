"""Run configuration: a pydantic model, read from a TOML file, with environment overrides.

A TOML file holds the same fields as ``RunConfig`` (tables for ``master``,
``executor`` and ``llm``, with per-role ``[llm.roles.<role>]`` tables).
Environment variables ``MACONAV_<FIELD>`` override top-level fields, and
``MACONAV_<TABLE>__<FIELD>`` fields of a table, e.g.
``MACONAV_MASTER__MAX_STEPS_PER_SUBTASK=200`` or ``MACONAV_LLM__MODEL=qwen``.
``MACONAV_API_KEY``, ``MACONAV_ALLOW_NETWORK`` and ``MACONAV_GUARD_NETWORK`` are not
config fields.

>>> load_config(None, environ={"MACONAV_SUITE": "chain-5"}).suite
'chain-5'
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, SecretStr, ValidationError, field_validator

from maconav.master import MasterConfig
from maconav.robots.timing import get_profile
from maconav.types import Model

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ENV_PREFIX = "MACONAV_"
#: ``MACONAV_*`` variables that are not config fields.
_NOT_FIELDS = {"CONFIG", "API_KEY", "ALLOW_NETWORK", "GUARD_NETWORK"}


class ConfigError(ValueError):
    """A configuration file or override that cannot be used; the message names the problem."""


class ExecutorConfig(Model):
    gain_cap: int = Field(default=30, ge=0)
    gain_weight: float = Field(default=0.5, ge=0)
    commitment: float = Field(default=4.0, ge=0)
    patience: int = Field(default=4, ge=0)
    door_bonus: float = Field(default=0.0, ge=0)


StructuredMode = Literal["json_schema", "json_object_schema", "tools", "prompt"]
LLMRole = Literal["planner", "observer", "executor", "global_reflector"]


class RoleLLMConfig(Model):
    """Per-role overrides of the ``[llm]`` table (``[llm.roles.observer]``, …)."""

    base_url: str | None = None
    model: str | None = None
    structured_mode: StructuredMode | None = None
    timeout: float | None = Field(default=None, gt=0)
    enabled: bool = Field(default=True, description="false keeps this role rule-based")


class LLMConfig(Model):
    """Which model server drives which role; ``base_url`` None = no LLM at all.

    The API key is read from ``api_key`` (never written to run manifests, traces or
    cassettes), else ``$MACONAV_API_KEY``, else ``$OPENAI_API_KEY``.
    """

    base_url: str | None = Field(default=None, description="an OpenAI-compatible /v1 root")
    model: str = "default"
    structured_mode: StructuredMode = "json_schema"
    timeout: float = Field(default=60.0, gt=0, description="read timeout per request, s")
    api_key: SecretStr | None = Field(default=None, exclude=True)
    roles: dict[LLMRole, RoleLLMConfig] = Field(
        default_factory=dict, description="per-role overrides; unlisted roles use the table")
    schedule: Literal["paper", "economy"] = "paper"
    max_reasks: int = Field(default=2, ge=0)
    max_attempts: int = Field(default=4, ge=1, description="HTTP attempts per call")
    retry_budget_s: float = Field(default=120.0, gt=0, description="time for one call's tries")
    vision: bool = Field(default=False, description="send the observer the camera images")
    max_images: int | None = Field(default=4, ge=1)
    temperature: float = Field(default=0.0, ge=0)
    max_tokens: int = Field(default=512, gt=0)
    cassette: Path | None = Field(default=None, description="JSONL record/replay file")
    cassette_mode: Literal["record", "replay", "auto"] = "auto"
    prices: Path | None = Field(default=None, description="JSON/TOML price table")
    spend_cap_usd: float | None = Field(default=None, ge=0)
    on_failure: Literal["stop", "fallback"] = Field(
        default="stop", description="after max_failures consecutive transport failures of a "
        "role: stop the run, or answer with the rule-based agent for the rest of it")
    max_failures: int = Field(default=3, ge=1, description="consecutive transport failures "
                                                            "of one role that count as down")
    check_servers: bool = Field(default=True, description="check every server (models, "
                                "structured mode) before the first episode")
    guard_steps: int = Field(default=8, ge=1, description="actions on a subtask without a "
                             "new vertex before the progress guard steps in")

    def role(self, name: LLMRole) -> RoleLLMConfig | None:
        """The effective settings of one role, or None when it stays rule-based."""
        own = self.roles.get(name, RoleLLMConfig())
        base_url = own.base_url or self.base_url
        if not own.enabled or base_url is None:
            return None
        return RoleLLMConfig(base_url=base_url, model=own.model or self.model,
                             structured_mode=own.structured_mode or self.structured_mode,
                             timeout=own.timeout or self.timeout)


class RunConfig(Model):
    """Everything that decides a run's results (recorded in run.json)."""

    suite: str = "chain-3"
    episodes: int = Field(default=1, ge=1)
    seed_offset: int = Field(default=0, ge=0)
    repeat: int = Field(default=0, ge=0, description="repeat of the same episodes "
                        "(eval --repeats): r > 0 reseeds perception noise; 0 is the plain run")
    ablation: str = "full"
    radius_m: float = Field(default=1.0, gt=0, description="r for OSR")
    encoder: str = Field(default="default",
                         description="Ψ of shared banks (transfer): default, minilm or hashing")
    tau_risk: float = Field(default=0.8, ge=-1, le=1, description="risk alert threshold")
    bank: Path | None = Field(
        default=None, description="a stored experience bank every episode reads, frozen "
                                  "(none: each episode starts with an empty bank)")
    agents: str | None = Field(
        default=None, description="MODULE:CALLABLE: your own agents; the callable takes "
                                  "this config and returns role → agent (roles left out keep "
                                  "the configured stack)")
    timing: str = Field(default="limo", description="the mission clock's timing profile: "
                        "a built-in name or a .toml file (maconav.robots.timing)")
    master: MasterConfig = Field(default_factory=MasterConfig)
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)
    llm: LLMConfig = Field(default_factory=LLMConfig)

    @field_validator("timing")
    @classmethod
    def _known_profile(cls, value: str) -> str:
        get_profile(value)  # a clear error now rather than after the first episode
        return value


def _env_overrides(environ: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in environ.items():
        if not key.startswith(ENV_PREFIX) or key[len(ENV_PREFIX):] in _NOT_FIELDS:
            continue
        path = key[len(ENV_PREFIX):].lower().split("__")
        target = out
        for part in path[:-1]:
            target = target.setdefault(part, {})
        target[path[-1]] = value
    return out


def _merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def load_config(
    path: str | Path | None,
    overrides: Mapping[str, Any] | None = None,
    environ: Mapping[str, str] | None = None,
) -> RunConfig:
    """File (or ``$MACONAV_CONFIG``) < environment < explicit ``overrides`` (CLI flags)."""
    env = os.environ if environ is None else environ
    path = path or env.get(ENV_PREFIX + "CONFIG")
    data: dict[str, Any] = {}
    if path:
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"cannot read config {path}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"config {path} is not UTF-8 text: {exc.reason} at byte "
                              f"{exc.start}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config {path} is not valid TOML: {exc}") from None
    environment = _env_overrides(env)
    # each layer alone first, so a bad value is named where it is written, even when a
    # higher layer (a flag) would override it
    _validate(data, lambda where: f"config {path}: bad value for {where}")
    _validate(environment, lambda where: f"bad value in ${ENV_PREFIX}"
                                         f"{where.upper().replace('.', '__')} ({where})")
    return _validate(_merge(_merge(data, environment), overrides or {}),
                     lambda where: f"bad config value for {where}")


def _validate(data: Mapping[str, Any], name: Callable[[str], str]) -> RunConfig:
    """``data`` as a RunConfig; else a ConfigError naming (``name(field path)``) the first
    bad field and its value."""
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "config"
        if first["type"] == "extra_forbidden":
            raise ConfigError(f"{name(where)}: not a config field") from None
        raise ConfigError(f"{name(where)}: {first['msg']} (got {first['input']!r})") from None
