"""Every fenced block of README.md and docs/*.md marked runnable runs, so a doc cannot
drift from the code.

The marker is the info string's second word (the convention is in docs/architecture.md,
"Runnable documentation"):

- ```` ```python runnable ````: the block runs as a script, alone, in a fresh process;
- ```` ```bash runnable ````: the block runs under ``bash -euo pipefail``;
- ```` ```console runnable ````: a shell session; each ``$ command`` runs and what it
  prints (stdout and stderr) must match the lines under it, where ``...`` matches anything
  (doctest's ELLIPSIS); a non-zero exit is fine, the output says what happened.

``runnable slow`` marks a block that takes more than a few seconds (run with ``-m slow``).
Blocks run in a scratch directory holding links to the repository's ``examples/`` and
``benchmarks/``, with ``maconav`` and ``python`` on PATH meaning this checkout.
"""

from __future__ import annotations

import doctest
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(?P<lang>\w+)(?P<flags>[^\n]*)\n(?P<body>.*?)^```", re.M | re.S)
LANGUAGES = {"python", "bash", "sh", "console"}


@dataclass(frozen=True)
class Block:
    doc: Path
    line: int
    lang: str
    body: str
    slow: bool

    @property
    def id(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def runnable_blocks() -> list[Block]:
    blocks = []
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            flags = match["flags"].split()
            if "runnable" not in flags:
                continue
            assert match["lang"] in LANGUAGES, f"{doc}: cannot run a {match['lang']} block"
            blocks.append(Block(doc, text.count("\n", 0, match.start()) + 1, match["lang"],
                                match["body"], "slow" in flags))
    return blocks


BLOCKS = runnable_blocks()


def _params() -> list[object]:
    return [pytest.param(b, id=b.id, marks=[pytest.mark.slow] if b.slow else [])
            for b in BLOCKS]


@pytest.fixture
def scratch(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A working directory and an environment where ``maconav`` is this checkout."""
    for name in ("examples", "benchmarks"):
        (tmp_path / name).symlink_to(ROOT / name)
    bin_dir = tmp_path / ".bin"
    bin_dir.mkdir()
    (bin_dir / "maconav").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m maconav.cli "$@"\n')
    (bin_dir / "python").write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    for shim in bin_dir.iterdir():
        shim.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MACONAV_")}
    env.update(PATH=f"{bin_dir}{os.pathsep}{env.get('PATH', '')}",
               PYTHONPATH=str(ROOT / "src"), COLUMNS="100", HF_HUB_OFFLINE="1")
    return tmp_path, env


def test_the_docs_have_runnable_blocks() -> None:
    assert len(BLOCKS) >= 8 and any(not b.slow for b in BLOCKS)
    assert {b.lang for b in BLOCKS} >= {"python", "bash", "console"}


@pytest.mark.parametrize("block", _params())
def test_a_runnable_block_runs(block: Block, scratch: tuple[Path, dict[str, str]]) -> None:
    cwd, env = scratch
    if block.lang == "python":
        _check(subprocess.run([sys.executable, "-c", block.body], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=600), block)
    elif block.lang in ("bash", "sh"):
        _check(subprocess.run(["bash", "-euo", "pipefail", "-c", block.body], cwd=cwd,
                              env=env, capture_output=True, text=True, timeout=600), block)
    else:
        for command, expected in _session(block.body):
            done = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  timeout=600)
            checker = doctest.OutputChecker()
            assert checker.check_output(expected, done.stdout, doctest.ELLIPSIS), (
                f"{block.id}: $ {command}\nexpected:\n{expected}got:\n{done.stdout}")


def _check(done: subprocess.CompletedProcess[str], block: Block) -> None:
    assert done.returncode == 0, f"{block.id} exited {done.returncode}:\n{done.stderr[-3000:]}"


def _session(body: str) -> list[tuple[str, str]]:
    """(command, expected output) pairs of a console block."""
    pairs: list[tuple[str, str]] = []
    for line in body.splitlines(keepends=True):
        if line.startswith("$ "):
            pairs.append((line[2:].strip(), ""))
        else:
            assert pairs, f"console output before any command: {line!r}"
            pairs[-1] = (pairs[-1][0], pairs[-1][1] + line)
    return pairs
