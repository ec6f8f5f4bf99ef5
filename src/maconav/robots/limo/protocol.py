"""The AgileX Limo base's serial protocol: typed frames, ``encode`` and an incremental decoder.

Every frame is 14 bytes, big-endian fields, 460800 baud 8N1::

    0x55 0x0E idHi idLo d0 d1 d2 d3 d4 d5 d6 d7 count checksum

``checksum`` is the sum of the eight data bytes & 0xFF; ``count`` is a rolling counter
the base increments per frame (we send 0 and ignore it except for statistics).

Host → base: :class:`EnableSerialControl` (0x421) and :class:`MotionCommand` (0x111).
Base → host, 50 Hz each: :class:`MotionState` (0x221), :class:`SystemState` (0x211),
:class:`WheelOdometry` (0x311), :class:`ImuAccel` / :class:`ImuGyro` / :class:`ImuEuler`
(0x321 / 0x322 / 0x323, signed int16 × 0.01 — m/s², °/s and ° respectively).
Fields keep the wire units (mm/s, mrad/s, 0.1 V, centi-degrees, …) as integers, so a
frame round-trips exactly; properties give SI values.

>>> frame = MotionCommand.from_si(linear_mps=0.2, angular_radps=-0.5)
>>> encode(frame).hex(" ")
'55 0e 01 11 00 c8 fe 0c 00 00 00 00 00 d2'
>>> FrameDecoder().feed(b"\\x00junk" + encode(frame)) == [frame]
True
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field, fields
from enum import IntEnum, IntFlag
from typing import ClassVar, TypeVar

HEADER = 0x55
LENGTH = 0x0E
FRAME_SIZE = 14
BAUDRATE = 460800

INT16 = (-(2**15), 2**15 - 1)
INT32 = (-(2**31), 2**31 - 1)


class FrameId(IntEnum):
    MOTION_COMMAND = 0x111
    SYSTEM_STATE = 0x211
    MOTION_STATE = 0x221
    WHEEL_ODOMETRY = 0x311
    IMU_ACCEL = 0x321
    IMU_GYRO = 0x322
    IMU_EULER = 0x323
    ENABLE_SERIAL_CONTROL = 0x421


#: The feedback frames a healthy base streams (all at 50 Hz).
FEEDBACK_IDS = (FrameId.SYSTEM_STATE, FrameId.MOTION_STATE, FrameId.WHEEL_ODOMETRY,
                FrameId.IMU_ACCEL, FrameId.IMU_GYRO, FrameId.IMU_EULER)


class MotionMode(IntEnum):
    """The base's kinematic mode, set by the mechanical mode switch on the Limo."""

    DIFFERENTIAL = 0  # four-wheel differential: turns in place
    ACKERMANN = 1  # car-like steering: cannot turn in place
    MECANUM = 2  # mecanum wheels: turns in place and strafes


class ControlMode(IntEnum):
    STANDBY = 0  # remote control / not commanded
    SERIAL = 1  # commanded over this link (after EnableSerialControl)


class ErrorBits(IntFlag):
    """Error bits of :class:`SystemState` (as the vendor's driver reads them)."""

    NONE = 0
    BATTERY_LOW_FAULT = 0x0001
    BATTERY_LOW_WARNING = 0x0002
    REMOTE_LOST = 0x0004
    MOTOR_1 = 0x0008
    MOTOR_2 = 0x0010
    MOTOR_3 = 0x0020
    MOTOR_4 = 0x0040
    DRIVE_STATUS = 0x0100


#: Bits after which the base must not be driven.
FATAL_ERRORS = (ErrorBits.BATTERY_LOW_FAULT | ErrorBits.MOTOR_1 | ErrorBits.MOTOR_2
                | ErrorBits.MOTOR_3 | ErrorBits.MOTOR_4 | ErrorBits.DRIVE_STATUS)


def describe_errors(bits: int) -> str:
    """``"motor 1, drive status"`` for the set bits (unknown bits in hex)."""
    names = [flag.name.lower().replace("_", " ") for flag in ErrorBits
             if flag and flag.name and bits & flag]
    unknown = bits & ~sum(int(f) for f in ErrorBits)
    if unknown:
        names.append(f"unknown 0x{unknown:04x}")
    return ", ".join(names) or "none"


def _clamp(value: float, bounds: tuple[int, int]) -> int:
    return int(max(bounds[0], min(bounds[1], round(value))))


@dataclass(frozen=True)
class Frame:
    """A decoded frame. ``count`` is the frame's rolling counter byte."""

    frame_id: ClassVar[int]
    _format: ClassVar[str]
    count: int = field(default=0, kw_only=True, compare=False)

    def payload(self) -> bytes:
        values = [getattr(self, name) for name in self._fields()]
        return struct.pack(self._format, *values).ljust(8, b"\x00")

    @classmethod
    def _fields(cls) -> list[str]:
        return [f.name for f in fields(cls) if f.name != "count"]

    @classmethod
    def from_payload(cls, data: bytes, count: int = 0) -> Frame:
        size = struct.calcsize(cls._format)
        values = struct.unpack(cls._format, data[:size])
        return cls(*values, count=count)


@dataclass(frozen=True)
class EnableSerialControl(Frame):
    """0x421: hand control of the base to this serial link (``enable=1``)."""

    frame_id: ClassVar[int] = FrameId.ENABLE_SERIAL_CONTROL
    _format: ClassVar[str] = ">B"
    enable: int = 1


@dataclass(frozen=True)
class _Motion(Frame):
    _format: ClassVar[str] = ">hhhh"
    linear_mmps: int = 0
    angular_mradps: int = 0
    lateral_mmps: int = 0
    steering_mrad: int = 0

    @classmethod
    def from_si(cls: type[_M], linear_mps: float = 0.0, angular_radps: float = 0.0,
                lateral_mps: float = 0.0, steering_rad: float = 0.0) -> _M:
        """Rounded to the wire resolution and clamped to int16."""
        return cls(_clamp(linear_mps * 1000, INT16), _clamp(angular_radps * 1000, INT16),
                   _clamp(lateral_mps * 1000, INT16), _clamp(steering_rad * 1000, INT16))

    @property
    def linear_mps(self) -> float:
        return self.linear_mmps / 1000

    @property
    def angular_radps(self) -> float:
        return self.angular_mradps / 1000

    @property
    def lateral_mps(self) -> float:
        return self.lateral_mmps / 1000

    @property
    def steering_rad(self) -> float:
        return self.steering_mrad / 1000

    @property
    def is_zero(self) -> bool:
        return self.linear_mmps == self.angular_mradps == self.lateral_mmps == 0


_M = TypeVar("_M", bound=_Motion)


@dataclass(frozen=True)
class MotionCommand(_Motion):
    """0x111: linear mm/s, angular mrad/s, lateral mm/s, steering angle 0.001 rad."""

    frame_id: ClassVar[int] = FrameId.MOTION_COMMAND


@dataclass(frozen=True)
class MotionState(_Motion):
    """0x221: the velocities the base is executing (same fields as the command)."""

    frame_id: ClassVar[int] = FrameId.MOTION_STATE


@dataclass(frozen=True)
class SystemState(Frame):
    """0x211: vehicle state, control mode, battery (0.1 V), error bits, motion mode."""

    frame_id: ClassVar[int] = FrameId.SYSTEM_STATE
    _format: ClassVar[str] = ">BBHHB"
    vehicle_state: int = 0
    control_mode: int = ControlMode.STANDBY
    battery_dv: int = 120
    error_bits: int = 0
    motion_mode: int = MotionMode.DIFFERENTIAL

    @property
    def battery_v(self) -> float:
        return self.battery_dv / 10

    @property
    def errors(self) -> ErrorBits:
        return ErrorBits(self.error_bits & sum(int(f) for f in ErrorBits))


@dataclass(frozen=True)
class WheelOdometry(Frame):
    """0x311: cumulative left and right wheel distance, int32 mm."""

    frame_id: ClassVar[int] = FrameId.WHEEL_ODOMETRY
    _format: ClassVar[str] = ">ii"
    left_mm: int = 0
    right_mm: int = 0

    @property
    def mean_m(self) -> float:
        return (self.left_mm + self.right_mm) / 2000


@dataclass(frozen=True)
class _Imu3(Frame):
    _format: ClassVar[str] = ">hhh"
    x: int = 0
    y: int = 0
    z: int = 0

    @property
    def values(self) -> tuple[float, float, float]:
        """The three axes ×0.01 in the frame's unit."""
        return (self.x / 100, self.y / 100, self.z / 100)


@dataclass(frozen=True)
class ImuAccel(_Imu3):
    """0x321: acceleration x, y, z, int16 × 0.01 m/s²."""

    frame_id: ClassVar[int] = FrameId.IMU_ACCEL


@dataclass(frozen=True)
class ImuGyro(_Imu3):
    """0x322: angular rate x, y, z, int16 × 0.01 °/s."""

    frame_id: ClassVar[int] = FrameId.IMU_GYRO


@dataclass(frozen=True)
class ImuEuler(Frame):
    """0x323: yaw, pitch, roll, int16 × 0.01 ° (yaw counter-clockwise, in [-180, 180])."""

    frame_id: ClassVar[int] = FrameId.IMU_EULER
    _format: ClassVar[str] = ">hhh"
    yaw_cdeg: int = 0
    pitch_cdeg: int = 0
    roll_cdeg: int = 0

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_cdeg / 100)

    @classmethod
    def from_degrees(cls, yaw: float, pitch: float = 0.0, roll: float = 0.0) -> ImuEuler:
        wrapped = (yaw + 180.0) % 360.0 - 180.0
        return cls(_clamp(wrapped * 100, INT16), _clamp(pitch * 100, INT16),
                   _clamp(roll * 100, INT16))


@dataclass(frozen=True)
class UnknownFrame(Frame):
    """A frame with a valid checksum but an id this module does not know."""

    frame_id: ClassVar[int] = -1
    _format: ClassVar[str] = ">8s"
    id: int = 0
    data: bytes = b"\x00" * 8

    def payload(self) -> bytes:
        return bytes(self.data).ljust(8, b"\x00")[:8]


FRAME_TYPES: dict[int, type[Frame]] = {cls.frame_id: cls for cls in (
    EnableSerialControl, MotionCommand, MotionState, SystemState, WheelOdometry,
    ImuAccel, ImuGyro, ImuEuler)}


def checksum(data: bytes) -> int:
    return sum(data) & 0xFF


def encode(frame: Frame, count: int | None = None) -> bytes:
    """The 14 bytes of ``frame`` (``count`` defaults to the frame's own)."""
    frame_id = frame.id if isinstance(frame, UnknownFrame) else frame.frame_id
    data = frame.payload()
    counter = (frame.count if count is None else count) & 0xFF
    return bytes([HEADER, LENGTH, (frame_id >> 8) & 0xFF, frame_id & 0xFF, *data, counter,
                  checksum(data)])


def decode_one(raw: bytes) -> Frame:
    """Decode exactly one frame; ValueError if it is malformed."""
    if len(raw) != FRAME_SIZE or raw[0] != HEADER or raw[1] != LENGTH:
        raise ValueError(f"not a Limo frame: {raw.hex(' ')}")
    data = raw[4:12]
    if checksum(data) != raw[13]:
        raise ValueError(f"bad checksum in {raw.hex(' ')}")
    frame_id = (raw[2] << 8) | raw[3]
    cls = FRAME_TYPES.get(frame_id)
    if cls is None:
        return UnknownFrame(frame_id, bytes(data), count=raw[12])
    return cls.from_payload(bytes(data), count=raw[12])


@dataclass
class DecoderStats:
    frames: int = 0
    checksum_errors: int = 0
    dropped_bytes: int = 0
    by_id: Counter[int] = field(default_factory=Counter)


class FrameDecoder:
    """Incremental decoder: feed any chunks, get whole frames back.

    It resynchronises after garbage: anything that is not a header followed by a
    length byte is dropped one byte at a time, and a frame whose checksum fails is
    abandoned one byte in (the real frame may start inside it). ``stats`` counts
    decoded frames (per id), checksum errors and dropped bytes. Never raises.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.stats = DecoderStats()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)

    def feed(self, chunk: bytes) -> list[Frame]:
        buf = self._buffer
        buf.extend(chunk)
        frames: list[Frame] = []
        start = 0
        while True:
            header = buf.find(HEADER, start)
            if header < 0:
                self.stats.dropped_bytes += len(buf) - start
                start = len(buf)
                break
            self.stats.dropped_bytes += header - start
            start = header
            if len(buf) - start < 2:
                break
            if buf[start + 1] != LENGTH:
                self.stats.dropped_bytes += 1
                start += 1
                continue
            if len(buf) - start < FRAME_SIZE:
                break
            raw = bytes(buf[start:start + FRAME_SIZE])
            if checksum(raw[4:12]) != raw[13]:
                self.stats.checksum_errors += 1
                self.stats.dropped_bytes += 1
                start += 1
                continue
            frame = decode_one(raw)
            frames.append(frame)
            self.stats.frames += 1
            self.stats.by_id[(raw[2] << 8) | raw[3]] += 1
            start += FRAME_SIZE
        del buf[:start]
        return frames
