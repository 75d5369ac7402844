#!/usr/bin/env python3
"""Irradiance images (-i) of the shared office (night) by RoD and by rpict, side by side in
false colour (illuminance, lux = 179 x W/m^2), with how far they differ.

  rod    rod render --allow-commands FILES -vf office.vf -x W -y H -i --method ic -ab 1
         --spp 4 --threads 1
  rpict  oconv FILES > office.oct (not timed); rpict -vf office.vf -x 2W -y 2H -i -ab 1
         -ps 1 office.oct, averaged over 2 x 2 pixels (4 samples per pixel, as RoD's)

Both with rpict's other defaults. Reported: mean illuminance ratio RoD / rpict, relMSE on
4 x 4 pixel boxes (each box's squared difference over its own squared value plus (1 % of
the mean)^2), the wall-clock times (one thread each), medians of --runs runs
interleaved. Writes bench/results/irradiance_office.png and prints a markdown row.

Usage (from the repository root; release build and bench/.venv first):
  bench/.venv/bin/python bench/irradiance_peer.py --runs 3
"""
from __future__ import annotations

import argparse
import os
import statistics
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
W, H = 200, 136
LUX_PER_WATT = 179.0  # Radiance's luminous efficacy of white light (lm/W)


def box(l: np.ndarray, k: int = 4) -> np.ndarray:
    h, w = (l.shape[0] // k) * k, (l.shape[1] // k) * k
    return l[:h, :w].reshape(h // k, k, w // k, k).mean(axis=(1, 3))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    import pyradiance
    bin_dir = Path(pyradiance.__file__).parent / "bin"
    env = dict(os.environ, RAYPATH=f".:../../lib:{bin_dir.parent / 'lib'}", PATH=f"{bin_dir}:{os.environ['PATH']}")
    work = Path("/tmp/rod_irradiance_peer")
    work.mkdir(exist_ok=True)
    with open(work / "office.oct", "wb") as f:
        subprocess.run([str(bin_dir / "oconv"), *FILES], cwd=OFFICE, env=env, stdout=f, check=True)
    view = ["-vf", "../../office.vf"]
    times: dict[str, list[float]] = {"rod": [], "rpict": []}
    for _ in range(args.runs):
        t0 = time.perf_counter()
        subprocess.run([str(ROOT / "build/release/client/rod"), "render", "--allow-commands", *FILES, *view,
                        "-x", str(W), "-y", str(H), "-i", "--method", "ic", "-ab", "1", "--spp", "4",
                        "--threads", "1", "-q", "-o", str(work / "rod.exr")], cwd=OFFICE, env=env, check=True)
        times["rod"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        with open(work / "rpict.hdr", "wb") as f:
            subprocess.run([str(bin_dir / "rpict"), *view, "-x", str(2 * W), "-y", str(2 * H), "-i", "-ab", "1",
                            "-ps", "1", str(work / "office.oct")], cwd=OFFICE, env=env, stdout=f, check=True)
        times["rpict"].append(time.perf_counter() - t0)
    rod = im.read_image(work / "rod.exr")
    big = im.read_image(work / "rpict.hdr")
    h, w = rod.shape[:2]
    rp = big[: 2 * h, : 2 * w].reshape(h, 2, w, 2, 3).mean(axis=(1, 3))
    lr, lp = im.luminance(rod) * LUX_PER_WATT, im.luminance(rp) * LUX_PER_WATT
    ratio = lr.mean() / lp.mean()
    a, b = box(lr), box(lp)
    # Relative to each box, with 1 % of the mean illuminance added to the denominator's
    # root: the window's dark night boxes (near 0 lx) would otherwise rule it.
    relmse = float(np.mean((a - b) ** 2 / (b * b + (0.01 * b.mean()) ** 2)))
    t_rod, t_rp = statistics.median(times["rod"]), statistics.median(times["rpict"])

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    norm = LogNorm(vmin=max(1.0, np.percentile(lp, 2)), vmax=np.percentile(lp, 99.5))
    for ax, img, title in ((axes[0], lr, f"RoD ic -i: mean {lr.mean():.0f} lx"),
                           (axes[1], lp, f"rpict -i: mean {lp.mean():.0f} lx")):
        shown = ax.imshow(np.maximum(img, 1e-3), norm=norm, cmap="turbo")
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.colorbar(shown, ax=axes[:2], fraction=0.025, label="illuminance (lx)")
    diff = axes[2].imshow(np.log2((a + 1) / (b + 1)), cmap="RdBu_r", vmin=-1, vmax=1)
    axes[2].set_title("log2 RoD / rpict (4 x 4 boxes)", fontsize=9)
    axes[2].axis("off")
    fig.colorbar(diff, ax=axes[2], fraction=0.046)
    m = bench_env.machine()
    fig.suptitle(f"shared office (night), -i -ab 1, {w} x {h}; RoD {bench_env.git_commit(ROOT)}; {m['cpu']}",
                 fontsize=9)
    out = ROOT / "bench/results/irradiance_office.png"
    fig.savefig(out, dpi=90, bbox_inches="tight")
    print(f"| office night, -i -ab 1, {w} x {h} | {t_rp:.2f} | {t_rod:.2f} | {t_rod / t_rp:.2f} | {ratio:.3f} | "
          f"{relmse:.4f} | {args.runs} runs, {m['cpu']}, RoD {bench_env.git_commit(ROOT)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
