"""Scenes rendered by rpict and by RoD `ic` at equal rays, one thread each, interleaved
runs: the runner that bsdf_peer.py and mirror_peer.py share.

Both trace the same primary rays per pixel (spp, a square: rpict at sqrt(spp) times the
size, box-averaged). Figures, medians of the runs: seconds, mean luminance ratio, relMSE
of 4 x 4 boxes against rpict's picture (the peer, not a reference). Writes
bench/results/STEM.{csv,md,png} and STEM_time_error.png.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import bench_env
import image_metrics as im
from radiance_tests import box_mean, chart, peer_figures, radiance_bin, side_by_side

ROOT = Path(__file__).resolve().parent.parent


def arguments(description: str, work: str) -> argparse.Namespace:
    """The command line both scripts take: --runs --size --spp --opts --work --rod."""
    ap = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--opts", default="-ab 2 -aa .1 -ad 1024 -as 256 -ar 64")
    ap.add_argument("--work", type=Path, default=Path(work))
    ap.add_argument("--rod", type=Path, default=ROOT / "build/release/client/rod")
    return ap.parse_args()


@dataclass
class Case:
    name: str
    scene: str                      # the scene file's name in the work folder
    rod_opts: list[str] = field(default_factory=list)    # after the common options
    rpict_opts: list[str] = field(default_factory=list)


def run_cases(cases: list[Case], view: list[str], opts: str, *, size: int, spp: int, runs: int, work: Path,
              rod: Path, stem: str, label: str, title: str, files: dict[str, str]) -> list[dict]:
    """Writes `files` (name -> text) into a fresh `work`, makes an octree of each case's
    scene, renders every case `runs` times with both, and writes the results."""
    k = round(spp ** 0.5)
    if k * k != spp:
        raise ValueError("spp must be a square")
    bin_dir = radiance_bin()
    env = dict(os.environ, RAYPATH=f".:{bin_dir.parent / 'lib'}", PATH=f"{bin_dir}:{os.environ['PATH']}")
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    for name, text in files.items():
        (work / name).write_text(text)
    for scene in sorted({c.scene for c in cases}):
        with open(work / f"{Path(scene).stem}.oct", "wb") as f:
            subprocess.run([str(bin_dir / "oconv"), scene], cwd=work, env=env, stdout=f, check=True)
    common = opts.split()
    times: dict[tuple[str, str], list[float]] = {}
    for run in range(runs):
        for c in cases:
            t0 = time.perf_counter()
            with open(work / f"rp_{c.name}_big.hdr", "wb") as f:
                subprocess.run([str(bin_dir / "rpict"), *view, "-x", str(size * k), "-y", str(size * k), *common,
                                *c.rpict_opts, "-ps", "1", f"{Path(c.scene).stem}.oct"],
                               cwd=work, env=env, stdout=f, check=True)
            t1 = time.perf_counter()
            subprocess.run([str(rod), "render", "--method", "ic", *view, "-x", str(size), "-y", str(size), *common,
                            *c.rod_opts, "--spp", str(spp), "--threads", "1", "-o", f"rod_{c.name}.exr", c.scene],
                           cwd=work, env=env, check=True, capture_output=True)
            t2 = time.perf_counter()
            times.setdefault((c.name, "rpict"), []).append(t1 - t0)
            times.setdefault((c.name, "rod"), []).append(t2 - t1)
            print(f"run {run} {c.name}: rpict {t1 - t0:.2f} s, rod {t2 - t1:.2f} s", flush=True)
    machine = bench_env.machine()
    commit = bench_env.git_commit(ROOT)
    rows = []
    for c in cases:
        ref = box_mean(im.read_image(work / f"rp_{c.name}_big.hdr"), k)
        im.write_exr(work / f"rp_{c.name}.exr", ref)
        ours = im.read_image(work / f"rod_{c.name}.exr")
        rows.append({"test": c.name, "rpict_s": statistics.median(times[(c.name, "rpict")]),
                     "rod_s": statistics.median(times[(c.name, "rod")]), **peer_figures(ours, ref),
                     "rod_opts": " ".join(c.rod_opts), "rpict_opts": " ".join(c.rpict_opts),
                     "runs": runs, "commit": commit, "cpu": machine["cpu"]})
    out = ROOT / "bench/results"
    bench_env.write_csv(out / f"{stem}.csv", rows, ["test", "rpict_s", "rod_s", "lum_ratio", "relmse_box", "rod_opts",
                                                    "rpict_opts", "runs", "commit", "cpu"])
    lines = [f"{title}, {size} x {size}, `{opts}`, {spp} primary rays per pixel each, one thread, medians of "
             f"{runs} interleaved runs; RoD `{commit}`; {machine['cpu']} ({machine['nproc']} cores).", "",
             f"| {label} | rpict s | RoD s | RoD / rpict time | mean luminance, RoD / rpict | relMSE (4 × 4 boxes) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['test']} | {r['rpict_s']:.2f} | {r['rod_s']:.2f} | {r['rod_s'] / r['rpict_s']:.2f} | "
                     f"{r['lum_ratio']:.3f} | {r['relmse_box']:.4f} |")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    side_by_side(rows, work, out / f"{stem}.png", (6, 2.6))
    chart(rows, out / f"{stem}_time_error.png", f"{size}², {machine['cpu']}", title=title)
    return rows
