#!/usr/bin/env python3
"""Daylight through BSDF data files (Klems XML), RoD `ic` next to rpict.

A room of 6 x 4 x 3 m with a window of 2 x 1.5 m in one wall, under a uniform sky
(a glow of radiance 1 seen through the window) and a sun (a `source` of 0.5 degrees),
seen from inside towards the floor's sun patch and the window. Three windows, each a
material over the same opening, the files written by this script:

  glazing  aBSDF, Klems Quarter, 0.7 straight through (clear glazing: its through
           component lets the view and the sun through), 0.02 / sr besides
  lobed    BSDF (thickness 0), Klems Full, a transmission lobe about the straight line
           that is neither reciprocal nor symmetric, and a front reflection lobe
  proxy    BSDF of thickness 0.05 over real slats (20 mm deep, 40 mm apart, tilted
           45 degrees down to the room): views and the sun meet the slats, the rays
           that scatter go through the lobed file's data

Both renderers trace the same primary rays per pixel (--spp, a square: rpict at
sqrt(spp) times the size, box-averaged) on one thread, with OPTS (default
"-ab 2 -aa .1 -ad 1024 -as 256 -ar 64"). rpict is the peer, not a reference.
Figures, medians of --runs interleaved runs: seconds, mean luminance ratio, relMSE of
4 x 4 boxes. Writes bench/results/bsdf_peer.{csv,md,png} and bsdf_peer_time_error.png.

Usage: bench/.venv/bin/python bench/bsdf_peer.py --runs 3
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rpict_peer import Case, arguments, run_cases  # noqa: E402

#: Inside the room, towards the floor's sun patch and the window.
VIEW = ["-vp", "3.6", "1", "1.6", "-vd", "-1", "0.75", "-0.45", "-vu", "0", "0", "1", "-vh", "75", "-vv", "60"]
FULL = ([0, 5, 15, 25, 35, 45, 55, 65, 75, 90], [1, 8, 16, 20, 24, 24, 24, 16, 12])
QUARTER = ([0, 9, 27, 45, 63, 90], [1, 8, 12, 12, 8])


def patches(basis):
    """Centres (unit vectors, z up) and projected solid angles of a Klems basis."""
    bounds, phis = basis
    centres, psa = [], []
    for k, n in enumerate(phis):
        c0, c1 = math.cos(math.radians(bounds[k])) ** 2, math.cos(math.radians(bounds[k + 1])) ** 2
        z = math.sqrt((c0 + c1) / 2)
        s = math.sqrt(1 - z * z)
        for j in range(n):
            a = 2 * math.pi * j / n
            centres.append((s * math.cos(a), s * math.sin(a), z))
            psa.append(math.pi * (c0 - c1) / n)
    return centres, psa


def window_xml(name: str, blocks: list[tuple[str, list[list[float]]]]) -> str:
    out = ['<?xml version="1.0"?>', '<WindowElement xmlns="http://windows.lbl.gov"><Optical><Layer>',
           "<DataDefinition><IncidentDataStructure>Columns</IncidentDataStructure>",
           f"<AngleBasis><AngleBasisName>{name}</AngleBasisName></AngleBasis></DataDefinition>",
           "<WavelengthData><Wavelength>Visible</Wavelength>"]
    for direction, m in blocks:
        out.append(f"<WavelengthDataBlock><WavelengthDataDirection>{direction}</WavelengthDataDirection>"
                   f"<ColumnAngleBasis>{name}</ColumnAngleBasis><RowAngleBasis>{name}</RowAngleBasis><ScatteringData>")
        out += [" ".join(f"{v:.6g}" for v in row) for row in m]
        out.append("</ScatteringData></WavelengthDataBlock>")
    out.append("</WavelengthData></Layer></Optical></WindowElement>")
    return "\n".join(out) + "\n"


def glazing() -> str:
    _, psa = patches(QUARTER)
    n = len(psa)
    return window_xml("LBNL/Klems Quarter", [("Transmission Back", [[0.02 + (0.7 / psa[i] if o == i else 0)
                                                                      for i in range(n)] for o in range(n)])])


def lobed() -> str:
    c, _ = patches(FULL)
    n = len(c)
    def lobe(o, i):
        d = sum(a * b for a, b in zip(c[o], c[i]))
        return max(0.0, d) ** 6
    t = [[0.02 + 0.6 * lobe(o, i) * (1.2 + c[o][1]) for i in range(n)] for o in range(n)]
    r = [[0.03 + 0.3 * lobe(o, i) * (1.5 + c[o][0]) for i in range(n)] for o in range(n)]
    return window_xml("LBNL/Klems Full", [("Transmission Back", t), ("Reflection Back", r)])


def room_shell() -> str:
    """The room (inward faces) with its opening x = 0, 2 < y < 4 (of 0..6), 1 < z < 2.5,
    and the sky and sun outside."""
    return """void plastic wall_mat
0
0
5 .6 .6 .6 0 0
void plastic floor_mat
0
0
5 .4 .35 .3 0 0
floor_mat polygon floor
0
0
12 0 0 0 0 6 0 4 6 0 4 0 0
wall_mat polygon ceiling
0
0
12 0 0 3 4 0 3 4 6 3 0 6 3
wall_mat polygon east
0
0
12 4 0 0 4 6 0 4 6 3 4 0 3
wall_mat polygon south
0
0
12 0 0 0 4 0 0 4 0 3 0 0 3
wall_mat polygon north
0
0
12 0 6 0 0 6 3 4 6 3 4 6 0
wall_mat polygon west_low
0
0
12 0 0 0 0 0 1 0 6 1 0 6 0
wall_mat polygon west_high
0
0
12 0 0 2.5 0 0 3 0 6 3 0 6 2.5
wall_mat polygon west_left
0
0
12 0 0 1 0 0 2.5 0 2 2.5 0 2 1
wall_mat polygon west_right
0
0
12 0 4 1 0 4 2.5 0 6 2.5 0 6 1
void glow sky_mat
0
0
4 1 1 1 0
sky_mat source sky
0
0
4 0 0 1 180
void light sun_mat
0
0
3 5e5 5e5 5e5
sun_mat source sun
0
0
4 -0.7 0.2 0.6 0.5
"""


def room(window: str) -> str:
    """The room and the window's material over its opening; the pane's front faces the
    room (+x)."""
    walls = room_shell()
    pane = "window polygon pane\n0\n0\n12 0.001 2 1 0.001 4 1 0.001 4 2.5 0.001 2 2.5\n"
    if window == "glazing":
        return walls + "void aBSDF window\n5 glazing.xml 0 0 1 .\n0\n0\n" + pane
    if window == "lobed":
        return walls + "void BSDF window\n6 0 lobed.xml 0 0 1 .\n0\n0\n" + pane
    slats = "void plastic slat_mat\n0\n0\n5 .7 .7 .7 0 0\n"
    for k in range(37):  # 20 mm deep, tilted 45 degrees, every 40 mm from z = 1.02
        z = 1.02 + 0.04 * k
        d = 0.02 / math.sqrt(2)
        slats += (f"slat_mat polygon slat{k}\n0\n0\n12 -0.005 2 {z:.4f} -0.005 4 {z:.4f} "
                  f"{-0.005 - d:.4f} 4 {z - d:.4f} {-0.005 - d:.4f} 2 {z - d:.4f}\n")
    # The proxy 0.05 in front of the slats (its front, +x, to the room), hiding them.
    return (walls + slats + "void BSDF window\n6 0.05 lobed.xml 0 0 1 .\n0\n0\n" +
            "window polygon pane\n0\n0\n12 0.03 2 1 0.03 4 1 0.03 4 2.5 0.03 2 2.5\n")


def main() -> int:
    args = arguments(__doc__, "/tmp/rod_bsdf_peer")
    cases = ["glazing", "lobed", "proxy"]
    files = {"glazing.xml": glazing(), "lobed.xml": lobed(), **{f"{c}.rad": room(c) for c in cases}}
    run_cases([Case(c, f"{c}.rad") for c in cases], VIEW, args.opts, size=args.size, spp=args.spp, runs=args.runs,
              work=args.work, rod=args.rod, stem="bsdf_peer", label="window", title="BSDF windows", files=files)
    return 0


if __name__ == "__main__":
    sys.exit(main())
