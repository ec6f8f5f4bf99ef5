"""The AgileX Limo PRO: its serial protocol, a pty emulator and the serial Robot adapter.

>>> from maconav.robots.limo import LimoSerialRobot, LimoEmulator, SyntheticViewSource
>>> with LimoEmulator(demo_world()) as base:  # doctest: +SKIP
...     with LimoSerialRobot(base.path, view_source=SyntheticViewSource(base.world)) as r:
...         r.reset()

pyserial (``pip install 'maconav[limo]'``) is imported only when a port is opened.
"""

from maconav.robots.limo.emulator import (
    Faults,
    LimoEmulator,
    SyntheticViewSource,
    World,
    WorldObject,
    demo_world,
)
from maconav.robots.limo.protocol import ErrorBits, FrameDecoder, MotionMode
from maconav.robots.limo.serial import LimoSerialClient, LimoSerialRobot, ViewSource

__all__ = [
    "ErrorBits", "Faults", "FrameDecoder", "LimoEmulator", "LimoSerialClient",
    "LimoSerialRobot", "MotionMode", "SyntheticViewSource", "ViewSource", "World",
    "WorldObject", "demo_world",
]
