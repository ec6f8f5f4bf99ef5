"""The exit code a console script would get, for the CLI tests (their fixtures,
``clean_environment`` and ``counted``, are in conftest.py)."""

from __future__ import annotations

from maconav import cli as cli_module


def cli(argv: list[str]) -> int:
    """The exit code a console script would get."""
    try:
        return cli_module.main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
