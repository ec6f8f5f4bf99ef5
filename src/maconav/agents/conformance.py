"""Check agents against their role's protocol before the first step.

``check_agents({"executor": my_executor, ...})`` raises :class:`AgentCheckError`, one
line naming the role and the member, when an agent lacks a required member, has one
that is not a method, or has a method the Master cannot call with the protocol's
arguments. Optional hooks (e.g. ``Executor.alternative``) are checked when present.

>>> try:
...     check_agents({"executor": object()})
... except AgentCheckError as exc:
...     print(exc)
executor (object): missing reset(pose) of the Executor protocol
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

from maconav.agents.protocols import OPTIONAL_HOOKS, ROLES

_MISSING = object()


class AgentCheckError(TypeError):
    """An agent does not satisfy its role's protocol; ``role`` and ``member`` name where."""

    def __init__(self, role: str, member: str, detail: str) -> None:
        super().__init__(detail)
        self.role = role
        self.member = member


def _members(protocol: type) -> list[tuple[str, Any]]:
    """The protocol's own members in declaration order: (name, function or property)."""
    return [(name, value) for name, value in vars(protocol).items()
            if not name.startswith("_") and (inspect.isfunction(value)
                                              or isinstance(value, property))]


def _params(function: Any) -> list[str]:
    return list(inspect.signature(function).parameters)[1:]  # without self


def _call(name: str, function: Any) -> str:
    return f"{name}({', '.join(_params(function))})"


def _check_member(role: str, agent: Any, protocol: type, name: str, spec: Any,
                  required: bool) -> None:
    who = f"{role} ({type(agent).__name__})"
    found = inspect.getattr_static(agent, name, _MISSING)
    if found is _MISSING:
        if required:
            shown = name if isinstance(spec, property) else _call(name, spec)
            raise AgentCheckError(role, name, f"{who}: missing {shown} of the "
                                              f"{protocol.__name__} protocol")
        return
    if isinstance(spec, property):
        return  # an attribute or a property: reading it is the agent's business
    member = getattr(agent, name)
    if not callable(member):
        raise AgentCheckError(role, name, f"{who}: {name} is a {type(member).__name__}, not a "
                                          f"method; the Master calls {_call(name, spec)}")
    try:
        signature = inspect.signature(member)
    except (TypeError, ValueError):  # a builtin without a signature: cannot tell
        return
    arguments = _params(spec)
    try:
        signature.bind(*arguments)
    except TypeError:
        raise AgentCheckError(
            role, name, f"{who}: {name}({', '.join(signature.parameters)}) cannot be called as "
                        f"{_call(name, spec)}, as the Master does") from None


def check_agent(role: str, agent: Any) -> None:
    """Check one agent against the protocol of ``role`` (a key of ``ROLES``)."""
    if role not in ROLES:
        raise AgentCheckError(role, "", f"unknown role {role!r}; roles are "
                                        f"{', '.join(ROLES)}")
    protocol = ROLES[role]
    for name, spec in _members(protocol):
        _check_member(role, agent, protocol, name, spec, required=True)
    for hook in OPTIONAL_HOOKS.get(role, ()):
        for name, spec in _members(hook):
            _check_member(role, agent, hook, name, spec, required=False)


def check_agents(agents: Mapping[str, Any]) -> None:
    """Check each ``role → agent``; None (a role switched off) is skipped."""
    for role, agent in agents.items():
        if agent is not None:
            check_agent(role, agent)
