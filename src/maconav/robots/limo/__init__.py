"""The AgileX Limo PRO: its serial protocol, a pty emulator and the serial Robot adapter.

>>> from maconav.robots.limo import LimoEmulator, LimoSerialRobot, SyntheticViewSource
>>> with LimoEmulator(demo_world()) as base:  # doctest: +SKIP
...     with LimoSerialRobot(base.path, view_source=SyntheticViewSource(base.world)) as r:
...         r.reset()

Names are imported on first use, so ``python -m maconav.robots.limo.emulator`` runs
cleanly; pyserial (``pip install 'maconav[limo]'``) is imported only when a port opens.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Faults": "emulator", "LimoEmulator": "emulator",
    "ErrorBits": "protocol", "FrameDecoder": "protocol", "MotionMode": "protocol",
    "LimoSerialClient": "serial", "LimoSerialRobot": "serial", "ViewSource": "serial",
    # the described room and its synthetic views live in maconav.robots.views
    "SyntheticViewSource": "maconav.robots.views", "World": "maconav.robots.views",
    "WorldObject": "maconav.robots.views", "demo_world": "maconav.robots.views",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    where = module if module.startswith("maconav.") else f"{__name__}.{module}"
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
