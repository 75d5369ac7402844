"""A row per image: the image (sRGB, exposure from the reference's mean) beside its HDR-FLIP
map against the reference (black 0, white 0.2 or more), each labelled with its mean FLIP
and relMSE. For figures that show where an image errs, e.g. --selective-aa on and off.

  bench/.venv/bin/python bench/flip_montage.py --ref REF.exr -o OUT.png \
      "label one=a.exr" "label two=b.exr" ...
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import image_metrics as im  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ref", type=Path, required=True, help="reference image (EXR or HDR)")
    p.add_argument("-o", "--out", type=Path, required=True, help="PNG to write")
    p.add_argument("--title", default="")
    p.add_argument("images", nargs="+", help="LABEL=IMAGE, one row each")
    a = p.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = im.read_image(a.ref)
    exposure = 0.25 / max(float(np.mean(im.luminance(ref))), 1e-9)
    rows = []
    for item in a.images:
        label, sep, path = item.partition("=")
        if not sep:
            p.error(f"{item!r}: expected LABEL=IMAGE")
        image = im.read_image(path)
        if image.shape != ref.shape:
            p.error(f"{path}: {image.shape[1]} x {image.shape[0]}, the reference is "
                    f"{ref.shape[1]} x {ref.shape[0]}")
        rows.append((label, image, im.flip_hdr_map(image, ref)))
    fig, axes = plt.subplots(len(rows), 2, figsize=(8, 4 * len(rows)), squeeze=False)
    for (label, image, flip), (left, right) in zip(rows, axes):
        left.imshow(np.clip(im.to_srgb(image, exposure), 0, 1))
        left.set_title(f"{label}: relMSE {im.relmse(image, ref):.3g}", fontsize=9)
        right.imshow(flip, cmap="gray", vmin=0, vmax=0.2)
        right.set_title(f"HDR-FLIP, mean {flip.mean():.4f}", fontsize=9)
        for ax in (left, right):
            ax.set_axis_off()
    if a.title:
        fig.suptitle(a.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
