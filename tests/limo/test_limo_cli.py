"""``maconav run --robot limo-serial`` against the emulator, and ``maconav limo-emulator``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from maconav.cli import main
from maconav.robots.limo import LimoEmulator, demo_world

from .conftest import needs_pyserial


def test_run_on_the_emulated_limo_reaches_the_three_targets(capsys) -> None:
    needs_pyserial()
    with LimoEmulator(world=demo_world()) as emulator:
        code = main(["run", "--robot", "limo-serial", "--port", emulator.path])
        last = emulator.last_command
    out = capsys.readouterr().out
    assert code == 0
    assert "outcome: DONE" in out and "EVALUATION → DONE" in out
    assert last is not None and (last.linear_mmps, last.angular_mradps) == (0, 0)  # stopped


def test_run_on_a_limo_without_a_port_is_a_one_line_error(capsys) -> None:
    assert main(["run", "--robot", "limo-serial"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--port" in err[0]


def test_the_emulator_command_prints_its_pty_and_stops_on_sigterm() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "maconav.cli", "limo-emulator"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip() if proc.stdout else ""
        assert path.startswith("/dev/") and os.path.exists(path)
        time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            pytest.fail("the emulator did not stop on SIGTERM")
