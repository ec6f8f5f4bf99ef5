"""Run-level errors are one line with exit code 2, before the first episode; episodes that
raise give exit code 3 and are retried alone by a rerun (``maconav --help``'s exit codes)."""

from __future__ import annotations

import doctest
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import pytest
from cli_helpers import cli

from maconav import cli as cli_module
from maconav.eval import episode, preflight
from maconav.experience import ExperienceBank, HashingEncoder, writer_active
from maconav.types import Experience

pytestmark = pytest.mark.usefixtures("clean_environment")

EXPERIENCE = Experience(id="e1", features="a glass door ahead", f_err="door looks open",
                        a_err="MoveForward", cause="transparent obstacle",
                        a_corr="turn left and detour")




def make_bank(path: Path, dim: int = 256) -> Path:
    with ExperienceBank.open(path, HashingEncoder(dim)) as bank:
        bank.add(EXPERIENCE)
    return path


def unwritable(tmp_path: Path) -> Path:
    """A directory this process cannot create anything in (root ignores file modes)."""
    if os.geteuid() == 0:
        return Path("/sys/maconav-test-run")  # sysfs refuses new directories, even to root
    locked = tmp_path / "read-only"
    locked.mkdir()
    locked.chmod(0o500)
    return locked / "run"


def corrupt(d: Path) -> Path:
    bank = make_bank(d / "bank")
    (bank / "experiences.jsonl").write_bytes(b"truncated")
    return bank


def unreadable(d: Path) -> Path:
    bank = make_bank(d / "bank")
    (bank / "manifest.json").write_bytes(b"\xff\xfe not json")
    return bank


BANKS: dict[str, tuple[Callable[[Path], Path], str]] = {
    "corrupt": (corrupt, "BankCorruptError: .* has 9 bytes but the manifest commits"),
    "unreadable manifest": (unreadable, "unreadable manifest"),
    "another dimension": (lambda d: make_bank(d / "bank", dim=64),
                          "BankMismatchError: .*dim 64.*dim 256"),
    "no bank": (lambda d: d / "nothing-here", "no experience bank at"),
}


def one_line(code: int, captured: pytest.CaptureResult[str], expected_code: int = 2) -> str:
    assert code == expected_code, captured.err
    assert "Traceback" not in captured.err + captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("maconav")
    return lines[0]


def test_the_module_doctest() -> None:
    assert doctest.testmod(preflight).failed == 0


@pytest.mark.parametrize("case", sorted(BANKS))
def test_a_bad_bank_is_one_line_before_any_episode(case, tmp_path, capsys, counted) -> None:
    make, message = BANKS[case]
    bank, out = make(tmp_path), tmp_path / "run"
    code = cli(["eval", "--suite", "hazard-glass", "--episodes", "2", "--bank", str(bank),
                "--out", str(out), "--config", _hashing(tmp_path)])
    line = one_line(code, capsys.readouterr())
    assert re.search(message, line), line
    assert counted == [] and not out.exists()


def _hashing(tmp_path: Path) -> str:
    config = tmp_path / "hashing.toml"
    config.write_text('encoder = "hashing"\n')
    return str(config)


def test_a_bank_another_process_is_writing_is_refused(tmp_path, capsys, counted) -> None:
    path = make_bank(tmp_path / "bank")
    writer = ExperienceBank.open(path, HashingEncoder())  # holds the write lock
    try:
        assert writer_active(path)
        code = cli(["eval", "--suite", "hazard-glass", "--episodes", "1", "--bank", str(path),
                    "--out", str(tmp_path / "run"), "--config", _hashing(tmp_path)])
    finally:
        writer.close()
    assert "open for writing by another process" in one_line(code, capsys.readouterr())
    assert counted == [] and not (tmp_path / "run").exists()
    assert not writer_active(path)


def test_a_good_bank_is_read_and_the_run_exits_0(tmp_path, capsys) -> None:
    path = make_bank(tmp_path / "bank")
    assert cli(["eval", "--suite", "chain-3", "--episodes", "1", "--bank", str(path),
                "--out", str(tmp_path / "run"), "--config", _hashing(tmp_path)]) == 0


RUN_LEVEL: dict[str, Callable[[Path], list[str]]] = {
    "scene file not UTF-8": lambda d: ["--suite", "scene:" + _bytes(d / "s.toml",
                                                                    b'name = "caf\xe9"\n')],
    "unknown suite": lambda d: ["--suite", "nowhere"],
    "a level that needs pickup": lambda d: ["--suite", "babyai:BabyAI-Pickup-v0"],
    "wrong type in the config file": lambda d: ["--suite", "chain-3", "--config",
                                                _bytes(d / "c.toml", b'episodes = "many"\n')],
    "an ablation that needs an LLM": lambda d: ["--suite", "chain-3", "--ablation",
                                                "mllm-only"],
}


def _bytes(path: Path, data: bytes) -> str:
    path.write_bytes(data)
    return str(path)


@pytest.mark.parametrize("command", ["eval", "ablate", "transfer"])
@pytest.mark.parametrize("case", sorted(RUN_LEVEL))
def test_run_level_errors_are_one_line_in_every_command(command, case, tmp_path, capsys,
                                                         counted) -> None:
    out = tmp_path / "out"
    argv = [command, *RUN_LEVEL[case](tmp_path), "--out", str(out)]
    if command == "ablate" and case == "an ablation that needs an LLM":
        argv = [a if a != "--ablation" else "--rows" for a in argv]
    argv += ["--episodes", "2"] if command != "transfer" else ["--warmup", "1", "--test", "1"]
    line = one_line(cli(argv), capsys.readouterr())
    assert "error" in line
    assert counted == [] and not out.exists()


@pytest.mark.parametrize("command", ["run", "eval", "ablate", "report"])
@pytest.mark.parametrize("where", ["an existing file", "inside a file", "unwritable"])
def test_an_unusable_out_is_one_line(command, where, tmp_path, capsys, counted) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    out = {"an existing file": afile, "inside a file": afile / "run",
           "unwritable": unwritable(tmp_path)}[where]
    if command == "report":
        argv = ["report", str(_finished_run(tmp_path))]
        capsys.readouterr()
        counted.clear()
    else:
        argv = {"run": ["run"], "eval": ["eval", "--suite", "chain-3", "--episodes", "1"],
                "ablate": ["ablate", "--suite", "chain-3", "--episodes", "1"]}[command]
    line = one_line(cli([*argv, "--out", str(out)]), capsys.readouterr())
    assert str(out) in line and ("a file" in line or "cannot write" in line), line
    assert counted == []
    assert afile.read_text() == "x"


def _finished_run(tmp_path: Path) -> Path:
    run = tmp_path / "finished"
    assert cli(["eval", "--suite", "chain-3", "--episodes", "1", "--out", str(run)]) == 0
    return run


def test_run_render_to_an_unusable_path_fails_before_the_episode(tmp_path, capsys,
                                                                 counted) -> None:
    line = one_line(cli(["run", "--out", str(tmp_path / "run"), "--render",
                         str(unwritable(tmp_path) / "episode.gif")]), capsys.readouterr())
    assert "cannot write" in line and counted == []
    line = one_line(cli(["run", "--out", str(tmp_path / "run"), "--render", str(tmp_path)]),
                    capsys.readouterr())
    assert "is a directory" in line and counted == []


def test_transfer_into_an_unusable_bank_directory_is_one_line(tmp_path, capsys,
                                                               counted) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    for bank in (afile, unwritable(tmp_path)):
        line = one_line(cli(["transfer", "--suite", "chain-3", "--warmup", "1", "--test", "1",
                             "--bank", str(bank)]), capsys.readouterr())
        assert str(bank) in line and "experience bank directory" in line
    assert counted == []


def test_a_real_robot_on_a_missing_port_is_one_line(tmp_path, capsys) -> None:
    line = one_line(cli(["run", "--robot", "limo-serial", "--port",
                         str(tmp_path / "no-such-tty")]), capsys.readouterr())
    assert "no-such-tty" in line


# --------------------------------------------------------------------------- episodes raise


class Flaky:
    """run_episode, but the indices in ``failing`` raise; every call is counted."""

    def __init__(self, failing: set[int]) -> None:
        self.failing, self.calls = failing, []
        self.real = episode.run_episode

    def __call__(self, config, index, **options):
        self.calls.append(index)
        if index in self.failing:
            raise ConnectionError("the model server went away")
        return self.real(config, index, **options)


def test_one_of_five_raises_exit_3_and_a_rerun_retries_only_it(tmp_path, capsys,
                                                               monkeypatch) -> None:
    flaky = Flaky({2})
    monkeypatch.setattr(episode, "run_episode", flaky)
    out = tmp_path / "run"
    argv = ["eval", "--suite", "chain-3", "--episodes", "5", "--out", str(out), "--json"]
    assert cli(argv) == cli_module.EXIT_EPISODES_RAISED == 3
    captured = capsys.readouterr()
    assert "1 of 5 episodes raised" in captured.err and "(episodes 2)" in captured.err
    assert "ConnectionError: the model server went away" in captured.err
    assert str(out / "errors.jsonl") in captured.err
    assert json.loads(captured.out.splitlines()[-1])["episodes"] == 4
    done = [json.loads(line)["index"]
            for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(done) == [0, 1, 3, 4]
    (error,) = (out / "errors.jsonl").read_text().splitlines()
    assert json.loads(error)["index"] == 2

    flaky.failing.clear()
    flaky.calls.clear()
    assert cli(argv) == 0
    assert flaky.calls == [2]
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["episodes"] == 5
    assert not (out / "errors.jsonl").exists(), "errors.jsonl is the latest attempt's"


def test_when_every_episode_raises_it_says_nothing_ran_and_why(tmp_path, capsys,
                                                               monkeypatch) -> None:
    def broken(config, index, **options):
        raise ValueError(f"no floor under seed {config.seed_offset + index}")

    monkeypatch.setattr(episode, "run_episode", broken)
    code = cli(["eval", "--suite", "chain-3", "--episodes", "3", "--out",
                str(tmp_path / "run")])
    captured = capsys.readouterr()
    assert code == 3
    assert "nothing ran: all 3 episodes raised" in captured.err
    assert "the first, episode 0 (seed 0) raised ValueError: no floor under seed 0" in \
        captured.err
    assert "—" not in captured.out and "NL" not in captured.out  # no table of dashes


def test_ablate_and_transfer_exit_3_when_episodes_raise(tmp_path, capsys,
                                                         monkeypatch) -> None:
    flaky = Flaky({1})
    monkeypatch.setattr(episode, "run_episode", flaky)
    monkeypatch.setattr("maconav.eval.transfer.run_episode", flaky)
    assert cli(["ablate", "--suite", "chain-3", "--episodes", "2", "--rows", "full",
                "--out", str(tmp_path / "ab")]) == 3
    assert "1 of 2 episodes raised" in capsys.readouterr().err
    assert cli(["transfer", "--suite", "chain-3", "--warmup", "1", "--test", "1",
                "--out", str(tmp_path / "tr"), "--config", _hashing(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "2 of 3 episodes raised" in err  # the warm and the cold run of test episode 1
    assert len((tmp_path / "tr" / "errors.jsonl").read_text().splitlines()) == 2
