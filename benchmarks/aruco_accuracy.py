"""Range and bearing errors of the ArUco detector on markers rendered at known poses.

Markers of ``--size`` m (DICT_4X4_50) are drawn by ``maconav.robots.marker_render``
into 640×480 frames (fx = fy = 570 px) at uniformly drawn ranges in [``--near``,
``--far``] m, bearings within ±0.4 rad and faces turned up to ±0.6 rad from the
camera; the detector's solvePnP range and bearing are compared with the truth.

    python benchmarks/aruco_accuracy.py [--n 300] [--size 0.15] [--near 1] [--far 3]

Prints one JSON object (median and 95th percentile errors, misses).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from maconav.robots.marker_render import CameraPose, Placement, render
from maconav.robots.markers import ArucoDetector, MarkedObject, MarkerTable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--size", type=float, default=0.15)
    parser.add_argument("--near", type=float, default=1.0)
    parser.add_argument("--far", type=float, default=3.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    table = MarkerTable(size_m=args.size, markers={5: MarkedObject(label="box")})
    detector = ArucoDetector(table)
    draw = np.random.default_rng(args.seed)
    ranges, bearings, misses = [], [], 0
    for _ in range(args.n):
        rng, bearing = draw.uniform(args.near, args.far), draw.uniform(-0.4, 0.4)
        centre = (rng * math.cos(bearing), rng * math.sin(bearing), 0.2)
        face = math.atan2(-centre[1], -centre[0]) + draw.uniform(-0.6, 0.6)
        frame = render(table, [Placement(5, centre, (math.cos(face), math.sin(face)))],
                       CameraPose(0.0, 0.0, 0.2, 0.0))
        found = detector(frame)
        if not found:
            misses += 1
            continue
        d = found[0]
        ranges.append(abs(math.hypot(d.forward, d.left) - rng) * 100)
        bearings.append(abs(math.degrees(math.atan2(d.left, d.forward) - bearing)))
    print(json.dumps({
        "markers": args.n, "size_m": args.size, "range_m": [args.near, args.far],
        "missed": misses,
        "range_error_cm": {"median": round(float(np.median(ranges)), 2),
                           "p95": round(float(np.percentile(ranges, 95)), 2)},
        "bearing_error_deg": {"median": round(float(np.median(bearings)), 3),
                              "p95": round(float(np.percentile(bearings, 95)), 3)},
    }))


if __name__ == "__main__":
    main()
