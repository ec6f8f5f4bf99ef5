"""The ArUco detector on markers rendered at known poses, the marker table, the marked
floor, and one emulator episode from pixels to DONE."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import numpy as np
import pytest

from maconav.config import RunConfig
from maconav.eval.replay import read_flight, rescore
from maconav.eval.runner import run_on_robot
from maconav.robots.camera import CameraViewSource
from maconav.robots.limo.emulator import LimoEmulator
from maconav.robots.limo.serial import LimoSerialRobot
from maconav.robots.marker_render import (
    CameraPose,
    EmulatorCamera,
    Placement,
    render,
    room_markers,
)
from maconav.robots.markers import (
    ArucoDetector,
    MarkedFloor,
    MarkedObject,
    MarkerError,
    MarkerTable,
)
from maconav.robots.views import SyntheticViewSource, demo_world
from maconav.types import Detection

from .conftest import FAST, FAST_BASE, make_robot

TABLE = MarkerTable(size_m=0.15, markers={7: MarkedObject(label="box", color="blue"),
                                          3: MarkedObject(label="chair", color="red",
                                                          depth_m=0.2)})


def placed(marker_id: int, rng: float, bearing: float, face: float = 0.0) -> Placement:
    """A marker ``rng`` m away at ``bearing`` from a camera at the origin facing +x, its
    face turned ``face`` rad away from looking straight back at the camera."""
    centre = (rng * math.cos(bearing), rng * math.sin(bearing), 0.2)
    towards = math.atan2(-centre[1], -centre[0]) + face
    return Placement(marker_id, centre, (math.cos(towards), math.sin(towards)))


def test_range_and_bearing_at_one_to_three_metres() -> None:
    detector = ArucoDetector(TABLE)
    draw = np.random.default_rng(0)
    range_errors, bearing_errors = [], []
    for _ in range(80):
        rng, bearing = draw.uniform(1.0, 3.0), draw.uniform(-0.4, 0.4)
        frame = render(TABLE, [placed(7, rng, bearing, draw.uniform(-0.6, 0.6))],
                       CameraPose(0.0, 0.0, 0.2, 0.0))
        found = detector(frame)
        assert len(found) == 1 and (found[0].label, found[0].color) == ("box", "blue")
        d = found[0]
        range_errors.append(abs(math.hypot(d.forward, d.left) - rng))
        bearing_errors.append(abs(math.degrees(math.atan2(d.left, d.forward) - bearing)))
    assert statistics.median(range_errors) <= 0.05
    assert statistics.median(bearing_errors) <= 2.0


def test_depth_moves_the_detection_to_the_object_centre() -> None:
    # the chair's marker faces the camera 1.5 m ahead; its centre is 0.2 m further
    found = ArucoDetector(TABLE)(render(TABLE, [placed(3, 1.5, 0.0)], CameraPose(0, 0, 0.2, 0)))
    assert [(d.label, d.color) for d in found] == [("chair", "red")]
    assert found[0].forward == pytest.approx(1.7, abs=0.05)
    assert found[0].left == pytest.approx(0.0, abs=0.02)


def test_unknown_ids_and_backs_are_not_detections() -> None:
    detector = ArucoDetector(TABLE)
    away = Placement(7, (1.5, 0.0, 0.2), (1.0, 0.0))  # facing away from the camera
    frame = render(TABLE, [placed(9, 1.5, 0.2), away], CameraPose(0, 0, 0.2, 0))
    assert detector(frame) == [] and detector.unknown == {9: 1}
    assert detector(np.zeros((480, 640, 3), np.uint8)) == []


def test_marker_table_from_toml(tmp_path) -> None:
    path = tmp_path / "markers.toml"
    path.write_text('size_m = 0.1\n[camera]\nfx = 600.0\nfy = 600.0\n'
                    '[markers.4]\nlabel = "door"\nstate = "open"\n')
    table = MarkerTable.load(path)
    assert table.markers[4].state == "open" and table.camera.fx == 600.0
    path.write_text('dictionary = "DICT_9X9_1"\n[markers.1]\nlabel = "box"\n')
    with pytest.raises(MarkerError, match="unknown ArUco dictionary"):
        MarkerTable.load(path)
    path.write_text('[markers.x]\nlabel = "box"\n')
    with pytest.raises(MarkerError, match="markers"):
        MarkerTable.load(path)
    with pytest.raises(MarkerError, match="cannot read"):
        MarkerTable.load(tmp_path / "missing.toml")


def test_marked_floor_stops_at_the_first_marker() -> None:
    floor = MarkedFloor(TABLE.camera, step_m=0.25, max_range_m=1.0)
    free = set(floor([Detection(label="box", forward=0.75, left=0.0)]))
    assert (0.25, 0.0) in free and (0.5, 0.0) in free
    assert (0.75, 0.0) not in free and (1.0, 0.0) not in free  # the box and behind it
    assert (0.75, 0.25) in free and (0.75, -0.25) in free  # beside the box
    assert (0.25, 0.5) not in free  # outside the ±26° field of view


def test_the_emulator_camera_sees_the_demo_room() -> None:
    world = demo_world()
    table, placements = room_markers(world)
    with LimoEmulator(world=world) as base:
        found = ArucoDetector(table)(EmulatorCamera(base, table, placements).grab())
    chair = [d for d in found if d.label == "chair"]
    # the start cell is (2, 2) facing +x, the chair at (5, 2): 0.75 m straight ahead
    assert len(chair) == 1 and chair[0].color == "red"
    assert chair[0].forward == pytest.approx(0.75, abs=0.03)
    assert chair[0].left == pytest.approx(0.0, abs=0.03)


@pytest.mark.slow
def test_an_emulator_episode_from_pixels_to_done(tmp_path) -> None:
    world = demo_world()
    table, placements = room_markers(world)
    with LimoEmulator(world=world, **FAST_BASE) as base:
        views = CameraViewSource(EmulatorCamera(base, table, placements),
                                 detector=ArucoDetector(table),
                                 free_space=MarkedFloor(table.camera, world.step), settle_s=0)
        # generous feedback limits: the test machine may be loaded
        with LimoSerialRobot(base.path, step_m=world.step, view_source=views,
                             driver_options=dict(FAST, blocked_timeout_s=3.0),
                             client_options={"max_age_s": 1.0, "watchdog_s": 1.0}) as robot:
            record = run_on_robot(RunConfig(), robot, "go to the red chair, then go to the "
                                  "blue box, then go to the green plant",
                                  flight=tmp_path / "flight.mcap")
    assert record.final_phase == "DONE", record.reason
    assert record.panoramas >= 3 and record.front_views > 0  # auto → on-demand
    assert record.view_turns == 4 * record.panoramas
    flight = read_flight(tmp_path / "flight.mcap")
    assert flight.images == 4 * record.panoramas + record.front_views  # every frame, PNG
    assert rescore(flight).consistent


def test_the_example_table_is_the_demo_room() -> None:
    example = Path(__file__).resolve().parents[2] / "examples" / "markers" / "demo_room.toml"
    assert MarkerTable.load(example) == room_markers(demo_world())[0]


def test_front_views_on_the_serial_adapter(emulator) -> None:
    with make_robot(emulator, view_source=SyntheticViewSource(demo_world())) as robot:
        robot.reset()
        front, four = robot.observe_front(), robot.observe()
        assert robot.panorama_turns == 0
    assert [v.direction.value for v in front.views] == ["front"]
    assert front.views[0] == four.views[0]
