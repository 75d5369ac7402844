#!/usr/bin/env python3
"""Walk-through: seconds per frame of RoD `ic` with and without a persistent irradiance
cache, and of RoD `path`, along a view path (after Debattista et al. 2005, Figs. 7 and 8).

Default: scenes/corridor/corridor.rad along corridor.vpath (90 frames), 500 x 500, one
thread. Modes (--modes):
  ic-persistent  one cache for the whole walk: `rod render --method ic --view-path VPATH
                 --frames A:B -af CACHE -o frame_%04d.exr` (CACHE deleted first), one
                 process; the seconds of each frame come from the stats JSON's `frames`
  ic-fresh       a new cache for every frame: one `rod render --method ic --view-path VPATH
                 --frames i` per frame, no -af; seconds from its stats (process_seconds:
                 the whole process, start-up included)
  path           `rod render --method path --spp N --view-path VPATH --frames A:B`
  rpict-persistent, rpict-fresh  (not in the default list) Radiance's own: `rpict -S A -o
                 frame_%04d.hdr -af CACHE < views A..B` (one process; a frame's seconds are
                 the time between its file's completion and the previous one's), and one
                 rpict per frame; the same ambient options as ic
When `rod render --help` has no --view-path (or with --per-frame-processes), every RoD
mode falls back to one process per frame with the frame's view given as options (and
`--frame i`); ic-persistent then keeps its -af file across those processes, and the
seconds are the stats' seconds_render.

Each frame of each mode is a row of bench/results/ic_walkthrough.csv:
  scene, mode, frame, seconds, process_seconds, records_created, records_total, lookups,
  hit_rate, mean_luminance, size, spp, settings, commit, machine, load1, image
mean_luminance (0.265 R + 0.670 G + 0.065 B over the frame) shows flicker: a cache that
changes from frame to frame makes it jump where the path tracer's only wanders with noise.
Chart: bench/results/ic_walkthrough.png (seconds, records created and mean luminance per
frame, a line per mode); medians and totals: bench/results/ic_walkthrough.md.

Usage (from the repository root; release build; use `nice`; one render at a time):
  bench/.venv/bin/python bench/ic_walkthrough.py                       # 90 frames, 500 x 500
  ... --size 64 --frames 1:6                                           # a try-out
  ... --scene walk                      scenes/stability/walk.rad along walk.vpath
  ... --ic-options "-ab 2 -aa .15 -ad 1024 -as 256 -ar 64" --path-spp 64
  ... --modes ic-persistent,ic-fresh,path,rpict-persistent --chart-only
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))
import image_metrics as im  # noqa: E402
import bench_env  # noqa: E402
from ic_peers import radiance_env, machine_name, rod_has_ic, run_timed, read_stats  # noqa: E402

ROOT = BENCH.parent
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"
RESULTS = BENCH / "results"

WALKS = {
    "corridor": (ROOT / "scenes" / "corridor", ["corridor.rad"], "corridor.vpath"),
    "walk": (ROOT / "scenes" / "stability", ["walk.rad"], "walk.vpath"),
}
MODES = ["ic-persistent", "ic-fresh", "path", "rpict-persistent", "rpict-fresh"]
DEFAULT_MODES = "ic-persistent,ic-fresh,path"
# rpict's defaults for -aa -ad -as -ar, two bounces (the usual walk-through setting).
DEFAULT_IC_OPTIONS = "-ab 2 -aa .2 -ad 512 -as 128 -ar 64"
SEED = 1000

COLUMNS = ["scene", "mode", "frame", "seconds", "process_seconds", "records_created",
           "records_total", "lookups", "hit_rate", "mean_luminance", "size", "spp",
           "settings", "commit", "machine", "load1", "image"]


# --- the view path --------------------------------------------------------------------------

def read_views(path: Path) -> list[str]:
    """Views of a walk-through file, frame 1 first: its view lines, comments dropped."""
    views = []
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            views.append(line)
    return views


def view_options(line: str) -> list[str]:
    """The -v options of a view line (`rview -vtv -vp ...` or bare `-vp ...`)."""
    words = shlex.split(line)
    if words and not words[0].startswith("-"):
        words = words[1:]  # rview, rpict, VIEW=
    return words


def parse_frames(text: str, count: int) -> tuple[int, int]:
    """A:B (inclusive, from 1), A, A: or :B, as rod's --frames."""
    m = re.fullmatch(r"(\d*)(:?)(\d*)", text.strip())
    if not m or (not m.group(1) and not m.group(3)):
        raise SystemExit(f"--frames {text!r}: expected A:B, A, A: or :B (frames from 1)")
    first = int(m.group(1)) if m.group(1) else 1
    last = int(m.group(3)) if m.group(3) else (count if m.group(2) else first)
    if not 1 <= first <= last <= count:
        raise SystemExit(f"--frames {text!r}: need 1 <= A <= B <= {count}")
    return first, last


def rod_has_view_path(rod: Path) -> bool:
    proc = subprocess.run([str(rod), "render", "--help"], capture_output=True, text=True)
    return "--view-path" in proc.stdout + proc.stderr


# --- the modes ----------------------------------------------------------------------------

class Walk:
    def __init__(self, args, scene: str):
        self.args = args
        self.scene = scene
        self.workdir, self.files, vpath = WALKS[scene]
        self.vpath = self.workdir / vpath
        self.views = read_views(self.vpath)
        self.first, self.last = parse_frames(args.frames, len(self.views))
        self.out = args.work / f"walkthrough_{scene}_{args.size}px"
        self.out.mkdir(parents=True, exist_ok=True)
        self.view_path = rod_has_view_path(args.rod) and not args.per_frame_processes
        self.ic_options = shlex.split(args.ic_options)

    def rod_base(self, method: str, spp: int) -> list[str]:
        a = self.args
        opts = self.ic_options if method == "ic" else ["-lr", "-1"]
        return [str(a.rod), "render", *self.files, "-x", str(a.size), "-y", str(a.size),
                "--method", method, "--spp", str(spp), "--threads", "1", "--seed", str(SEED),
                *opts, "-q"]

    def frames(self):
        return range(self.first, self.last + 1)

    # One rod process over the frames (or, without --view-path, one per frame).
    def rod_sequence(self, mode: str, method: str, spp: int, cache: Path | None) -> list[dict]:
        pattern = self.out / f"{mode}_%04d.exr"
        if cache is not None and cache.exists():
            cache.unlink()
        af = ["-af", str(cache)] if cache is not None else []
        if self.view_path:
            stats = self.out / f"{mode}_stats.json"
            cmd = [*self.rod_base(method, spp), "--view-path", str(self.vpath), "--frames",
                   f"{self.first}:{self.last}", *af, "-o", str(pattern), "--stats", str(stats)]
            wall, _ = run_timed(cmd, self.workdir)
            frames = {f.get("frame"): f for f in read_stats(stats).get("frames", [])}
            rows = []
            for i in self.frames():
                f = frames.get(i, {})
                rows.append(self.row(mode, i, f.get("seconds", ""), "", f, spp,
                                     Path(str(pattern) % i)))
            rows[0]["process_seconds"] = f"{wall:.4f}"  # the whole process, on frame A's row
            return rows
        return [self.rod_single(mode, method, spp, i, af) for i in self.frames()]

    # One rod process for frame i.
    def rod_single(self, mode: str, method: str, spp: int, i: int, af: list[str]) -> dict:
        out = self.out / f"{mode}_{i:04d}.exr"
        stats = self.out / f"{mode}_{i:04d}.json"
        if self.view_path:
            view = ["--view-path", str(self.vpath), "--frames", str(i)]
        else:
            view = [*view_options(self.views[i - 1]), "--frame", str(i)]
        cmd = [*self.rod_base(method, spp), *view, *af, "-o", str(out), "--stats", str(stats)]
        wall, _ = run_timed(cmd, self.workdir)
        s = read_stats(stats)
        f = (s.get("frames") or [{}])[0]
        if "records_created" not in f and "ic" in s:  # per-frame keys missing: whole-run ones
            f = {**f, "records_created": s["ic"].get("records_made", ""),
                 "records_total": s["ic"].get("records", ""),
                 "lookups": s["ic"].get("lookups", ""), "hit_rate": s["ic"].get("hit_rate", "")}
        seconds = f.get("seconds", s.get("seconds_render", ""))
        return self.row(mode, i, seconds, f"{wall:.4f}", f, spp, out)

    def rpict_persistent(self, mode: str, env: dict, octree: Path) -> list[dict]:
        cache = self.out / f"{mode}.amb"
        if cache.exists():
            cache.unlink()
        pattern = self.out / f"{mode}_%04d.hdr"
        for i in self.frames():
            Path(str(pattern) % i).unlink(missing_ok=True)
        views = "\n".join(self.views[self.first - 1:self.last]) + "\n"
        cmd = ["rpict", "-S", str(self.first), "-o", str(pattern), "-x", str(self.args.size),
               "-y", str(self.args.size), *self.ic_options, "-ps", "1", "-pj", "0", "-af",
               str(cache), str(octree)]
        start = time.time()
        w0 = time.perf_counter()
        proc = subprocess.run(cmd, input=views.encode(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, cwd=str(self.workdir), env=env)
        wall = time.perf_counter() - w0
        if proc.returncode != 0:
            raise RuntimeError(f"rpict failed: {shlex.join(cmd)}\n{proc.stderr.decode()[-2000:]}")
        rows, previous = [], start
        for i in self.frames():
            path = Path(str(pattern) % i)
            done = path.stat().st_mtime
            rows.append(self.row(mode, i, done - previous, "", {}, None, path))
            previous = done
        rows[0]["process_seconds"] = f"{wall:.4f}"
        return rows

    def rpict_fresh(self, mode: str, env: dict, octree: Path) -> list[dict]:
        rows = []
        for i in self.frames():
            out = self.out / f"{mode}_{i:04d}.hdr"
            cmd = ["rpict", *view_options(self.views[i - 1]), "-x", str(self.args.size), "-y",
                   str(self.args.size), *self.ic_options, "-ps", "1", "-pj", "0", str(octree)]
            wall, _ = run_timed(cmd, self.workdir, env, stdout_path=out)
            rows.append(self.row(mode, i, wall, f"{wall:.4f}", {}, None, out))
        return rows

    def row(self, mode: str, frame: int, seconds, process_seconds, f: dict, spp, image: Path):
        mean = ""
        if image.exists():
            mean = f"{im.luminance(im.read_image(image)).mean():.6g}"
        settings = ("path -lr -1" if mode == "path" else " ".join(self.ic_options))
        row = {"scene": self.scene, "mode": mode, "frame": frame,
                "seconds": f"{seconds:.4f}" if isinstance(seconds, float) else seconds,
                "process_seconds": process_seconds,
                "records_created": f.get("records_created", ""),
                "records_total": f.get("records_total", ""), "lookups": f.get("lookups", ""),
                "hit_rate": f.get("hit_rate", ""), "mean_luminance": mean,
                "size": self.args.size, "spp": spp or "", "settings": settings,
                "load1": f"{os.getloadavg()[0]:.2f}", "image": os.path.relpath(image, ROOT)}
        return {k: str(v) for k, v in row.items()}  # as the CSV reads back


# --- CSV, chart, table ------------------------------------------------------------------------

def read_csv(path: Path) -> list[dict]:
    return bench_env.read_csv(path)


def write_csv(path: Path, rows: list[dict]) -> None:
    bench_env.write_csv(path, rows, COLUMNS)


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def draw_chart(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 10), dpi=110, sharex=True)
    for mode in MODES:
        rs = sorted((r for r in rows if r["mode"] == mode), key=lambda r: int(r["frame"]))
        if not rs:
            continue
        x = [int(r["frame"]) for r in rs]
        axes[0].plot(x, [_num(r["seconds"]) for r in rs], marker=".", label=mode)
        created = [_num(r["records_created"]) for r in rs]
        if any(v == v for v in created):
            axes[1].plot(x, created, marker=".", label=mode)
        axes[2].plot(x, [_num(r["mean_luminance"]) for r in rs], marker=".", label=mode)
    axes[0].set_ylabel("seconds per frame (1 thread)")
    axes[0].set_yscale("log")
    axes[1].set_ylabel("cache records created")
    axes[1].set_yscale("symlog", linthresh=10)
    axes[1].set_ylim(bottom=0)  # counts: no negative half of the symlog axis
    axes[2].set_ylabel("mean luminance (W sr⁻¹ m⁻²)")
    axes[2].set_xlabel("frame")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def summary_markdown(rows: list[dict]) -> str:
    lines = ["| scene | size | mode | settings | frames | total s | first frame s | "
             "median s/frame (after the first) | records at the end | process s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    keys = []
    for r in rows:
        k = (r["scene"], r["size"], r["mode"])
        if k not in keys:
            keys.append(k)
    for scene, size, mode in keys:
        rs = sorted((r for r in rows if (r["scene"], r["size"], r["mode"]) == (scene, size, mode)),
                    key=lambda r: int(r["frame"]))
        secs = [_num(r["seconds"]) for r in rs]
        rest = [s for s in secs[1:] if s == s]
        proc = [_num(r["process_seconds"]) for r in rs if r["process_seconds"]]
        totals = [_num(r["records_total"]) for r in rs if r["records_total"]]
        label = rs[0]["settings"] + (f", {rs[0]['spp']} spp" if rs[0]["spp"] else "")
        lines.append(
            f"| {scene} | {size} | {mode} | `{label}` | {len(rs)} | "
            f"{sum(s for s in secs if s == s):.1f} | {secs[0]:.2f} | "
            f"{statistics.median(rest) if rest else float('nan'):.2f} | "
            f"{f'{totals[-1]:.0f}' if totals else '–'} | "
            f"{sum(proc):.1f} |")
    commits = sorted({r["commit"] for r in rows})
    lines.append("")
    lines.append(f"Commit(s): {', '.join(commits)}. Machine: "
                 f"{'; '.join(sorted({r['machine'] for r in rows}))}.")
    return "\n".join(lines)


# --- main ---------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Seconds per frame along a walk-through: "
                                "ic with and without a persistent cache, path",
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--scene", default="corridor", choices=sorted(WALKS))
    p.add_argument("--size", type=int, default=500, help="pixels per side (default 500)")
    p.add_argument("--frames", default="1:", help="A:B from 1, inclusive (default all)")
    p.add_argument("--modes", default=DEFAULT_MODES,
                   help=f"comma-separated from {','.join(MODES)} (default {DEFAULT_MODES})")
    p.add_argument("--ic-options", default=DEFAULT_IC_OPTIONS,
                   help=f"ambient options of ic and rpict (default {DEFAULT_IC_OPTIONS!r})")
    p.add_argument("--ic-spp", type=int, default=1, help="ic primary rays per pixel (default 1)")
    p.add_argument("--path-spp", type=int, default=16, help="path spp (default 16)")
    p.add_argument("--per-frame-processes", action="store_true",
                   help="use the fallback even when rod has --view-path: one rod per frame")
    p.add_argument("--chart-only", action="store_true", help="redraw chart and table from the CSV")
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--work", type=Path, default=RESULTS / "work")
    p.add_argument("--csv", type=Path, default=RESULTS / "ic_walkthrough.csv")
    p.add_argument("--chart", type=Path, default=RESULTS / "ic_walkthrough.png")
    args = p.parse_args(argv)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad:
        p.error(f"--modes: unknown {', '.join(bad)} (known: {', '.join(MODES)})")
    args.rod, args.work = args.rod.resolve(), args.work.resolve()

    commit, machine = bench_env.git_commit(ROOT), machine_name()
    old = read_csv(args.csv)
    if args.chart_only:
        rows = old
    else:
        if not (args.rod.is_file() and os.access(args.rod, os.X_OK)):
            print(f"{args.rod} not found: build the release preset first")
            return 1
        walk = Walk(args, args.scene)
        if not rod_has_ic(args.rod):
            dropped = [m for m in modes if m.startswith("ic-")]
            if dropped:
                print(f"{', '.join(dropped)}: skipped: `rod render --help` lists no `ic`")
            modes = [m for m in modes if not m.startswith("ic-")]
        if not walk.view_path:
            why = "" if args.per_frame_processes else ": rod has no --view-path"
            print(f"one rod process per frame (views from {walk.vpath.name}{why})")
        env = octree = None
        if any(m.startswith("rpict") for m in modes):
            env = radiance_env()
            octree = walk.out / f"{args.scene}.oct"
            with open(octree, "wb") as f:
                subprocess.run(["oconv", *walk.files], stdout=f, env=env, check=True,
                               cwd=str(walk.workdir))
        print(f"{args.scene}: frames {walk.first}..{walk.last} of {len(walk.views)}, "
              f"{args.size} x {args.size}, modes {', '.join(modes)}; commit {commit}",
              flush=True)
        new_rows = []
        for mode in modes:
            t0 = time.perf_counter()
            try:
                if mode == "ic-persistent":
                    rs = walk.rod_sequence(mode, "ic", args.ic_spp, walk.out / f"{mode}.amb")
                elif mode == "ic-fresh":
                    rs = [walk.rod_single(mode, "ic", args.ic_spp, i, []) for i in walk.frames()]
                elif mode == "path":
                    rs = walk.rod_sequence(mode, "path", args.path_spp, None)
                elif mode == "rpict-persistent":
                    rs = walk.rpict_persistent(mode, env, octree)
                else:
                    rs = walk.rpict_fresh(mode, env, octree)
            except RuntimeError as e:
                print(f"{mode}: {e}\n  -> dropped", flush=True)
                continue
            for r in rs:
                r.update(commit=commit, machine=machine)
            new_rows.extend(rs)
            print(f"  {mode:17s} {len(rs)} frames in {time.perf_counter() - t0:.1f} s; "
                  f"s/frame: {' '.join(str(r['seconds'])[:6] for r in rs[:12])}"
                  f"{' ...' if len(rs) > 12 else ''}", flush=True)
        # The frames run now replace their rows; other frames of the same mode stay (a
        # mode may be run a few frames at a time: path at ic's error takes minutes a frame).
        ran = {(args.scene, str(args.size), r["mode"], str(r["frame"])) for r in new_rows}
        rows = [r for r in old if (r["scene"], str(r["size"]), r["mode"], str(r["frame"])) not in ran] + new_rows
        write_csv(args.csv, rows)
        print(f"wrote {args.csv} ({len(rows)} rows)")
    if not rows:
        print("no rows")
        return 0
    scene = args.scene if any(r["scene"] == args.scene for r in rows) else rows[0]["scene"]
    sizes = sorted({r["size"] for r in rows if r["scene"] == scene}, key=int)
    size = str(args.size) if str(args.size) in sizes else sizes[-1]
    shown = [r for r in rows if r["scene"] == scene and r["size"] == size]
    ic_settings = next((r["settings"] for r in shown if r["mode"].startswith(("ic", "rpict"))),
                       args.ic_options)
    draw_chart(shown, args.chart, f"{scene} walk-through, {size}×{size}, 1 thread: "
               f"ic/rpict `{ic_settings}`")
    print(f"wrote {args.chart}")
    text = summary_markdown(rows)
    args.chart.with_suffix(".md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
