"""A camera detector that needs no model weights: fiducial markers on the objects.

Print ArUco markers (OpenCV's ``cv2.aruco`` dictionaries, AprilTag ones included),
stick them on the things the instructions name and on the walls, and describe them in
a marker table (``markers.toml``): which id is which category, colour and state, the
printed side length, and the camera's intrinsics. :class:`ArucoDetector` finds the
markers in an RGB frame, estimates each one's pose with ``cv2.solvePnP``
(``SOLVEPNP_IPPE_SQUARE``) and returns the same :class:`~maconav.types.Detection`
the simulator gives: category, colour, state, metres forward and left of the camera.
``depth_m`` moves a detection from the marker plane to the object's centre, behind
the marker along its normal. Unknown ids are ignored (and counted).

:class:`MarkedFloor` supplies the walkable floor a camera alone cannot see: lattice
points in the field of view, within range, and nearer than every marker on their
bearing are free. That holds in a *marked room*, where everything that blocks the
robot carries a marker (walls too); an unmarked obstacle is found by bumping into
it (``BLOCKED``), and the map marks it.

A table::

    dictionary = "DICT_4X4_50"
    size_m = 0.15                 # the black square's side, as printed

    [camera]                      # the DaBai colour stream, 640×480
    fx = 570.0
    fy = 570.0
    cx = 319.5
    cy = 239.5

    [markers.0]
    label = "wall"
    [markers.1]
    label = "chair"
    color = "red"
    depth_m = 0.125               # the marker is on a face 12.5 cm from the centre
"""

from __future__ import annotations

import math
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, ValidationError, field_validator

from maconav.types import Detection, Model

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class MarkerError(ValueError):
    """A marker table that cannot be used; the message names the problem."""


class Intrinsics(Model):
    """A pinhole camera: focal lengths and principal point in pixels, image size,
    OpenCV distortion coefficients (k1, k2, p1, p2[, k3])."""

    fx: float = Field(default=570.0, gt=0)
    fy: float = Field(default=570.0, gt=0)
    cx: float = 319.5
    cy: float = 239.5
    width: int = Field(default=640, gt=0)
    height: int = Field(default=480, gt=0)
    distortion: list[float] = Field(default_factory=lambda: [0.0] * 5)

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], float)

    def half_fov(self) -> float:
        """Half the horizontal field of view, radians (the narrower side)."""
        return min(math.atan2(self.cx + 0.5, self.fx),
                   math.atan2(self.width - self.cx - 0.5, self.fx))


class MarkedObject(Model):
    """What a marker id stands for."""

    label: str
    color: str | None = None
    state: str | None = None
    depth_m: float = Field(default=0.0, ge=0, description="marker plane → object centre")


class MarkerTable(Model):
    """The marker table of one room (``markers.toml``)."""

    dictionary: str = "DICT_4X4_50"
    size_m: float = Field(default=0.15, gt=0, description="the black square's side")
    camera: Intrinsics = Field(default_factory=Intrinsics)
    markers: dict[int, MarkedObject]

    @field_validator("dictionary")
    @classmethod
    def _known_dictionary(cls, value: str) -> str:
        import cv2

        if not value.startswith("DICT_") or not hasattr(cv2.aruco, value):
            raise ValueError(f"unknown ArUco dictionary {value!r} (e.g. DICT_4X4_50, "
                             "DICT_APRILTAG_36h11)")
        return value

    @classmethod
    def load(cls, path: str | Path) -> MarkerTable:
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise MarkerError(f"cannot read the marker table {path}: "
                              f"{exc.strerror or exc}") from None
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise MarkerError(f"the marker table {path} is not valid TOML: {exc}") from None
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "table"
            raise MarkerError(f"bad marker table {path}: {where}: {first['msg']}") from None

    def aruco_dictionary(self) -> Any:
        import cv2

        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))


class ArucoDetector:
    """Frame → :class:`Detection` per known marker (see the module docstring).

    Range and bearing come from ``solvePnP`` on the four corners (sub-pixel refined)
    with the table's intrinsics; ``unknown`` counts ids the table does not list.
    """

    def __init__(self, table: MarkerTable) -> None:
        import cv2

        self.table = table
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(table.aruco_dictionary(), params)
        self._matrix = table.camera.matrix()
        self._distortion = np.asarray(table.camera.distortion, float)
        half = table.size_m / 2
        # top-left, top-right, bottom-right, bottom-left: the order IPPE_SQUARE expects
        self._square = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0],
                                 [-half, -half, 0]], float)
        self.unknown: Counter[int] = Counter()

    def poses(self, frame: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(id, rotation matrix, translation) in the camera frame (x right, y down, z
        forward) of every marker found in the RGB ``frame``."""
        import cv2

        grey = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        out = []
        for quad, marker_id in zip(corners, [] if ids is None else ids.ravel(), strict=False):
            ok, rvec, tvec = cv2.solvePnP(self._square, quad.reshape(4, 2).astype(float),
                                          self._matrix, self._distortion,
                                          flags=cv2.SOLVEPNP_IPPE_SQUARE)
            # a degenerate quad (a marker cut by the image border) can give NaN or a
            # pose behind the camera: no detection is better than a wrong one
            if ok and np.all(np.isfinite(tvec)) and np.all(np.isfinite(rvec)) \
                    and float(tvec.ravel()[2]) > 0:
                out.append((int(marker_id), cv2.Rodrigues(rvec)[0], tvec.ravel()))
        return out

    def __call__(self, frame: np.ndarray) -> list[Detection]:
        detections = []
        for marker_id, rotation, translation in self.poses(frame):
            obj = self.table.markers.get(marker_id)
            if obj is None:
                self.unknown[marker_id] += 1
                continue
            # the marker's z axis points out of its face, towards the camera
            centre = translation - obj.depth_m * rotation[:, 2]
            detections.append(Detection(label=obj.label, color=obj.color, state=obj.state,
                                        forward=round(float(centre[2]), 4),
                                        left=round(float(-centre[0]), 4)))
        return detections


class MarkedFloor:
    """Walkable floor for one view in a marked room: the egocentric lattice points
    ``(k·δ, j·δ)`` inside the horizontal field of view (less ``margin_rad``), within
    ``max_range_m``, and nearer than every detection on their bearing (detections are
    ``step_m`` wide). A detection's own cell is never free."""

    def __init__(self, camera: Intrinsics, step_m: float, max_range_m: float = 1.6,
                 margin_rad: float = math.radians(3)) -> None:
        self.step = step_m
        self.max_range = max_range_m
        self.half_fov = camera.half_fov() - margin_rad

    def __call__(self, detections: list[Detection]) -> list[tuple[float, float]]:
        depth = int(self.max_range / self.step)
        blockers = [(math.hypot(d.forward, d.left), math.atan2(d.left, d.forward))
                    for d in detections]
        free = []
        for k in range(1, depth + 1):
            for j in range(-depth, depth + 1):
                forward, left = k * self.step, j * self.step
                rng, bearing = math.hypot(forward, left), math.atan2(left, forward)
                if rng > self.max_range or abs(bearing) > self.half_fov:
                    continue
                if all(self._clear(rng, bearing, r, b) for r, b in blockers):
                    free.append((forward, left))
        return free

    def _clear(self, rng: float, bearing: float, blocker_range: float,
               blocker_bearing: float) -> bool:
        """Is the point at (rng, bearing) not at or behind this blocker?"""
        half_width = math.atan2(0.75 * self.step, max(blocker_range, 1e-6))
        if abs(math.remainder(bearing - blocker_bearing, 2 * math.pi)) > half_width:
            return True
        return rng < blocker_range - 0.5 * self.step


__all__ = ["ArucoDetector", "Intrinsics", "MarkedFloor", "MarkedObject", "MarkerError",
           "MarkerTable"]
