"""Frames to image parts (JPEG and PNG through Pillow) and parts to data URIs."""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest
from PIL import Image

from maconav.llm.images import data_uri, encode_jpeg, encode_png
from maconav.llm.types import ImagePart


def frame() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, size=(12, 16, 3), dtype=np.uint8)


def decode(part: ImagePart) -> Image.Image:
    return Image.open(io.BytesIO(part.data))


def test_png_is_lossless_and_deterministic() -> None:
    part = encode_png(frame())
    assert part.media_type == "image/png"
    image = decode(part)
    assert image.format == "PNG" and image.mode == "RGB"
    np.testing.assert_array_equal(np.asarray(image), frame())
    assert encode_png(frame()).sha256 == part.sha256


def test_jpeg_has_the_frame_size() -> None:
    flat = np.full((8, 10, 3), 120, dtype=np.uint8)
    part = encode_jpeg(flat, quality=95)
    image = decode(part)
    assert part.media_type == "image/jpeg" and image.format == "JPEG"
    assert image.size == (10, 8)
    assert np.abs(np.asarray(image).astype(int) - 120).max() <= 2
    assert encode_jpeg(flat, quality=95).data == part.data


def test_data_uri_round_trips() -> None:
    part = encode_png(frame())
    prefix, payload = data_uri(part).split(",", 1)
    assert prefix == "data:image/png;base64"
    assert base64.b64decode(payload) == part.data


@pytest.mark.parametrize("bad", [
    np.zeros((4, 4), dtype=np.uint8),
    np.zeros((4, 4, 4), dtype=np.uint8),
    np.zeros((4, 4, 3), dtype=np.float32),
])
def test_only_rgb_uint8_frames(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="H×W×3 uint8"):
        encode_png(bad)
