"""Run by test_transports.py in a fresh process: roslibpy's asyncio transport.

(Autobahn's txaio binds one async framework per process, so the asyncio transport
cannot be tried in the pytest process, which uses twisted.)
"""

from __future__ import annotations

import threading

from maconav.robots.rosbridge import RosbridgeRobot
from maconav.robots.rosbridge_server import RosbridgeTestServer
from maconav.types import Action

options = {"transport": "asyncio", "image_topic": None}
brisk = dict(max_linear=1.0, linear_accel=4.0, max_angular=5.0, angular_accel=20.0)
with RosbridgeTestServer(port=0, linear_accel=5.0, angular_accel=25.0, max_angular=6.0) as server:
    for k in range(2):  # the shared loop stops with the last client and restarts
        with RosbridgeRobot("127.0.0.1", server.port, rate_hz=50.0, client_options=options,
                            driver_options=brisk) as robot:
            robot.reset()
            out = robot.execute(Action.TURN_LEFT)
            print(f"turn {k}: {out.status.value} {out.pose.theta:.3f}")
        loops = [t.name for t in threading.enumerate() if t.name == "roslibpy-asyncio"]
        print(f"after close {k}: zero={robot.client.closed_with_zero} loop threads={loops}")
    print(f"last command {server.last_command()}")
