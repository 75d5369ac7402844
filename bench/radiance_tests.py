#!/usr/bin/env python3
"""Radiance's own render tests (test/renders of LBNL-ETA/Radiance) by rpict and by RoD `ic`.

These are the scenes Radiance checks itself with, one material family each (antimatter,
spotlights, BRTDfunc, anisotropic types, prisms, ...); the shared `women` scene is one of
them. RoD renders each with the options rpict gets and is compared with rpict's picture:

  rpict  oconv FILES > X.oct (not timed), then rpict VIEW -x kN -y kN OPTS -ps 1 X.oct,
         averaged over k x k boxes down to N x N (a box filter, as pfilt -x /k -y /k)
  rod    rod render --method ic --allow-commands VIEW -x N -y N OPTS --spp k*k
         --threads 1 FILES

VIEW is the .rif's first `view` (mirror.rif's fisheye, prism1.rif's, ...: what the test
was made to show), or with --view FILE that view file for every test (inside.vf before
2026-12-25); the .rif's `render` options (render.opt's -st .02, mist's -bv-, wgmdf's -lr
-8 -ad 3000 ...) follow OPTS for both, as rad gives them.

Both trace the same primary rays per pixel (--spp, a square k*k, default 16: RoD's
default), so their times compare and neither picture is aliased where the other is not.
(rpict traces one ray per pixel: compared with it at N x N, a light seen in a car's
window over a pixel or two made inst 8 % brighter in RoD, and RoD's 16 rays looked slow.)
OPTS (default "-ab 1 -aa .15 -ad 512 -as 128 -ar 64") go to both, one thread each. The
files of a test are its .rif's `materials` and `scene` lines in order; quoted inline
commands there (mesh.rif, prism1.rif's vase) are left out, and so is any test that needs a
file this checkout lacks.

Figures per test, medians over --runs interleaved runs (the machine is noisy):
  seconds        wall clock of each process (RoD's includes parsing and the Embree build)
  lum_ratio      RoD's mean luminance over rpict's (0.265 R + 0.670 G + 0.065 B), the
                 median of each run's pair of pictures; lum_ratio_min/_max their range
                 (rpict's own pictures differ by a few per cent between runs, -u+)
  relmse_box     relMSE of RoD's luminance against rpict's on 4 x 4 pixel boxes (both
                 renderers' sampling noise tamed): how far the pictures differ, not which
                 one is right; rpict is the peer here, not a reference
  warnings       RoD's warning lines (what it approximates)

Stand-ins: a checkout without Git LFS has pointer files for test/renders/sunset.hdr; the
script then writes a smooth sky gradient there with pcomb (said in the table). The text
tests need Radiance's helvet.fnt on RAYPATH, which pyradiance does not ship: --fonts DIR
(a Radiance checkout's resources/fonts) adds it.

Usage (bench/.venv with pyradiance; the release preset built):
  git clone https://github.com/LBNL-ETA/Radiance /tmp/Radiance   # or any copy of it
  bench/.venv/bin/python bench/radiance_tests.py --renders /tmp/Radiance/test/renders \
      --fonts /tmp/Radiance/resources/fonts --runs 3
Writes bench/results/radiance_tests.csv, .md and .png (rpict and RoD side by side).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_env  # noqa: E402
import image_metrics as im  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TESTS = ["glass", "inst", "mirror", "mist", "patterns", "prism1", "tfunc", "trans", "trans2", "wgmdf"]


def radiance_bin() -> Path:
    import pyradiance  # noqa: F401 (the bench venv's)

    return Path(pyradiance.__file__).parent / "bin"


def rif_files(rif: Path) -> list[str]:
    files = []
    for line in rif.read_text().splitlines():
        m = re.match(r"\s*(materials|scene)\s*=\s*(.*)", line)
        if not m:
            continue
        for word in m.group(2).split():
            if '"' in word or word.startswith("!"):
                break  # a quoted inline command: left out
            files.append(word)
    return files


def rif_view(rif: Path) -> list[str]:
    """The view options of the .rif's first `view` line (its name word left out; lines
    ending in a backslash continued), as rad would give them to rpict."""
    text = re.sub(r"\\\n", " ", rif.read_text())
    for line in text.splitlines():
        m = re.match(r"\s*view\s*=\s*(.*)", line)
        if m:
            words = m.group(1).split()
            return words[1:] if words and not words[0].startswith("-") else words
    return ["-vf", "inside.vf"]


def rif_render(rif: Path) -> list[str]:
    """The options of the .rif's `render` lines in order (`@FILE` read from beside it), which
    rad gives every renderer after its own: -st, -bv-, wgmdf's -lr and -ad, ..."""
    words = []
    for line in rif.read_text().splitlines():
        m = re.match(r"\s*render\s*=\s*(.*)", line)
        if not m:
            continue
        for word in m.group(1).split():
            words += (rif.parent / word[1:]).read_text().split() if word.startswith("@") else [word]
    return words


def is_picture(path: Path) -> bool:
    try:
        return path.read_bytes()[:10] == b"#?RADIANCE"
    except OSError:
        return False


def box_mean(image: np.ndarray, k: int) -> np.ndarray:
    """Means over k x k boxes (a box filter, as pfilt -x /k -y /k), the last rows and
    columns that fill no box left out; any channels after the first two axes kept."""
    h, w = image.shape[0] // k, image.shape[1] // k
    return image[:h * k, :w * k].reshape(h, k, w, k, *image.shape[2:]).mean(axis=(1, 3))


def box_luminance(image: np.ndarray, k: int = 4) -> np.ndarray:
    return box_mean(im.luminance(image), k)


def peer_figures(ours: np.ndarray, ref: np.ndarray) -> dict:
    """RoD's picture against rpict's: the mean-luminance ratio and the relMSE of 4 x 4 boxes."""
    a, b = box_luminance(ours), box_luminance(ref)
    return {"lum_ratio": float(im.luminance(ours).mean() / im.luminance(ref).mean()),
            "relmse_box": float(np.mean((a - b) ** 2 / (b * b + im.RELMSE_EPSILON)))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--renders", type=Path, required=True, help="Radiance's test/renders folder")
    ap.add_argument("--fonts", type=Path, help="a folder with helvet.fnt (Radiance's resources/fonts)")
    ap.add_argument("--tests", default=",".join(TESTS))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--spp", type=int, default=16, help="primary rays per pixel of both, a square (rpict's by "
                    "rendering sqrt(spp) times larger)")
    ap.add_argument("--opts", default="-ab 1 -aa .15 -ad 512 -as 128 -ar 64")
    ap.add_argument("--view", help="a view file for every test (default: each .rif's first view)")
    ap.add_argument("--work", type=Path, default=Path("/tmp/rod_radiance_tests"))
    ap.add_argument("--rod", type=Path, default=ROOT / "build/release/client/rod")
    ap.add_argument("--chart-only", action="store_true", help="redraw the time-error chart from the CSV")
    args = ap.parse_args()
    if args.chart_only:
        rows = [r for r in bench_env.read_csv(ROOT / "bench/results/radiance_tests.csv") if not r.get("failed")]
        chart(rows, ROOT / "bench/results/radiance_tests_time_error.png", "from the CSV")
        return 0

    bin_dir = radiance_bin()
    work = args.work
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(args.renders, work)
    stand_ins = []
    if not is_picture(work / "sunset.hdr"):
        with open(work / "sunset.hdr", "wb") as f:
            subprocess.run([str(bin_dir / "pcomb"), "-x", "256", "-y", "128", "-e",
                            "ro=.9+.6*y/yres;go=.6+.5*y/yres;bo=.4+.8*y/yres"], stdout=f, check=True)
        stand_ins.append("sunset.hdr (a gradient: the checkout had no LFS picture)")
    if args.fonts and (args.fonts / "helvet.fnt").exists():
        shutil.copy(args.fonts / "helvet.fnt", work / "helvet.fnt")
    env = dict(os.environ, RAYPATH=f".:{bin_dir.parent / 'lib'}", PATH=f"{bin_dir}:{os.environ['PATH']}")
    opts = args.opts.split()
    k = round(args.spp ** 0.5)
    if k < 1 or k * k != args.spp:
        ap.error(f"--spp {args.spp}: must be a square (1, 4, 9, 16, ...)")
    size = ["-x", str(args.size), "-y", str(args.size)]
    rp_size = ["-x", str(args.size * k), "-y", str(args.size * k)]

    tests = []
    for name in args.tests.split(","):
        files = rif_files(work / f"{name}.rif")
        oct_path = work / f"{name}.oct"
        with open(oct_path, "wb") as f:
            oc = subprocess.run([str(bin_dir / "oconv"), *files], cwd=work, env=env, stdout=f,
                                stderr=subprocess.PIPE, text=True)
        if oc.returncode != 0:
            print(f"{name}: oconv failed, left out: {oc.stderr.strip().splitlines()[-1:]}")
            continue
        # The view, then the .rif's own `render` options after OPTS (rad's order).
        view = ["-vf", args.view] if args.view else rif_view(work / f"{name}.rif")
        tests.append((name, files, view + opts + rif_render(work / f"{name}.rif")))

    runs: dict[tuple[str, str], list[float]] = {}
    warnings: dict[str, list[str]] = {}
    failed: dict[str, str] = {}
    figures: dict[str, list[dict]] = {}
    for run in range(args.runs):  # round-robin: a change of load touches every test alike
        for name, files, view in tests:
            if name in failed:
                continue
            t0 = time.perf_counter()
            with open(work / f"rp_{name}_big.hdr", "wb") as f:
                rp = subprocess.run([str(bin_dir / "rpict"), *view, *rp_size, "-ps", "1",
                                     f"{name}.oct"], cwd=work, env=env, stdout=f, stderr=subprocess.PIPE, text=True)
            t1 = time.perf_counter()
            rod = subprocess.run([str(args.rod), "render", "--method", "ic", "--allow-commands", *view,
                                  *size, "--spp", str(args.spp), "--threads", "1", "-o", f"rod_{name}.exr",
                                  *files],
                                 cwd=work, env=env, capture_output=True, text=True)
            t2 = time.perf_counter()
            if rp.returncode != 0 or rod.returncode != 0:
                failed[name] = (rp.stderr.strip().splitlines() or [""])[-1] if rp.returncode else \
                               (rod.stderr.strip().splitlines() or [""])[-1]
                continue
            big = im.read_image(work / f"rp_{name}_big.hdr")
            im.write_exr(work / f"rp_{name}.exr", box_mean(big, k))
            runs.setdefault((name, "rpict"), []).append(t1 - t0)
            runs.setdefault((name, "rod"), []).append(t2 - t1)
            # Each run's pair of pictures: rpict's own spread between runs (-u+, a fresh
            # ambient cache each time) reaches several per cent, so one pair says little.
            figures.setdefault(name, []).append(
                peer_figures(im.read_image(work / f"rod_{name}.exr"), im.read_image(work / f"rp_{name}.exr")))
            warnings[name] = [l for l in rod.stderr.splitlines() if "warning" in l]
            print(f"run {run} {name}: rpict {t1 - t0:.2f} s, rod {t2 - t1:.2f} s", flush=True)

    machine = bench_env.machine()
    commit = bench_env.git_commit(ROOT)
    rows = []
    for name, _, view in tests:
        if name in failed:
            rows.append({"test": name, "failed": failed[name]})
            continue
        ratios = [f["lum_ratio"] for f in figures[name]]
        rows.append({
            "test": name,
            "rpict_s": statistics.median(runs[(name, "rpict")]),
            "rod_s": statistics.median(runs[(name, "rod")]),
            "lum_ratio": statistics.median(ratios),
            "lum_ratio_min": min(ratios),
            "lum_ratio_max": max(ratios),
            "relmse_box": statistics.median(f["relmse_box"] for f in figures[name]),
            "warnings": len(warnings.get(name, [])),
            "approximated": "; ".join(sorted({re.sub(r'^rod: warning: [^ ]+ ([a-zA-Z0-9]+) .*', r'\1', w)
                                              for w in warnings.get(name, [])
                                              if "rpict options not used" not in w})),
            "options": " ".join(view), "runs": len(runs[(name, "rod")]), "commit": commit, "cpu": machine["cpu"],
        })
    out = ROOT / "bench/results"
    bench_env.write_csv(out / "radiance_tests.csv", rows,
                        ["test", "rpict_s", "rod_s", "lum_ratio", "lum_ratio_min", "lum_ratio_max", "relmse_box",
                         "warnings", "approximated",
                         "options", "runs", "failed", "commit", "cpu"])

    ok = [r for r in rows if "failed" not in r]
    lines = [f"Radiance's test/renders, {args.size} x {args.size}, `{args.opts}`, {args.spp} primary rays per "
             f"pixel (rpict at {args.size * k} x {args.size * k}, box-averaged), one thread each, medians of "
             f"{args.runs} interleaved runs; RoD `{commit}`; {machine['cpu']} ({machine['nproc']} cores); "
             f"views: {'-vf ' + args.view if args.view else 'each .rif' + chr(39) + 's first'}, then the .rif's render "
             f"options.",
             ""]
    if stand_ins:
        lines += ["Stand-ins: " + "; ".join(stand_ins) + ".", ""]
    lines += ["| test | rpict s | RoD s | RoD / rpict time | mean luminance, RoD / rpict (runs' range) | "
              "relMSE (4 × 4 boxes) | RoD warns of |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['test']} | failed: {r['failed']} | | | | | |")
            continue
        lines.append(f"| {r['test']} | {r['rpict_s']:.2f} | {r['rod_s']:.2f} | {r['rod_s'] / r['rpict_s']:.2f} | "
                     f"{r['lum_ratio']:.3f} ({r['lum_ratio_min']:.3f}–{r['lum_ratio_max']:.3f}) | "
                     f"{r['relmse_box']:.4f} | {r['approximated'] or '—'} |")
    (out / "radiance_tests.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    side_by_side(ok, work, out / "radiance_tests.png", (5, 2.5))
    chart(ok, out / "radiance_tests_time_error.png", f"{args.size}², `{args.opts}`, {machine['cpu']}")
    return 0


def side_by_side(rows: list[dict], work: Path, path: Path, size: tuple[float, float]) -> None:
    """rpict's picture (work/rp_TEST.exr) and RoD's (work/rod_TEST.exr) of each row, at
    one exposure (from rpict's log mean), a row per test."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 2, figsize=(size[0], size[1] * len(rows)))
    for (left, right), r in zip(np.atleast_2d(axes), rows):
        ref = im.read_image(work / f"rp_{r['test']}.exr")
        exposure = 0.18 / max(float(np.exp(np.mean(np.log(im.luminance(ref) + 1e-4)))), 1e-6)
        left.imshow(im.to_srgb(ref, exposure))
        left.set_title(f"{r['test']}: rpict", fontsize=8)
        right.imshow(im.to_srgb(im.read_image(work / f"rod_{r['test']}.exr"), exposure))
        right.set_title(f"RoD ic: luminance ×{r['lum_ratio']:.3f}", fontsize=8)
        left.axis("off")
        right.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def chart(rows: list[dict], path: Path, subtitle: str, title: str = "Radiance's test/renders") -> None:
    """Time against difference: RoD's seconds over rpict's, and its mean-luminance ratio
    and box relMSE against rpict's picture, a point per test (luminance on a log axis only
    when the ratios span more than 1.5 times)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for r in rows:
        x = float(r["rod_s"]) / float(r["rpict_s"])
        lum = max(float(r["lum_ratio"]), 1e-3)
        a.scatter(x, lum, color="C0")
        a.annotate(r["test"], (x, lum), fontsize=7, xytext=(3, 3), textcoords="offset points")
        b.scatter(x, float(r["relmse_box"]), color="C1")
        b.annotate(r["test"], (x, float(r["relmse_box"])), fontsize=7, xytext=(3, 3), textcoords="offset points")
    a.axhline(1, color="grey", lw=0.5)
    ratios = [max(float(r["lum_ratio"]), 1e-3) for r in rows] or [1.0]
    if max(ratios) / min(ratios) > 1.5:
        a.set_yscale("log")
    a.set_xlabel("time, RoD ic / rpict (one thread each)")
    a.set_ylabel("mean luminance, RoD / rpict")
    b.set_xlabel("time, RoD ic / rpict")
    b.set_ylabel("relMSE against rpict, 4 × 4 boxes")
    b.set_yscale("log")
    fig.suptitle(f"{title}: RoD against rpict ({subtitle})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
