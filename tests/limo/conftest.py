"""Shared Limo test setup: an emulator on a pty, a raw protocol client, a robot factory."""

from __future__ import annotations

import math
import os
import select
import time
from collections.abc import Iterator

import pytest

from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.limo.protocol import Frame, FrameDecoder, encode
from maconav.robots.limo.serial import LimoSerialRobot
from maconav.robots.views import World

#: Brisk but Limo-feasible gains (it does 1 m/s) so the sequences fit the test budget;
#: the emulator's acceleration limits are raised to match.
FAST = dict(max_linear=0.6, linear_accel=2.0, max_angular=3.0, angular_accel=10.0)
FAST_BASE = dict(linear_accel=3.0, angular_accel=12.0)


def open_world() -> World:
    """A 15 m × 15 m empty room, starting in the middle: nothing to bump into."""
    return World(cols=61, rows=61, start=(30, 30, 0))


@pytest.fixture
def emulator() -> Iterator[LimoEmulator]:
    with LimoEmulator(world=open_world(), **FAST_BASE) as emu:
        yield emu


def needs_pyserial() -> None:
    """Skip the calling test without the limo extra (the serial adapter opens the pty with
    pyserial; the emulator needs nothing)."""
    pytest.importorskip("serial", reason="the Limo serial adapter needs pyserial: "
                        "pip install 'maconav[limo]'")


def make_robot(emu: LimoEmulator, **kwargs) -> LimoSerialRobot:
    needs_pyserial()
    kwargs.setdefault("driver_options", FAST)
    return LimoSerialRobot(emu.path, **kwargs)


class RawClient:
    """Speaks the protocol on the pty directly (no adapter), for emulator tests."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.decoder = FrameDecoder()

    def send(self, frame: Frame) -> None:
        os.write(self.fd, encode(frame))

    def read_for(self, seconds: float) -> list[Frame]:
        frames: list[Frame] = []
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.fd], [], [], left)
            if ready:
                try:
                    frames += self.decoder.feed(os.read(self.fd, 4096))
                except BlockingIOError:
                    pass
        return frames

    def close(self) -> None:
        os.close(self.fd)


@pytest.fixture
def raw(emulator: LimoEmulator) -> Iterator[RawClient]:
    client = RawClient(emulator.path)
    yield client
    client.close()


def angle_deg(a: float) -> float:
    return math.degrees(math.remainder(a, 2 * math.pi))
