#!/usr/bin/env python3
"""The shared office's open book (two brighttext pages in Radiance's helvet.fnt), seen from
above, by RoD and by rpict: a picture side by side, and how well the letters agree.

  rod    rod render --allow-commands FILES VIEW -x W -y H --method ic -ab 1 --spp k*k
  rpict  oconv FILES > office.oct; rpict VIEW -x kW -y kH -ab 1 -ps 1 office.oct, then
         averaged over k x k pixels (k*k samples per pixel, as RoD's); --side k, default 2

Letters: a pixel is ink when its luminance is below half the page's median (the paper).
The agreement is the intersection over union of the two ink masks over the pages, and the
mean luminance ratio is taken over the pages too (pixels where either image is paper or
ink: luminance above a quarter of the median). Writes bench/results/text_page.png and
prints one line of figures (the picture is the last --side run's).

Usage (from the repository root; release build and bench/.venv first):
  bench/.venv/bin/python bench/text_page.py
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_env  # noqa: E402
import image_metrics as im  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OFFICE = ROOT.parent / "shared" / "scenes" / "office" / "obj" / "office"
FILES = ["model.b90", "desk", "misc", "window", "blinds", "lights", "lamp", "picture"]
VIEW = "-vp -22.3 31 1.6 -vd 0 -1 0 -vu 0 0 1 -vh 28 -vv 20".split()
W, H = 700, 500


def main() -> int:
    import argparse
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--side", type=int, default=2, help="k: RoD at k*k spp, rpict at k times the size (default 2)")
    k = ap.parse_args().side
    import pyradiance
    bin_dir = Path(pyradiance.__file__).parent / "bin"
    env = dict(os.environ, RAYPATH=".:../../lib", PATH=f"{bin_dir}:{os.environ['PATH']}")
    work = Path("/tmp/rod_text_page")
    work.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    subprocess.run([str(ROOT / "build/release/client/rod"), "render", "--allow-commands", *FILES, *VIEW,
                    "-x", str(W), "-y", str(H), "--method", "ic", "-ab", "1", "--spp", str(k * k), "--threads", "2",
                    "-o", str(work / "rod.exr")], cwd=OFFICE, env=env, check=True, capture_output=True)
    t_rod = time.perf_counter() - t0
    with open(work / "office.oct", "wb") as f:
        subprocess.run([str(bin_dir / "oconv"), *FILES], cwd=OFFICE, env=env, stdout=f, check=True)
    t0 = time.perf_counter()
    with open(work / "rpict.hdr", "wb") as f:
        subprocess.run([str(bin_dir / "rpict"), *VIEW, "-x", str(k * W), "-y", str(k * H), "-ab", "1", "-ps", "1",
                        str(work / "office.oct")], cwd=OFFICE, env=env, stdout=f, check=True)
    t_rpict = time.perf_counter() - t0
    rod = im.read_image(work / "rod.exr")
    big = im.read_image(work / "rpict.hdr")
    h, w = rod.shape[:2]
    rp = big[: k * h, : k * w].reshape(h, k, w, k, 3).mean(axis=(1, 3))
    lr, lp = im.luminance(rod), im.luminance(rp)
    paper = np.median(lp[lp > np.percentile(lp, 40)])
    page = (lp > 0.25 * paper) | (lr > 0.25 * paper)
    ink_r, ink_p = page & (lr < 0.5 * paper), page & (lp < 0.5 * paper)
    iou = (ink_r & ink_p).sum() / max(1, (ink_r | ink_p).sum())
    ratio = lr[page].mean() / lp[page].mean()
    exposure = 0.6 / paper
    panel = np.concatenate([rod, np.ones((h, 8, 3)) * paper, rp], axis=1)
    out = ROOT / "bench/results/text_page.png"
    im.write_png(out, panel, exposure)
    m = bench_env.machine()
    print(f"text page {w}x{h}: ink IoU {iou:.3f} (RoD {ink_r.sum()} px, rpict {ink_p.sum()} px), "
          f"page luminance RoD/rpict {ratio:.3f}; RoD {t_rod:.1f} s (2 threads, spp {k * k}), "
          f"rpict {t_rpict:.1f} s (1 thread, {k * w}x{k * h}); {m.get('cpu', '')}; wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
