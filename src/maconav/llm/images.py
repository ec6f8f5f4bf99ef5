"""Frames to :class:`ImagePart`\\ s, and image parts to the data URIs the wire carries.

JPEG for camera frames (photographic, small), PNG for synthetic renders (flat
colours and sharp edges that JPEG smears). Encoding is deterministic for a given
Pillow version, so the same frame gives the same bytes and the same cassette key.

>>> import numpy as np
>>> part = encode_png(np.zeros((2, 2, 3), dtype=np.uint8))
>>> part.media_type, data_uri(part)[:22]
('image/png', 'data:image/png;base64,')
"""

from __future__ import annotations

import base64
import io
from typing import Any

import numpy as np
from PIL import Image

from maconav.llm.types import ImagePart


def encoded_image(data: bytes) -> ImagePart:
    """An already encoded PNG or JPEG (e.g. a ``View.rgb_png``), typed by its magic bytes.

    >>> encoded_image(b"\\xff\\xd8\\xff\\xe0rest").media_type
    'image/jpeg'
    """
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return ImagePart(data=data, media_type="image/png")
    if data.startswith(b"\xff\xd8\xff"):
        return ImagePart(data=data, media_type="image/jpeg")
    raise ValueError("not a PNG or JPEG image (unknown magic bytes)")


def data_uri(part: ImagePart) -> str:
    """``data:<media type>;base64,<bytes>``, as OpenAI's ``image_url`` takes it.

    >>> data_uri(ImagePart(data=b"abc", media_type="image/png"))
    'data:image/png;base64,YWJj'
    """
    return f"data:{part.media_type};base64,{base64.b64encode(part.data).decode('ascii')}"


def encode_jpeg(frame: Any, quality: int = 90) -> ImagePart:
    """An H×W×3 ``uint8`` RGB frame as a JPEG part."""
    buffer = io.BytesIO()
    _image(frame).save(buffer, format="JPEG", quality=quality)
    return ImagePart(data=buffer.getvalue(), media_type="image/jpeg")


def encode_png(frame: Any) -> ImagePart:
    """An H×W×3 ``uint8`` RGB frame as a (lossless) PNG part."""
    buffer = io.BytesIO()
    _image(frame).save(buffer, format="PNG")
    return ImagePart(data=buffer.getvalue(), media_type="image/png")


def _image(frame: Any) -> Image.Image:
    array = np.asarray(frame)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"expected an H×W×3 uint8 RGB frame, got shape {array.shape} "
                         f"and dtype {array.dtype}")
    return Image.fromarray(array)


__all__ = ["data_uri", "encode_jpeg", "encode_png"]
