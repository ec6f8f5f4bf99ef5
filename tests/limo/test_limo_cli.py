"""``maconav run --robot limo-serial`` against the emulator, and ``maconav limo-emulator``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from maconav.cli import main
from maconav.robots.limo import LimoEmulator, demo_world

from .conftest import needs_pyserial


def test_run_on_the_emulated_limo_reaches_the_three_targets(capsys, tmp_path) -> None:
    needs_pyserial()
    with LimoEmulator(world=demo_world()) as emulator:
        code = main(["run", "--robot", "limo-serial", "--port", emulator.path,
                     "--out", str(tmp_path)])
        last = emulator.last_command
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0, captured.err
    assert "outcome: DONE" in out and "ACTION → DONE" in out  # the Master's own Stop
    assert last is not None and (last.linear_mmps, last.angular_mradps) == (0, 0)  # stopped
    flight = tmp_path / "flight.mcap"
    assert f"flight record: {flight}" in out

    # the mcap reader with the ROS 2 decoder
    topics: dict[str, int] = {}
    with flight.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/cmd_vel":
                assert abs(msg.linear.x) <= 1.0 and abs(msg.angular.z) <= 3.0
    assert topics["/odom"] > 10 and topics["/cmd_vel"] > 50 and topics["/imu"] > 10
    assert topics["/map"] == 1 and topics["/rosout"] > 10

    # rosbags, an independent reader, opens the same file and decodes the messages
    with AnyReader([flight], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as bag:
        kinds = {c.topic: c.msgtype for c in bag.connections}
        assert kinds["/odom"] == "nav_msgs/msg/Odometry"
        assert kinds["/cmd_vel"] == "geometry_msgs/msg/Twist"
        odom = [bag.deserialize(raw, c.msgtype) for c, _, raw in bag.messages(
            connections=[c for c in bag.connections if c.topic == "/odom"])]
    last_pose = odom[-1].pose.pose.position
    assert (round(last_pose.x, 2), round(last_pose.y, 2)) != (0.0, 0.0)  # it drove

    # maconav replay renders it and re-scores it
    assert main(["replay", str(flight), "--json"]) == 0
    replay = capsys.readouterr().out
    score = json.loads(replay.strip().splitlines()[-1])
    assert score["final_phase"] == "DONE" and score["consistent"] is True
    assert score["moves"] > 0 and score["path_m"] > 0
    assert (tmp_path / "flight.png").stat().st_size > 1000
    assert "PLANNING → PERCEPTION" in replay


def test_replay_of_a_file_that_is_no_flight_record(tmp_path, capsys) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    assert main(["replay", str(junk)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a readable MCAP file" in err[0]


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
