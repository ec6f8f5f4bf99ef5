"""``maconav run --robot rosbridge`` against the local rosbridge test server."""

from __future__ import annotations

from maconav.cli import main
from maconav.robots.rosbridge_server import RosbridgeTestServer
from maconav.robots.views import demo_world

from .conftest import needs


def test_run_over_rosbridge_reaches_the_three_targets(capsys) -> None:
    needs("websockets", "the rosbridge test server")
    needs("roslibpy", "the rosbridge adapter")
    with RosbridgeTestServer(port=0, world=demo_world(), start=None) as server:
        code = main(["run", "--robot", "rosbridge", "--host", "127.0.0.1", "--port",
                     str(server.port)])
        last = server.last_command()
    out = capsys.readouterr().out
    assert code == 0, out
    assert "outcome: DONE" in out
    assert last is not None


def test_run_over_rosbridge_needs_a_host_and_a_numeric_port(capsys) -> None:
    assert main(["run", "--robot", "rosbridge"]) == 2
    assert "--host" in capsys.readouterr().err
    assert main(["run", "--robot", "rosbridge", "--host", "h", "--port", "x"]) == 2
    assert "is a number" in capsys.readouterr().err
