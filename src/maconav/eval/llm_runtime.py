"""The LLM side of a run: one backend per configured role, one call ledger, one cassette.

Built once per run from ``RunConfig.llm`` and installed into every episode's
Master, so HTTP connections, the cassette and the spending cap span the run.
``base_url = "mirror"`` puts :class:`~maconav.agents.llm.mirror.MirrorBackend`
behind every role: no server, the rule-based answers, real call counts.

>>> from maconav.config import LLMConfig
>>> runtime = llm_runtime(LLMConfig(base_url="mirror", schedule="economy"))
>>> sorted(runtime.backends), runtime.describe()["executor"]
(['executor', 'global_reflector', 'observer', 'planner'], 'llm mirror (mirror)')
>>> llm_runtime(LLMConfig()) is None
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, get_args

from maconav.agents.llm.mirror import MirrorBackend
from maconav.agents.llm.stack import install_llm_agents
from maconav.config import LLMConfig, LLMRole, StructuredMode
from maconav.llm.accounting import CallLedger, PriceTable
from maconav.llm.backend import LLMBackend
from maconav.llm.cassette import CassetteBackend
from maconav.llm.errors import ServerCheckError
from maconav.llm.openai import OpenAICompatibleClient, RetryPolicy
from maconav.llm.preflight import check_server
from maconav.llm.preflight import public_url as _public_url
from maconav.llm.types import Decoding

if TYPE_CHECKING:
    from maconav.master import Master

MIRROR = "mirror"


@dataclass
class LLMRuntime:
    """Backends by role, the run's ledger, and the settings the agents need."""

    config: LLMConfig
    backends: dict[str, LLMBackend]
    ledger: CallLedger
    _clients: list[OpenAICompatibleClient] = field(default_factory=list)

    def decoding(self, repeat: int = 0) -> Decoding:
        """The run's sampling settings; repeat ``r`` of ``eval --repeats`` samples with
        seed ``r`` (repeat 0 is the plain run, seed 0), so repeats differ in sampling as
        in perception noise when the temperature is above 0."""
        return Decoding(temperature=self.config.temperature, max_tokens=self.config.max_tokens,
                        seed=repeat)

    def install(self, master: Master, repeat: int = 0) -> None:
        """Replace the Master's agents by LLM ones (its own become their fall-backs)."""
        master.ledger = self.ledger
        install_llm_agents(
            master, self.backends, self.ledger, schedule=self.config.schedule,
            max_reasks=self.config.max_reasks, vision=self.config.vision,
            guard_steps=self.config.guard_steps, decoding=self.decoding(repeat))

    def describe(self) -> dict[str, str]:
        """Role → "llm MODEL (SERVER)" for run manifests: no credentials, no query."""
        out = {}
        for role in self.backends:
            settings = self.config.role(role)  # type: ignore[arg-type]
            assert settings is not None and settings.base_url is not None
            name = "global_reflection" if role == "global_reflector" else role
            out[name] = f"llm {self.backends[role].model} ({public_url(settings.base_url)})"
        return out

    def check(self) -> None:
        """Check every server the run will call: :func:`check_servers` on the config."""
        check_servers(self.config)

    def close(self) -> None:
        for client in self._clients:
            client.close()


def public_url(url: str) -> str:
    """``url`` without user info, query or fragment (they may hold secrets).

    >>> public_url("https://user:sk-1@api.example.com/v1?key=sk-2")
    'https://api.example.com/v1'
    """
    return url if url == MIRROR else _public_url(url)


#: (server, model, mode, timeout) that passed :func:`check_servers` in this process
_PASSED: set[tuple[str, str, str, float]] = set()


def check_servers(config: LLMConfig) -> None:
    """Check every server ``config`` calls (see :mod:`maconav.llm.preflight`), once per
    server, model and mode; a replayed cassette or the mirror needs none. Raises
    :class:`~maconav.llm.errors.ServerCheckError` naming the roles. A combination that
    passed is not asked again in this process (a server that dies later is caught by the
    run's transport-failure limit)."""
    if config.cassette is not None and config.cassette_mode == "replay":
        return
    api_key = config.api_key.get_secret_value() if config.api_key is not None else None
    roles: dict[tuple[str, str, str, float], list[str]] = {}
    for role in get_args(LLMRole):
        settings = config.role(role)
        if settings is None or settings.base_url is None or settings.base_url == MIRROR:
            continue
        assert settings.model and settings.structured_mode and settings.timeout
        key = (settings.base_url, settings.model, settings.structured_mode,
               settings.timeout)
        roles.setdefault(key, []).append(role)
    for checked, names in roles.items():
        if checked in _PASSED:
            continue  # the CLI's preflight and run_suite's ask once per server and mode
        url, model, mode, timeout = checked
        try:
            check_server(url, model, mode, api_key, timeout)  # type: ignore[arg-type]
        except ServerCheckError as error:
            raise ServerCheckError(f"{', '.join(names)}: {error}") from None
        _PASSED.add(checked)


def llm_runtime(config: LLMConfig) -> LLMRuntime | None:
    """The runtime for ``config``, or None when no role has a model."""
    roles = [role for role in get_args(LLMRole) if config.role(role) is not None]
    if not roles:
        return None
    prices = PriceTable.load(config.prices) if config.prices is not None else None
    ledger = CallLedger(prices=prices, spend_cap=config.spend_cap_usd,
                        max_failures=config.max_failures, on_failure=config.on_failure)
    runtime = LLMRuntime(config=config, backends={}, ledger=ledger)
    api_key = config.api_key.get_secret_value() if config.api_key is not None else None
    shared: dict[tuple[str, str, str, float], LLMBackend] = {}
    for role in roles:
        settings = config.role(role)
        assert settings is not None and settings.base_url is not None
        assert settings.model is not None and settings.structured_mode is not None
        assert settings.timeout is not None
        key = (settings.base_url, settings.model, settings.structured_mode, settings.timeout)
        if key not in shared:
            shared[key] = _backend(runtime, settings.base_url, settings.model,
                                   settings.structured_mode, settings.timeout, api_key)
        runtime.backends[role] = shared[key]
    return runtime


def _backend(runtime: LLMRuntime, base_url: str, model: str, mode: StructuredMode,
             timeout: float, api_key: str | None) -> LLMBackend:
    config = runtime.config
    if config.cassette is not None and config.cassette_mode == "replay":
        return CassetteBackend(None, config.cassette, "replay", model=model)
    backend: LLMBackend
    if base_url == MIRROR:
        backend = MirrorBackend()
    else:
        client = OpenAICompatibleClient(
            base_url, model, api_key, structured_mode=mode, timeout=timeout,
            max_images=config.max_images,
            retry=RetryPolicy(max_attempts=config.max_attempts,
                              time_budget_s=config.retry_budget_s))
        runtime._clients.append(client)
        backend = client
    if config.cassette is not None:
        backend = CassetteBackend(backend, config.cassette, config.cassette_mode, model=model)
    return backend
