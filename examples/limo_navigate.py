"""Run one MA-CoNav episode on an AgileX Limo over its serial port (or the emulator's pty).

    # terminal 1: a fake Limo (prints its pty path, e.g. /dev/pts/3)
    python -m maconav.robots.limo.emulator
    # terminal 2: drive it
    python examples/limo_navigate.py --port /dev/pts/3

    # or both in one process
    python examples/limo_navigate.py --emulate

Views come from the synthetic view source over the demo room (a red chair, a blue box
and a green plant), registered at the robot's start cell: put the real robot at that
spot, or plug a camera ``ViewSource`` in (see docs/limo.md). The pose the agents see is
the robot's own odometry.
"""

from __future__ import annotations

import argparse
import contextlib
import sys

from maconav.config import RunConfig
from maconav.eval.ablation_rows import get_ablation
from maconav.robots.base import RobotError
from maconav.robots.limo import LimoEmulator, LimoSerialRobot, SyntheticViewSource, demo_world

INSTRUCTION = "go to the red chair, then go to the blue box, then go to the green plant"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", help="the base's serial device (Limo: /dev/ttyTHS1) or a pty")
    where.add_argument("--emulate", action="store_true", help="start an emulator in-process")
    parser.add_argument("--instruction", default=INSTRUCTION)
    parser.add_argument("--step", type=float, default=0.25, help="δ in metres (default 0.25)")
    parser.add_argument("--max-linear", type=float, default=0.3,
                        help="top speed in m/s (default 0.3: start slow on a real robot)")
    args = parser.parse_args(argv)

    world = demo_world()
    with contextlib.ExitStack() as stack:
        port = args.port
        if args.emulate:
            port = stack.enter_context(LimoEmulator(world=world)).path
            print(f"emulator on {port}")
        try:
            robot = stack.enter_context(LimoSerialRobot(
                port, step_m=args.step, view_source=SyntheticViewSource(world),
                driver_options={"max_linear": args.max_linear}))
            robot.reset()
            master = get_ablation("full").build(RunConfig(), step=args.step)
            record = master.run_episode(robot, args.instruction, on_event=lambda e: print(
                f"t={e.t:3d} {e.phase:>10} → {e.next_phase:<10} [{e.agent}] {e.summary}"))
        except RobotError as exc:  # the robot has been stopped; say why
            print(f"robot error: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("interrupted: the robot is stopped", file=sys.stderr)
            return 130
        pose = robot.pose()
    print(f"{record.final_phase}: {record.reason}; {len(record.steps)} actions; "
          f"final odometry pose ({pose.x:.2f} m, {pose.y:.2f} m, {pose.theta:.2f} rad)")
    return 0 if record.final_phase == "DONE" else 2


if __name__ == "__main__":
    raise SystemExit(main())
