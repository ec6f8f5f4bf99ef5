"""Measure the Limo timing profile on the emulator (the figures in maconav.robots.timing).

The real serial adapter (default driver gains) drives the emulator through its pty:
``--moves`` MoveForwards and ``--turns`` turns (alternating left and right) in an
empty room, each timed from the call to its return (the driver's settle and
corrections included). A capture is one ``CameraViewSource.view()`` on a 640×480
frame stream pushed at 30 Hz (the DaBai's rate): fresh-frame wait, decode, PNG
encode. The settle time is the camera source's configured default (``settle_s``).

    python benchmarks/limo_timing.py [--moves 10] [--turns 10] [--captures 20]

Prints one JSON object: median and max per primitive, and the profile fields.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import numpy as np

from maconav.robots.camera import CallbackFrames, CameraViewSource, encode_frame
from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.limo.serial import LimoSerialRobot
from maconav.robots.views import World
from maconav.types import Action, Pose


def _timed(call: object) -> float:
    started = time.perf_counter()
    call()  # type: ignore[operator]
    return time.perf_counter() - started


def _stream(frames: CallbackFrames, stop: threading.Event, hz: float = 30.0) -> None:
    rng = np.random.default_rng(0)
    jpeg = encode_frame(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8), "jpeg")
    while not stop.wait(1 / hz):
        frames.push(jpeg)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=10)
    parser.add_argument("--turns", type=int, default=10)
    parser.add_argument("--captures", type=int, default=20)
    args = parser.parse_args()
    world = World(cols=61, rows=61, start=(30, 30, 0))  # 15 m square, nothing near
    moves: list[float] = []
    turns: list[float] = []
    with LimoEmulator(world=world) as base, LimoSerialRobot(base.path, step_m=0.25) as robot:
        robot.reset()
        for _ in range(args.moves):
            moves.append(_timed(lambda: robot.execute(Action.MOVE_FORWARD)))
        for k in range(args.turns):
            action = Action.TURN_LEFT if k % 2 == 0 else Action.TURN_RIGHT
            turns.append(_timed(lambda a=action: robot.execute(a)))  # type: ignore[misc]

    frames = CallbackFrames()
    source = CameraViewSource(frames)
    stop = threading.Event()
    feeder = threading.Thread(target=_stream, args=(frames, stop), daemon=True)
    feeder.start()

    class Still:
        def pose(self) -> Pose:
            return Pose(x=0, y=0, theta=0)

        def rotate_for_view(self, direction: int) -> None:
            raise AssertionError("a single view never turns")

    captures = [_timed(lambda: source.view(Still())) for _ in range(args.captures)]
    stop.set()
    feeder.join()

    def summary(values: list[float]) -> dict[str, float]:
        return {"median_s": round(statistics.median(values), 3),
                "max_s": round(max(values), 3), "n": len(values)}

    print(json.dumps({
        "move": summary(moves), "turn": summary(turns), "capture": summary(captures),
        "settle_s": source.settle_s,
        "profile": {"move_s": round(statistics.median(moves), 2),
                    "turn_s": round(statistics.median(turns), 2),
                    "capture_s": round(statistics.median(captures), 2),
                    "settle_s": source.settle_s},
    }))


if __name__ == "__main__":
    main()
