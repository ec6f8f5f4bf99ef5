"""Synthetic camera frames with ArUco markers at known poses (tests, the emulator).

:func:`render` draws upright square markers (each with its white quiet zone) into a
640×480 pinhole image by projecting their corners and warping the marker bitmap,
far markers first so near ones occlude them; floor and walls are flat grey.
:func:`room_markers` puts markers on a :class:`~maconav.robots.limo.emulator.World`:
one id per wall face of the room and one per object (on its four faces), at camera
height, and returns the placements with their :class:`~maconav.robots.markers.MarkerTable`.
:class:`EmulatorCamera` is a :class:`~maconav.robots.camera.FrameSource` that renders
what the emulated Limo's camera sees from the emulator's true pose (the simulated
world, like the emulator's wheels; the adapter never reads it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from maconav.robots.markers import Intrinsics, MarkedObject, MarkerTable

if TYPE_CHECKING:
    from maconav.robots.limo.emulator import LimoEmulator
    from maconav.robots.views import World

#: the quiet zone around the black square, in marker bits (4×4 markers are 6 bits wide)
QUIET_BITS = 1


@dataclass(frozen=True)
class Placement:
    """A printed marker: its id, the centre of its black square (world frame, z up,
    metres) and the horizontal unit normal of its face."""

    marker_id: int
    centre: tuple[float, float, float]
    normal: tuple[float, float]


@dataclass(frozen=True)
class CameraPose:
    """A level camera at (x, y) and height z, looking along ``yaw`` (CCW from +x)."""

    x: float
    y: float
    z: float
    yaw: float


def _bitmap(table: MarkerTable, marker_id: int, bit_px: int = 20) -> tuple[np.ndarray, float]:
    """The marker with its quiet zone, and the ratio of the whole side to the square's."""
    import cv2

    bits = table.aruco_dictionary().markerSize + 2
    inner = cv2.aruco.generateImageMarker(table.aruco_dictionary(), marker_id, bits * bit_px)
    pad = QUIET_BITS * bit_px
    image = cv2.copyMakeBorder(inner, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return image, (bits + 2 * QUIET_BITS) / bits


def render(table: MarkerTable, placements: list[Placement], camera: CameraPose,
           intrinsics: Intrinsics | None = None) -> np.ndarray:
    """An H×W×3 ``uint8`` RGB frame of the markers seen from ``camera``."""
    import cv2

    k = intrinsics or table.camera
    frame = np.full((k.height, k.width), 150, np.uint8)
    frame[int(k.cy):] = 110  # the floor below the horizon
    c, s = math.cos(camera.yaw), math.sin(camera.yaw)
    origin = np.array([camera.x, camera.y, camera.z])
    forward, left, up = np.array([c, s, 0.0]), np.array([-s, c, 0.0]), np.array([0, 0, 1.0])
    visible = []
    for p in placements:
        centre, normal = np.array(p.centre), np.array([*p.normal, 0.0])
        if float(normal @ (origin - centre)) <= 0:
            continue  # we see its back
        visible.append((float(np.linalg.norm(centre - origin)), p))
    bitmaps: dict[int, tuple[np.ndarray, float]] = {}
    for _, p in sorted(visible, key=lambda item: -item[0]):
        if p.marker_id not in bitmaps:
            bitmaps[p.marker_id] = _bitmap(table, p.marker_id)
        image, ratio = bitmaps[p.marker_id]
        centre, normal = np.array(p.centre), np.array([*p.normal, 0.0])
        right = np.cross(-normal, up)  # the marker's right, seen from its front
        half = table.size_m * ratio / 2
        world = [centre - right * half + up * half, centre + right * half + up * half,
                 centre + right * half - up * half, centre - right * half - up * half]
        cam = [np.array([-(w - origin) @ left, -(w - origin) @ up, (w - origin) @ forward])
               for w in world]
        if min(q[2] for q in cam) < 0.05:
            continue  # behind or beside the camera
        pixels = np.array([[k.fx * q[0] / q[2] + k.cx, k.fy * q[1] / q[2] + k.cy] for q in cam],
                          np.float32)
        side = image.shape[0]
        source = np.array([[0, 0], [side, 0], [side, side], [0, side]], np.float32)
        warp = cv2.getPerspectiveTransform(source, pixels)
        size = (k.width, k.height)
        warped = cv2.warpPerspective(image, warp, size, flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full_like(image, 255), warp, size,
                                   flags=cv2.INTER_LINEAR)
        alpha = mask.astype(np.float32) / 255
        frame = (frame * (1 - alpha) + warped * alpha).astype(np.uint8)
    return np.ascontiguousarray(np.repeat(frame[:, :, None], 3, axis=2))


def room_markers(world: World, height_m: float = 0.2) -> tuple[MarkerTable, list[Placement]]:
    """Markers on every inner wall face (id 0, "wall") and on the four faces of every
    object (ids 1, 2, … in ``world.objects`` order, ``depth_m`` = half a cell)."""
    step = world.step
    # 0.3 δ: still readable at 0.1 m (pressed against an object) and beyond 3 m
    table = MarkerTable(size_m=round(0.3 * step, 4), markers={0: MarkedObject(label="wall")})
    placements: list[Placement] = []
    faces = ((1, 0), (0, 1), (-1, 0), (0, -1))
    for i in range(world.cols):
        for j in range(world.rows):
            if not world.is_wall(i, j):
                continue
            for di, dj in faces:
                ni, nj = i + di, j + dj
                if 0 < ni < world.cols - 1 and 0 < nj < world.rows - 1:
                    placements.append(Placement(0, ((i + di / 2) * step, (j + dj / 2) * step,
                                                    height_m), (float(di), float(dj))))
    for n, obj in enumerate(world.objects, start=1):
        table.markers[n] = MarkedObject(label=obj.label, color=obj.color, depth_m=step / 2)
        for di, dj in faces:
            placements.append(Placement(n, ((obj.i + di / 2) * step, (obj.j + dj / 2) * step,
                                            height_m), (float(di), float(dj))))
    return table, placements


class EmulatorCamera:
    """Frames of the emulated Limo's forward camera (``grab()`` renders the present view
    from the emulator's true pose; the camera sits ``height_m`` up, at the base centre)."""

    def __init__(self, emulator: LimoEmulator, table: MarkerTable,
                 placements: list[Placement], height_m: float = 0.2) -> None:
        self.emulator = emulator
        self.table = table
        self.placements = placements
        self.height = height_m

    def grab(self) -> np.ndarray:
        x, y, yaw = self.emulator.ground_truth()
        return render(self.table, self.placements, CameraPose(x, y, self.height, yaw))

    def close(self) -> None:
        pass


__all__ = ["CameraPose", "EmulatorCamera", "Placement", "render", "room_markers"]
