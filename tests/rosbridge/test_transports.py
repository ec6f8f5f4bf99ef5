"""roslibpy's transports: twisted (in this process) and asyncio (in a fresh one)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from .conftest import needs


def test_asyncio_transport_in_a_fresh_process() -> None:
    needs("websockets", "the rosbridge test server")
    needs("roslibpy", "the rosbridge adapter")
    script = Path(__file__).with_name("asyncio_client.py")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("turn 0: turned 1.5") and lines[2].startswith("turn 1: turned")
    # each close sent its zero and stopped the shared asyncio loop thread
    assert lines[1] == lines[3].replace("close 1", "close 0") == \
        "after close 0: zero=True loop threads=[]"
    assert lines[4] == "last command (0.0, 0.0)"


def test_this_process_uses_twisted_and_keeps_its_reactor(server) -> None:
    from twisted.internet import reactor

    from .conftest import make_robot

    with make_robot(server, client_options={"image_topic": None}) as robot:
        assert type(robot.client.ros.factory).__name__ == "AutobahnRosBridgeClientFactory"
    assert reactor.running  # a stopped reactor could never run again in this process
