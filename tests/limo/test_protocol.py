"""The Limo serial protocol: exact frames, round trips, resynchronisation after garbage."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from maconav.robots.limo.protocol import (
    FRAME_SIZE,
    EnableSerialControl,
    ErrorBits,
    FrameDecoder,
    ImuAccel,
    ImuEuler,
    ImuGyro,
    MotionCommand,
    MotionMode,
    MotionState,
    SystemState,
    UnknownFrame,
    WheelOdometry,
    decode_one,
    describe_errors,
    encode,
)

i16 = st.integers(-(2**15), 2**15 - 1)
i32 = st.integers(-(2**31), 2**31 - 1)
u8 = st.integers(0, 255)

frames = st.one_of(
    st.builds(EnableSerialControl, u8),
    st.builds(MotionCommand, i16, i16, i16, i16),
    st.builds(MotionState, i16, i16, i16, i16),
    st.builds(SystemState, u8, u8, st.integers(0, 65535), st.integers(0, 65535), u8),
    st.builds(WheelOdometry, i32, i32),
    st.builds(ImuAccel, i16, i16, i16),
    st.builds(ImuGyro, i16, i16, i16),
    st.builds(ImuEuler, i16, i16, i16),
    st.builds(UnknownFrame, st.sampled_from([0x251, 0x252, 0x261, 0x999]),
              st.binary(min_size=8, max_size=8)),
)


def test_known_bytes() -> None:
    # the vendor driver's enable frame: 55 0E 04 21 01 00.. count checksum
    assert encode(EnableSerialControl()).hex(" ") == "55 0e 04 21 01 00 00 00 00 00 00 00 00 01"
    raw = encode(WheelOdometry(-1, 258))
    assert raw[4:12] == bytes.fromhex("ffffffff00000102")
    assert raw[13] == (0xFF * 4 + 1 + 2) & 0xFF
    assert decode_one(raw) == WheelOdometry(-1, 258)


def test_imu_values_are_signed() -> None:
    frame = decode_one(encode(ImuEuler.from_degrees(-90.0)))
    assert isinstance(frame, ImuEuler) and frame.yaw_cdeg == -9000
    assert ImuGyro(-150, 0, 0).values[0] == -1.5
    assert decode_one(encode(ImuEuler.from_degrees(270.0))).yaw_cdeg == -9000  # wrapped


def test_system_state_fields() -> None:
    state = SystemState(0, 1, 121, int(ErrorBits.MOTOR_2 | ErrorBits.BATTERY_LOW_WARNING),
                        MotionMode.ACKERMANN)
    back = decode_one(encode(state))
    assert back == state and back.battery_v == 12.1
    assert describe_errors(back.error_bits) == "battery low warning, motor 2"
    assert describe_errors(0x8000) == "unknown 0x8000"


def test_motion_command_si_clamps() -> None:
    cmd = MotionCommand.from_si(linear_mps=100.0, angular_radps=-0.0004)
    assert cmd.linear_mmps == 32767 and cmd.angular_mradps == 0 and cmd.is_zero is False


@settings(max_examples=300, deadline=None)
@given(frames, u8)
def test_round_trip(frame, count) -> None:
    raw = encode(frame, count=count)
    assert len(raw) == FRAME_SIZE
    back = decode_one(raw)
    assert back == frame and back.count == count
    assert FrameDecoder().feed(raw) == [frame]


@settings(max_examples=200, deadline=None)
@given(st.lists(frames, max_size=12), st.data())
def test_any_chunking(sequence, data) -> None:
    stream = b"".join(encode(f) for f in sequence)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    decoder = FrameDecoder()
    out = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        out += decoder.feed(stream[a:b])
    assert out == sequence
    assert decoder.stats.dropped_bytes == decoder.stats.checksum_errors == 0


headerless = st.binary(max_size=40).map(lambda b: b.replace(b"\x55", b"\x54"))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(headerless, frames), max_size=10), headerless)
def test_garbage_without_headers_is_skipped_exactly(pairs, tail) -> None:
    stream = b"".join(g + encode(f) for g, f in pairs) + tail
    decoder = FrameDecoder()
    assert decoder.feed(stream) == [f for _, f in pairs]
    assert decoder.stats.dropped_bytes == sum(len(g) for g, _ in pairs) + len(tail)


# garbage rich in header and length bytes, and truncated frames: the hard case
nasty = st.lists(st.one_of(
    st.sampled_from([b"\x55", b"\x0e", b"\x55\x0e", b"\x55\x55\x0e"]),
    st.binary(max_size=6),
    frames.map(lambda f: encode(f)[: FRAME_SIZE - 1]),  # a frame cut short
    frames.map(lambda f: bytes([*encode(f)[:13], encode(f)[13] ^ 0x5A])),  # corrupted
), max_size=6).map(b"".join)


@settings(max_examples=250, deadline=None)
@given(st.lists(st.tuples(nasty, frames), max_size=8), st.data())
def test_decoding_survives_arbitrary_garbage(pairs, data) -> None:
    stream = b"".join(g + encode(f) for g, f in pairs)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    decoder = FrameDecoder()
    out = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        out += decoder.feed(stream[a:b])  # never raises
    real = [f for _, f in pairs]
    # Every real frame comes back, in order, unless garbage forged a frame (a header, a
    # length byte and a matching 8-bit sum) that swallowed the start of one: a forged
    # frame spans 14 bytes, so it can hide at most one real frame. A forged frame may
    # equal a real one (a frame cut short just before the next header, whose 0x55 then
    # happens to be its sum), so it is counted as an output the matching leaves over.
    missing, matched, k = 0, 0, 0
    for f in real:  # greedy in-order matching; a miss does not consume the output
        hit = next((i for i in range(k, len(out)) if out[i] == f), None)
        if hit is None:
            missing += 1
        else:
            matched, k = matched + 1, hit + 1
    forged = len(out) - matched
    assert missing <= forged
    stats = decoder.stats
    assert stats.frames == len(out)
    assert stats.dropped_bytes + FRAME_SIZE * stats.frames + decoder.pending == len(stream)


def test_a_frame_cut_short_can_forge_a_copy_of_itself() -> None:
    """Found by the test above: a frame whose 8-bit sum is 0x55 (the header byte), cut
    one byte short and followed by a real frame, reads as a whole copy of itself that
    swallows the next frame's header. The next frame is lost; nothing else is."""
    state = MotionState(count=0, linear_mmps=-9545, angular_mradps=-1938,
                        lateral_mmps=-7901, steering_mrad=90)
    after = EnableSerialControl(count=0, enable=0)
    assert encode(state)[13] == 0x55
    decoder = FrameDecoder()
    out = decoder.feed(encode(state) + encode(state)[:13] + encode(after) + encode(after))
    assert out == [state, state, after]
    assert decoder.stats.frames == 3
