#!/usr/bin/env python3
"""Writes the colonnade walk-through: colonnade.vpath (90 frames) and colonnade.vf (= frame 1).

One view per line, 90 lines (frames 1..90), each a complete perspective view in the form
Radiance's -vf files and `rpict -S` read (a line must start with a program name such as
`rview` for Radiance's isview() to take it; RoD reads bare options too):
    rview -vtv -vp X Y Z -vd DX DY DZ -vu 0 0 1 -vh 60 -vv 60
Square views, so an N x N picture is exactly N x N. The camera walks slowly east down the
aisle between the two rows of columns (y = 1 and y = 4.5), at eye height (1.6 m), from
x = 0.8 to x = 9.3, its speed eased in and out (smoothstep), swaying +-0.1 m across the
aisle, looking a little down and glancing left (the urn, the plaque, the statue between the
inner columns) and then right (the sunlit floor and the sky between the south columns).
It keeps >= 0.5 m (in plan) from the plinths, the column bases and the pedestals, and
stays below the banner (x = 13.7, bottom edge 2.1 m), which it never reaches.

Usage: python3 scenes/colonnade/make_vpath.py   (no dependencies; deterministic; rewrites
both files)
"""
from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
FRAMES = 90
EYE_M = 1.6
FOV_DEG = 60
PITCH_DEG = -4.5  # a fixed downward tilt: more sunlit floor and shadows in frame
X0, X1 = 0.8, 9.3  # walk from the west end (x = 0.8) 8.5 m east
Y_AISLE = 2.75  # the middle of the aisle between the rows


def smoothstep(t: float) -> float:
    return t * t * (3.0 - 2.0 * t)


def view_line(p, d) -> str:
    n = math.sqrt(sum(c * c for c in d))
    p = [c if abs(c) >= 5e-5 else 0.0 for c in p]  # no "-0.0000"
    d = [c / n if abs(c / n) >= 5e-6 else 0.0 for c in d]
    return (f"rview -vtv -vp {p[0]:.4f} {p[1]:.4f} {p[2]:.4f} "
            f"-vd {d[0]:.5f} {d[1]:.5f} {d[2]:.5f} -vu 0 0 1 -vh {FOV_DEG} -vv {FOV_DEG}")


# Obstacles in plan (x0, y0, x1, y1): the 16 column plinths (0.9 m square; the bases'
# cones, r 0.42, lie inside them), the urn's and the statue's pedestals.
COLUMN_X = [1.25 + 2.5 * k for k in range(8)]
BOXES = ([(x - 0.45, y - 0.45, x + 0.45, y + 0.45) for x in COLUMN_X for y in (1.0, 4.5)]
         + [(7.15, 3.55, 7.85, 4.25), (10.5, 6.4, 11.5, 7.4)])


def walk() -> list[str]:
    lines = []
    for i in range(FRAMES):
        t = i / (FRAMES - 1)
        x = X0 + (X1 - X0) * smoothstep(t)
        y = Y_AISLE + 0.1 * math.sin(2.0 * math.pi * t)
        for x0, y0, x1, y1 in BOXES:
            assert math.hypot(max(x0 - x, 0, x - x1), max(y0 - y, 0, y - y1)) >= 0.5, (i, x, y)
        # yaw 0 = east (+x), + = to the left (north, +y): from 3 deg left, up to 13 deg
        # left a quarter of the way, to 7 deg right three quarters of the way, back to 3
        yaw = math.radians(3.0 + 10.0 * math.sin(2.0 * math.pi * t))
        pitch = math.radians(PITCH_DEG)
        lines.append(view_line((x, y, EYE_M), (math.cos(yaw) * math.cos(pitch),
                                               math.sin(yaw) * math.cos(pitch),
                                               math.sin(pitch))))
    return lines


def write(path: Path, lines: list[str]) -> None:
    """Exactly one line per frame, no comment lines (frame n is line n)."""
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path} ({len(lines)} view{'s' if len(lines) > 1 else ''})")


if __name__ == "__main__":
    views = walk()
    write(HERE / "colonnade.vpath", views)
    write(HERE / "colonnade.vf", views[:1])
