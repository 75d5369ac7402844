#!/usr/bin/env python3
"""Participating media (-me -ma -mg -ms and `mist`), RoD `ic` next to rpict.

bsdf_peer.py's room (6 x 4 x 3 m, a 2 x 1.5 m opening in one wall, uniform sky, a
0.5-degree sun at 37 degrees), the opening left open, seen from the far corner towards
it. Cases:

  fog            the scene filled with a grey medium (-me .04 -ma .7, -av .5): what is far
                 fades into the medium's own -av glow; no light scatters from the sun
                 (Radiance scatters only the sources a mist names)
  shaft          a mist filling the room that names the sun (extinction .04, albedo .9,
                 -ms .1): the sunbeam through the opening, single scattering sampled along
                 every ray with a shadow ray to the sun
  shaft_forward  the same with Henyey-Greenstein eccentricity .6 (forward scattering)
  relayed        shaft's mist with mirror_peer.py's light shelves, naming also the sun
                 that they relay (`shelf_in>sun`, `shelf_out>sun`): rpict scatters the
                 beams the mirrors send up to the ceiling, RoD does not (it warns; the
                 case shows what is lost)

Both renderers trace the same primary rays per pixel (rpict_peer.py), OPTS default
"-ab 2 -aa .1 -ad 1024 -as 256 -ar 64". Writes bench/results/medium_peer.{csv,md,png}
and medium_peer_time_error.png.

Usage: bench/.venv/bin/python bench/medium_peer.py --runs 3
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bsdf_peer import room_shell  # noqa: E402
from mirror_peer import VIEW, shelves  # noqa: E402
from rpict_peer import Case, arguments, run_cases  # noqa: E402


def mist_box(material: str) -> str:
    """A box of `material` just inside the room (faces outward, as genbox makes them)."""
    x0, x1, y0, y1, z0, z1 = 0.01, 3.99, 0.01, 5.99, 0.01, 2.99
    faces = [
        (x0, y0, z0, x0, y1, z0, x1, y1, z0, x1, y0, z0),  # bottom, -z
        (x0, y0, z1, x1, y0, z1, x1, y1, z1, x0, y1, z1),  # top, +z
        (x0, y0, z0, x1, y0, z0, x1, y0, z1, x0, y0, z1),  # y0, -y
        (x0, y1, z0, x0, y1, z1, x1, y1, z1, x1, y1, z0),  # y1, +y
        (x0, y0, z0, x0, y0, z1, x0, y1, z1, x0, y1, z0),  # x0, -x
        (x1, y0, z0, x1, y1, z0, x1, y1, z1, x1, y0, z1),  # x1, +x
    ]
    return "".join(f"{material} polygon {material}_{k}\n0\n0\n12 " + " ".join(f"{v:g}" for v in f) + "\n"
                   for k, f in enumerate(faces))


def main() -> int:
    args = arguments(__doc__, "/tmp/rod_medium_peer")
    shaft = "void mist beam\n1 sun\n0\n6 .04 .04 .04 .9 .9 .9\n" + mist_box("beam")
    forward = "void mist beam\n1 sun\n0\n7 .04 .04 .04 .9 .9 .9 .6\n" + mist_box("beam")
    relayed = ("void mirror shelf_mat\n0\n0\n3 .9 .9 .9\n" + shelves("shelf_mat") +
               "void mist beam\n3 sun shelf_in>sun shelf_out>sun\n0\n6 .04 .04 .04 .9 .9 .9\n" + mist_box("beam"))
    files = {"fog.rad": room_shell(), "shaft.rad": room_shell() + shaft, "forward.rad": room_shell() + forward,
             "relayed.rad": room_shell() + relayed}
    fog = ["-me", ".04", ".04", ".04", "-ma", ".7", ".7", ".7", "-av", ".5", ".5", ".5"]
    sampled = ["-ms", ".1"]
    cases = [Case("fog", "fog.rad", rod_opts=fog, rpict_opts=fog),
             Case("shaft", "shaft.rad", rod_opts=sampled, rpict_opts=sampled),
             Case("shaft_forward", "forward.rad", rod_opts=sampled, rpict_opts=sampled),
             Case("relayed", "relayed.rad", rod_opts=sampled, rpict_opts=sampled)]
    run_cases(cases, VIEW, args.opts, size=args.size, spp=args.spp, runs=args.runs, work=args.work, rod=args.rod,
              stem="medium_peer", label="case", title="Participating media", files=files)
    return 0


if __name__ == "__main__":
    sys.exit(main())
