#!/usr/bin/env python3
"""Sun on a ceiling by mirror light shelves (virtual light sources, -dr), RoD `ic` next to
rpict.

bsdf_peer.py's room (6 x 4 x 3 m, a 2 x 1.5 m opening in one wall, uniform sky, a
0.5-degree sun at 40 degrees) with the opening left open and a light shelf across it at
2 m: a mirror 1 m deep outside and 1 m inside, each with a grey underside. The shelves
send the sun that meets them up through the opening's top onto the ceiling, which lights
the room; seen from inside towards the window and the ceiling. Cases:

  shelf      `mirror` shelves (both renderers -dr 1, rpict's default)
  shelf_dr0  the same, RoD with -dr 0: no virtual sources, its ambient rays seeing the
             sun in the mirrors instead (what RoD did before it made them)
  alternate  `mirror` with an alternate material (a rough metal), Radiance's idiom for a
             shelf that looks like metal and relays the sun as a mirror

Both renderers trace the same primary rays per pixel (rpict_peer.py), OPTS default
"-ab 2 -aa .1 -ad 1024 -as 256 -ar 64". Writes bench/results/mirror_peer.{csv,md,png}
and mirror_peer_time_error.png.

Usage: bench/.venv/bin/python bench/mirror_peer.py --runs 3
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bsdf_peer import room_shell  # noqa: E402
from rpict_peer import Case, arguments, run_cases  # noqa: E402

#: From the room's far corner towards the window wall and the ceiling by it.
VIEW = ["-vp", "3.6", "4.6", "1.3", "-vd", "-1", "-0.4", "0.35", "-vu", "0", "0", "1", "-vh", "80", "-vv", "65"]


def shelves(material: str) -> str:
    """The shelf at z = 2 across the opening (2 < y < 4), x from -1 to 1, its top of
    `material` facing up, its underside grey plastic facing down."""
    return (f"void plastic under_mat\n0\n0\n5 .5 .5 .5 0 0\n"
            f"{material} polygon shelf_out\n0\n0\n12 -1 2 2 0 2 2 0 4 2 -1 4 2\n"
            f"{material} polygon shelf_in\n0\n0\n12 0 2 2 1 2 2 1 4 2 0 4 2\n"
            "under_mat polygon shelf_under\n0\n0\n12 -1 2 1.99 -1 4 1.99 1 4 1.99 1 2 1.99\n")


def main() -> int:
    args = arguments(__doc__, "/tmp/rod_mirror_peer")
    mirror = "void mirror shelf_mat\n0\n0\n3 .9 .9 .9\n"
    alternate = "void metal alu\n0\n0\n5 .8 .8 .8 .9 .05\nvoid mirror shelf_mat\n1 alu\n0\n3 .8 .8 .8\n"
    files = {"shelf.rad": room_shell() + mirror + shelves("shelf_mat"),
             "alternate.rad": room_shell() + alternate + shelves("shelf_mat")}
    cases = [Case("shelf", "shelf.rad"), Case("shelf_dr0", "shelf.rad", rod_opts=["-dr", "0"]),
             Case("alternate", "alternate.rad")]
    run_cases(cases, VIEW, args.opts, size=args.size, spp=args.spp, runs=args.runs, work=args.work, rod=args.rod,
              stem="mirror_peer", label="shelf", title="Mirror light shelves", files=files)
    return 0


if __name__ == "__main__":
    sys.exit(main())
