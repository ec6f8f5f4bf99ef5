"""Your own agents through the whole harness: ``--agents MODULE:CALLABLE``.

The callable takes the run's :class:`~maconav.config.RunConfig` and returns a mapping
from role name (``planner``, ``observer``, ``executor``, ``memory``,
``local_reflector``, ``global_reflector``) to an agent; roles it leaves out keep the
configured stack (the ablation row, with its LLM roles). It is called once per episode,
in whichever process runs the episode, so each episode gets fresh agents; the module
must be importable there (the current directory is searched too).

Before the first episode the harness calls it once and checks every agent against its
role's protocol (:func:`maconav.testing.check_agents`): a bad spec, an unknown role or
a missing member is one :class:`AgentsError` line.

>>> from maconav.config import RunConfig
>>> try:
...     custom_agents(RunConfig(agents="maconav.agents.planner:RuleBasedPlanner"))
... except AgentsError as exc:
...     print(str(exc).split(", not")[0])
--agents maconav.agents.planner:RuleBasedPlanner returned a RuleBasedPlanner
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable, Mapping
from typing import Any

from maconav.agents.conformance import AgentCheckError, check_agents
from maconav.agents.protocols import ROLES
from maconav.config import RunConfig

#: What ``--agents`` names: run config → role → agent.
AgentsFactory = Callable[[RunConfig], Mapping[str, Any]]

#: The Master's attribute for each role.
MASTER_ATTRIBUTES = {"planner": "planner", "observer": "observer", "executor": "executor",
                     "memory": "memory", "local_reflector": "local",
                     "global_reflector": "global_reflector"}

#: Roles the Master can run without (None switches them off).
_OPTIONAL = ("local_reflector", "global_reflector")


class AgentsError(ValueError):
    """``--agents`` cannot be used: the spec, the callable, or an agent it returned."""


def load_factory(spec: str) -> AgentsFactory:
    """Import ``MODULE:CALLABLE`` (the callable may be dotted: ``mod:Class.build``)."""
    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise AgentsError(f"--agents {spec}: expected MODULE:CALLABLE, e.g. mymod:build")
    try:
        module = _import(module_name)
    except ImportError as exc:
        raise AgentsError(f"--agents {spec}: cannot import {module_name}: {exc}") from None
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise AgentsError(f"--agents {spec}: {module_name} has no {attribute}")
        target = getattr(target, part)
    if not callable(target):
        raise AgentsError(f"--agents {spec}: {attribute} is a {type(target).__name__}, not a "
                          "callable taking the run config")
    return target


def _import(name: str) -> Any:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        if exc.name != name.split(".")[0] or here in sys.path:
            raise
        sys.path.append(here)  # like ``python -m``: a module in the current directory
        return importlib.import_module(name)


def custom_agents(config: RunConfig) -> dict[str, Any]:
    """The agents ``config.agents`` builds for one episode, checked; {} without it."""
    if config.agents is None:
        return {}
    spec = config.agents
    try:
        built = load_factory(spec)(config)
    except AgentsError:
        raise
    except Exception as exc:
        raise AgentsError(f"--agents {spec} raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(built, Mapping):
        raise AgentsError(f"--agents {spec} returned a {type(built).__name__}, not a mapping "
                          f"from role to agent (roles: {', '.join(ROLES)})")
    unknown = sorted(str(role) for role in built if role not in ROLES)
    if unknown:
        raise AgentsError(f"--agents {spec}: unknown role {', '.join(unknown)}; roles are "
                          f"{', '.join(ROLES)}")
    missing = sorted(role for role, agent in built.items()
                     if agent is None and role not in _OPTIONAL)
    if missing:
        raise AgentsError(f"--agents {spec}: {', '.join(missing)} cannot be None (only "
                          f"{' and '.join(_OPTIONAL)} can be switched off)")
    try:
        check_agents(built)
    except AgentCheckError as exc:
        raise AgentsError(f"--agents {spec}: {exc}") from None
    return dict(built)


def install_agents(master: Any, agents: Mapping[str, Any]) -> None:
    """Put checked custom agents into a built Master, role by role."""
    for role, agent in agents.items():
        setattr(master, MASTER_ATTRIBUTES[role], agent)
