"""Run-level checks: what belongs to the run rather than to one episode, checked before
the first episode so a broken run fails at once, with one line, instead of episode by
episode.

:func:`preflight` runs every check in :data:`CHECKS` on a config (the suite or scene
file, the ablation, the stored experience bank), then :func:`check_out_dir` on the run
directory. Each raises :class:`RunError` with a message naming the problem. A new
run-level check (e.g. that the LLM servers answer) is a function of the config appended
to :data:`CHECKS`.

>>> from maconav.config import LLMConfig, RunConfig
>>> preflight(RunConfig(suite="chain-3"))
>>> preflight(RunConfig(suite="nope"))  # doctest: +ELLIPSIS
Traceback (most recent call last):
  ...
maconav.eval.preflight.RunError: unknown suite 'nope'; ...
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

from maconav.config import RunConfig
from maconav.eval.ablation_rows import (
    AblationNotApplicable,
    UnknownAblationError,
    encoder,
    get_ablation,
)
from maconav.eval.custom_agents import AgentsError
from maconav.eval.llm_runtime import check_servers
from maconav.experience import BankError, ExperienceBank, writer_active
from maconav.robots.minigrid import UnsupportedMissionError
from maconav.tasks.suites import UnknownSuiteError, get_suite


class RunError(RuntimeError):
    """A run that cannot start or go on (its suite, bank, run directory, backends…); the
    message names the problem."""


def check_suite(config: RunConfig) -> None:
    """The suite exists; a scene file reads and validates; a BabyAI level is go-to only."""
    try:
        get_suite(config.suite)
    except (UnknownSuiteError, UnsupportedMissionError) as exc:
        raise RunError(str(exc)) from exc


def check_ablation(config: RunConfig) -> None:
    """The ablation exists and can run with these LLM settings."""
    try:
        get_ablation(config.ablation).llm_config(config.llm)
    except (UnknownAblationError, AblationNotApplicable) as exc:
        raise RunError(str(exc)) from exc


def check_bank(config: RunConfig) -> None:
    """``config.bank`` (read frozen by every episode) opens with this encoder and is not
    being written by another process (its episodes would read a bank that changes)."""
    if config.bank is None:
        return
    path = config.bank
    try:
        psi = encoder(config.encoder)
    except (ValueError, ImportError) as exc:
        raise RunError(str(exc)) from exc
    try:
        ExperienceBank.open(path, psi, create=False, read_only=True).close()
        if writer_active(path):
            raise RunError(f"experience bank {path} is open for writing by another process; "
                           "a frozen read needs it finished (close the writer first)")
    except FileNotFoundError as exc:
        raise RunError(str(exc)) from exc
    except BankError as exc:
        raise RunError(f"{type(exc).__name__}: {exc}") from exc
    except OSError as exc:
        raise RunError(f"cannot read experience bank {path}: {exc.strerror or exc}") from exc


#: The config checks :func:`preflight` runs, in order.
def check_custom_agents(config: RunConfig) -> None:
    """``config.agents`` imports, returns a mapping of known roles, each agent satisfies
    its role's protocol, and the row is a Master row (baselines have no roles)."""
    try:
        get_ablation(config.ablation).check_agents_option(config)
    except AgentsError as exc:
        raise RunError(str(exc)) from exc


def check_llm_servers(config: RunConfig) -> None:
    """Every model server the run's ablation row calls answers: reachable, the model
    listed, each role's structured mode honoured (``llm.check_servers = false`` skips)."""
    llm = get_ablation(config.ablation).llm_config(config.llm)
    if llm.check_servers:
        check_servers(llm)


CHECKS: list[Callable[[RunConfig], None]] = [check_suite, check_ablation, check_bank,
                                             check_custom_agents, check_llm_servers]


def check_out_dir(out: Path, what: str = "the run directory", flag: str = "--out") -> None:
    """``out`` is (or can be made) a writable directory. Creates it, and nothing in it."""
    if out.exists() and not out.is_dir():
        raise RunError(f"{what} {out} is a file; give {flag} a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise RunError(f"cannot write {what} {out}: {exc.strerror or exc}") from exc


def check_file_target(path: Path, what: str) -> None:
    """A file about to be written at ``path`` (e.g. a GIF) can be: its directory can be
    made and written, and ``path`` is not a directory."""
    if path.is_dir():
        raise RunError(f"{what} {path} is a directory; give a file name")
    check_out_dir(path.parent, f"the directory of {what}", what)


def preflight(config: RunConfig, out: Path | None = None) -> None:
    """Every run-level check on ``config``, then on the run directory ``out`` if given."""
    for check in CHECKS:
        check(config)
    if out is not None:
        check_out_dir(out)
