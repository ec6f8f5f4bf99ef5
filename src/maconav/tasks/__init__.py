"""Ground-truth side: suites, levels, the oracle and the judge. Agents never import this."""

from maconav.tasks.suites import Suite, UnknownSuiteError, get_suite, list_suites

__all__ = ["Suite", "UnknownSuiteError", "get_suite", "list_suites"]
