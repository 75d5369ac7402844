#!/usr/bin/env python3
"""Selective rendering (issue #4; Debattista et al. 2005, "Selective Parallel Rendering for
High-Fidelity Graphics"): seconds against error by image region for RoD `ic` with rays per
pixel set by a task map (TM), a saliency map (SM), both (combined) and two adaptive passes,
against uniform rendering at the largest ray count (--max-rpp 5).

Per scene (--scenes, default corridor,colonnade), at --size x --size, --threads T:
  warm cache  one `rod render --method ic --spp W --seed 1 AMBIENT -af WARM` of the scene's
              (W = --warm-spp: 1 by default; 5 leaves what a previous uniform frame would)
              .vf view, kept in --work under a hash of the scene's files and the settings;
              EVERY later render gets its own fresh copy of WARM (`-af COPY`), so no mode
              profits from records another mode made
  reference   the same ic settings on a copy of WARM at `--importance none --max-rpp
              --ref-rpp` (256), seed 2; kept under a hash of scene, settings and WARM's bytes.
              relMSE against it measures the sampling error that rays per pixel control;
              the cache's own interpolation bias is (nearly) common to all modes and to it
  modes       uniform   --importance none --max-rpp 5 (5 rays in every pixel)
              TM        --importance task --task 'task_*'
              SM        --importance saliency
              combined  --importance combined --task 'task_*' (0.5 task + 0.5 saliency)
              adaptive  --importance adaptive --task 'task_*' (default budget: combined's)
              adaptive@B  the same with --budget-rpp B, for each B of --budgets
                        (2,2.5,3,4): the budget sweep. rod's first pass has 1 ray per
                        pixel (--adaptive-first), and a budget below it is spent on the
                        first pass alone. Where its task relMSE crosses uniform's: log
                        relMSE interpolated linearly in log budget, seconds linearly in
                        budget
              adaptiveSM@B  --importance adaptive without --task (saliency importance),
                        for each B of --sm-budgets, judged likewise on the top-20 %
                        saliency region (the SM criterion's region)
              all with --min-rpp 1 --max-rpp 5, --tiles/--tiling from --mode-tiles, --maps;
              --runs runs each, round-robin over the modes; run r has seed 1000 + r
  regions     from the combined run's maps: task = task.exr >= 1 (task objects and the
              fovea around them: full weight), salient = the top 20 % of saliency.exr,
              periphery = pixels in neither
  metrics     relMSE (image_metrics.relmse_region: (a-b)^2 / (b^2 + 1e-2)) per region and
              over the whole image; HDR-FLIP (image_metrics.flip_hdr_map, 67 ppd) of the
              full image against the reference, averaged over the task region and the
              whole image (first --flip-runs runs of each mode); guidance_fraction
              (estimate, maps, tiles) from the stats, estimate_fraction the rapid
              estimate's seconds alone over the render's (the issue's 5 % bound)
  tiles       --tile-scene (corridor), combined mode, --tile-counts (16,64,256) x strips/kd,
              --tile-runs runs each: the stats' predicted and measured max/mean tile cost
  walk        --walk-modes (uniform,TM,SM,combined) along the scene's .vpath (--walk-scenes,
              default corridor), one process per mode, -af on a copy of WARM (persistent
              across frames): seconds per frame from the stats' `frames`; --walk-frames
              A:B:K renders every K-th view of A..B (a shortened view path file)

Times: frame_seconds = the stats' seconds_render + guidance.seconds (estimate, saliency,
task map, importance, rays per pixel, tiles): from the view to the image; the speed-ups
and charts use it. seconds = the wall clock of the whole `rod render` process (adds
start-up, scene load, cache-file load and save, EXR writing: ~0.7 s here, the same for
every mode); the acceptance is judged on both. Timed runs write no --maps (an untimed
combined run per scene writes them, for the regions and the maps figure). The rod binary
is copied into --work (named by its sha256) before the first render and every render uses
that copy, so a binary replaced while the benchmark runs cannot mix two builds; the CSV's
`rod` column holds the hash.
Outputs: bench/results/selective.csv (a row per render: kind = fill, reference, mode, tiles
or walk), selective.md (tables, acceptance), selective_<scene>.png (seconds against relMSE),
selective_maps_<scene>.png (the maps of one frame and the image), selective_tiles.png,
selective_walk.png.

Usage (from the repository root; the machine has 2 cores; use nice):
  nice -n 10 bench/.venv/bin/python bench/selective.py                  # everything
  ... --size 128 --runs 1 --walk-frames 1:90:15                         # a try-out
  ... --scenes corridor --skip-walk --skip-tiles
  ... --chart-only                       redraw the charts and tables from the CSV
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))
import image_metrics as im  # noqa: E402
import bench_env  # noqa: E402
from ic_peers import machine_name, run_timed, read_stats  # noqa: E402
from ic_walkthrough import read_views, view_options  # noqa: E402

ROOT = BENCH.parent
RESULTS = BENCH / "results"
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"

# Two ambient bounces with rpict-like accuracy (-aa .15 a little finer than rpict's .2),
# rpict's -ad/-as, and -dj 0.7: jittered shadow rays to the area lights, so that the
# direct light has per-sample noise (soft shadows) that rays per pixel average away;
# with -dj 0 every sample of a pixel would see the same source points.
DEFAULT_AMBIENT = "-ab 2 -aa .15 -ad 512 -as 128 -ar 64 -dj 0.7"
TASK_GLOB = "task_*"
FILL_SEED, REF_SEED, SEED_BASE = 1, 2, 1000
MAX_RPP = 5

COLUMNS = ["kind", "scene", "mode", "run", "seed", "size", "threads", "budget_rpp",
           "mean_rpp", "frame_seconds", "seconds", "cpu_seconds", "seconds_total",
           "seconds_render",
           "samples", "rays_total", "records_created", "lookups", "far_hits", "guidance_seconds",
           "guidance_fraction", "estimate_seconds", "estimate_fraction", "relmse_task", "relmse_salient", "relmse_periphery",
           "relmse_all", "flip_task", "flip_all", "region_pixels", "tiles", "tiling",
           "predicted_max_over_mean", "measured_max_over_mean", "frame", "mean_luminance",
           "settings", "rod", "commit", "machine", "load1", "image"]


@dataclass
class Scene:
    name: str
    workdir: Path
    files: list[str]
    view: str
    vpath: str

    def paths(self) -> list[Path]:
        return [self.workdir / f for f in [*self.files, self.view]]


SCENES = {
    "corridor": Scene("corridor", ROOT / "scenes" / "corridor", ["corridor.rad"],
                      "corridor.vf", "corridor.vpath"),
    "colonnade": Scene("colonnade", ROOT / "scenes" / "colonnade", ["colonnade.rad"],
                       "colonnade.vf", "colonnade.vpath"),
}

BASE_MODES = {
    "uniform": ["--importance", "none"],
    "TM": ["--importance", "task", "--task", TASK_GLOB],
    "SM": ["--importance", "saliency"],
    "combined": ["--importance", "combined", "--task", TASK_GLOB],
    "adaptive": ["--importance", "adaptive", "--task", TASK_GLOB],
    # No task: the saliency map is the importance (the SM criterion's adaptive peer).
    "adaptiveSM": ["--importance", "adaptive"],
}
SWEEPS = {"adaptive": "relmse_task", "adaptiveSM": "relmse_salient"}  # the region each is judged on


# rod's first pass has --adaptive-first rays per pixel (1 by default: a pixel of one ray
# takes its noise from its 5 x 5 neighbourhood); a --budget-rpp below it is spent on the
# first pass alone (the stats' adaptive.budget says so). --adaptive-first F gives F.


def mode_args(mode: str) -> list[str]:
    """rod options of a mode name: a BASE_MODES key, or adaptive@B / adaptiveSM@B (B rays
    per pixel of both passes)."""
    if "@" in mode:
        family, budget = mode.split("@", 1)
        return [*BASE_MODES[family], "--budget-rpp", budget]
    return BASE_MODES[mode]


def sweep_of(mode: str) -> str:
    """The budget sweep a mode belongs to ("adaptive", "adaptiveSM"), or ""."""
    return mode.split("@", 1)[0] if "@" in mode else ""


def estimate_columns(guidance: dict, render_seconds) -> dict:
    """The rapid estimate's seconds and their share of the render they guide (the stats'
    estimate_fraction; computed from render_seconds for stats older than it): the issue's
    5 % bound is on the estimate; guidance_fraction adds the maps and tiles."""
    e = guidance.get("seconds_estimate")
    if e is None:
        return {"estimate_seconds": "", "estimate_fraction": ""}
    fraction = guidance.get("estimate_fraction", e / render_seconds if render_seconds else "")
    return {"estimate_seconds": e, "estimate_fraction": fraction}


def budget_of(mode: str) -> str:
    return mode.split("@", 1)[1] if "@" in mode else ""


# --- small helpers ---------------------------------------------------------------------------

def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _median(values) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def fmt(x: float, spec: str = ".3g") -> str:
    return "–" if x != x else format(x, spec)


def rod_help(rod: Path) -> str:
    proc = subprocess.run([str(rod), "render", "--help"], capture_output=True, text=True)
    return proc.stdout + proc.stderr


def parse_walk_frames(text: str, count: int) -> list[int]:
    """A:B:K, A:B, K (every K-th of all) or 'all' -> the frame numbers (from 1)."""
    text = text.strip()
    if text in ("", "all"):
        return list(range(1, count + 1))
    if re.fullmatch(r"\d+", text):
        return list(range(1, count + 1, int(text)))
    m = re.fullmatch(r"(\d*):(\d*)(?::(\d+))?", text)
    if not m:
        raise SystemExit(f"--walk-frames {text!r}: expected all, K, A:B or A:B:K")
    first = int(m.group(1) or 1)
    last = int(m.group(2) or count)
    step = int(m.group(3) or 1)
    if not (1 <= first <= last <= count and step >= 1):
        raise SystemExit(f"--walk-frames {text!r}: need 1 <= A <= B <= {count}, K >= 1")
    return list(range(first, last + 1, step))


# Number of words after each -v option of a view line.
VIEW_ARGS = {"-vp": 3, "-vd": 3, "-vu": 3, "-vh": 1, "-vv": 1, "-vo": 1, "-va": 1, "-vs": 1,
             "-vl": 1}


def full_views(lines: list[str]) -> list[str]:
    """Each line of a view path made complete: a line only changes what it names (rod's
    --view-path: 'each on top of the one before'), so view i is lines 1..i composed."""
    state: dict[str, list[str]] = {}
    out = []
    for line in lines:
        words = view_options(line)
        i = 0
        while i < len(words):
            w = words[i]
            if w.startswith("-vt"):
                state["-vt"] = [w]
                i += 1
            elif w in VIEW_ARGS:
                state[w] = words[i + 1:i + 1 + VIEW_ARGS[w]]
                i += 1 + VIEW_ARGS[w]
            else:
                i += 1
        out.append(" ".join(" ".join(v if k == "-vt" else [k, *v]) for k, v in state.items()))
    return out


# --- the runs ---------------------------------------------------------------------------------

class Bench:
    def __init__(self, args, commit: str, machine: str, rod_id: str):
        self.args = args
        self.rod_id = rod_id
        self.commit = commit
        self.machine = machine
        self.ambient = shlex.split(args.ambient)
        self.tiles_n, self.tiling = args.mode_tiles.split(":") if ":" in args.mode_tiles \
            else (args.mode_tiles, "kd")

    def base(self, scene: Scene, seed: int, cache: Path, out: Path, stats: Path,
             size: int | None = None) -> list[str]:
        a = self.args
        size = size or a.size
        return [str(a.rod), "render", *scene.files, "-vf", scene.view, "-x", str(size), "-y",
                str(size), "--method", "ic", *self.ambient, "--threads", str(a.threads),
                "--seed", str(seed), "-q", "-af", str(cache), "-o", str(out), "--stats",
                str(stats)]

    def row(self, kind: str, scene: Scene, mode: str, run, seed, stats: dict, wall: float,
            cpu: float, image: Path | None, **extra) -> dict:
        g = stats.get("guidance", {})
        size = self.args.size
        samples = stats.get("samples", "")
        # ic.records_made: the frame's records_created counts only the second pass of
        # adaptive (0 when it has none), so the whole run's count is taken.
        made = stats.get("ic", {}).get("records_made",
                                       (stats.get("frames") or [{}])[0].get("records_created", ""))
        r = {"kind": kind, "scene": scene.name, "mode": mode, "run": run, "seed": seed,
             "size": size, "threads": self.args.threads, "budget_rpp": budget_of(mode),
             "mean_rpp": f"{samples / size**2:.4f}" if samples != "" else "",
             "frame_seconds": (f"{stats['seconds_render'] + g.get('seconds', 0.0):.4f}"
                               if "seconds_render" in stats else ""),
             "seconds": f"{wall:.4f}", "cpu_seconds": f"{cpu:.4f}",
             "seconds_total": stats.get("seconds_total", ""),
             "seconds_render": stats.get("seconds_render", ""), "samples": samples,
             "rays_total": stats.get("rays", {}).get("total", ""),
             "records_created": made,
             "lookups": stats.get("ic", {}).get("lookups", ""),
             "far_hits": stats.get("ic", {}).get("far_hits", ""),
             "guidance_seconds": g.get("seconds", ""),
             "guidance_fraction": g.get("guidance_fraction", ""),
             **estimate_columns(g, stats.get("seconds_render")),
             "settings": " ".join(self.ambient + ([self.args.mode_options] if kind != "fill" and
                                                  self.args.mode_options else [])),
             "rod": self.rod_id, "commit": self.commit,
             "machine": self.machine, "load1": f"{bench_env.load1():.2f}",
             "image": os.path.relpath(image, ROOT) if image else ""}
        t = g.get("tiles", {})
        if t:
            r.update(tiles=t.get("count", ""), tiling=t.get("scheme", ""),
                     predicted_max_over_mean=t.get("predicted_max_over_mean", ""),
                     measured_max_over_mean=t.get("measured_max_over_mean", ""))
        r.update(extra)
        return {k: str(v) for k, v in r.items()}

    def workdir(self, scene: Scene) -> Path:
        d = self.args.work / f"{scene.name}-{self.args.size}px"
        d.mkdir(parents=True, exist_ok=True)
        return d

    # The warm cache: one uniform 1-rpp render; kept under a hash.
    def warm_cache(self, scene: Scene, rows: list[dict]) -> Path:
        a = self.args
        settings = {"size": a.size, "ambient": self.ambient, "spp": a.warm_spp, "seed": FILL_SEED,
                    "what": "selective warm cache"}
        key = bench_env.content_hash(scene.paths(), settings)
        warm = a.work / f"{scene.name}-{a.size}px-warm-{key}.amb"
        if warm.exists() and not a.redo_refs:
            print(f"  warm cache: reusing {os.path.relpath(warm, ROOT)}", flush=True)
            return warm
        tmp = warm.with_suffix(".amb.tmp")
        tmp.unlink(missing_ok=True)
        out, stats = warm.with_suffix(".exr"), warm.with_suffix(".json")
        cmd = [*self.base(scene, FILL_SEED, tmp, out, stats), "--spp", str(a.warm_spp)]
        print(f"  warm cache: {shlex.join(cmd)}", flush=True)
        wall, cpu = run_timed(cmd, scene.workdir)
        tmp.replace(warm)
        s = read_stats(stats)
        rows.append(self.row("fill", scene, f"fill-{a.warm_spp}rpp", 0, FILL_SEED, s, wall, cpu, out))
        print(f"    {wall:.1f} s, {s.get('ic', {}).get('records', '?')} records", flush=True)
        return warm

    def fresh_copy(self, warm: Path, tag: str, scene: Scene) -> Path:
        cache = self.workdir(scene) / f"{tag}.amb"
        shutil.copyfile(warm, cache)
        return cache

    def reference(self, scene: Scene, warm: Path, rows: list[dict]) -> np.ndarray:
        a = self.args
        settings = {"size": a.size, "ambient": self.ambient, "rpp": a.ref_rpp,
                    "seed": REF_SEED, "warm": bench_env.content_hash([warm], {}),
                    "what": "selective reference"}
        key = bench_env.content_hash(scene.paths(), settings)
        ref = a.work / f"{scene.name}-{a.size}px-ref{a.ref_rpp}-{key}.exr"
        if ref.exists() and not a.redo_refs:
            print(f"  reference: reusing {os.path.relpath(ref, ROOT)}", flush=True)
            return im.read_exr(ref)
        cache = self.fresh_copy(warm, "reference", scene)
        stats = ref.with_suffix(".json")
        tmp = ref.with_suffix(".tmp.exr")
        cmd = [*self.base(scene, REF_SEED, cache, tmp, stats), "--importance", "none",
               "--max-rpp", str(a.ref_rpp)]
        print(f"  reference: {shlex.join(cmd)}", flush=True)
        wall, cpu = run_timed(cmd, scene.workdir)
        tmp.replace(ref)
        cache.unlink(missing_ok=True)
        s = read_stats(stats)
        rows.append(self.row("reference", scene, f"uniform-{a.ref_rpp}rpp", 0, REF_SEED, s,
                             wall, cpu, ref))
        print(f"    {wall:.1f} s", flush=True)
        return im.read_exr(ref)

    def render_mode(self, scene: Scene, warm: Path, mode: str, run: int,
                    maps: bool = False) -> dict:
        """One timed run; with maps=True the untimed run that writes the maps instead
        (map files are not written in timed runs: ~7 EXR + PNG pairs cost every mode the
        same fixed time)."""
        d = self.workdir(scene)
        seed = SEED_BASE + run
        tag = f"maps_{mode}" if maps else f"{mode}_r{run}"
        cache = self.fresh_copy(warm, tag, scene)
        out, stats = d / f"{tag}.exr", d / f"{tag}.json"
        cmd = [*self.base(scene, seed, cache, out, stats), *mode_args(mode), "--min-rpp", "1",
               "--max-rpp", str(MAX_RPP), "--tiles", self.tiles_n, "--tiling", self.tiling,
               *shlex.split(self.args.mode_options)]
        if maps:
            cmd += ["--maps", str(d / f"maps_{mode}")]
        wall, cpu = run_timed(cmd, scene.workdir)
        cache.unlink(missing_ok=True)
        s = read_stats(stats)
        r = self.row("mode", scene, mode, run, seed, s, wall, cpu, out)
        print(f"    {mode:13s} {'maps' if maps else f'run {run}'}: {wall:7.1f} s (frame "
              f"{_num(r['frame_seconds']):.1f} s), {_num(r['mean_rpp']):.2f} rpp, "
              f"{r['rays_total']} rays, guidance {_num(r['guidance_fraction']) * 100:.2f} %",
              flush=True)
        return r

    def render_tiles(self, scene: Scene, warm: Path, n: int, tiling: str, run: int) -> dict:
        d = self.workdir(scene)
        seed = SEED_BASE + run
        tag = f"tiles_{tiling}{n}_r{run}"
        cache = self.fresh_copy(warm, tag, scene)
        out, stats = d / f"{tag}.exr", d / f"{tag}.json"
        cmd = [*self.base(scene, seed, cache, out, stats), *mode_args("combined"),
               "--tiles", str(n), "--tiling", tiling, "--maps", str(d / f"maps_{tag}")]
        wall, cpu = run_timed(cmd, scene.workdir)
        cache.unlink(missing_ok=True)
        s = read_stats(stats)
        r = self.row("tiles", scene, "combined", run, seed, s, wall, cpu, out)
        secs = s.get("guidance", {}).get("tiles", {}).get("seconds") or []
        if secs and not r.get("measured_max_over_mean"):
            r["measured_max_over_mean"] = str(max(secs) / (sum(secs) / len(secs)))
        print(f"    {tiling:6s} {n:4d} tiles run {run}: {wall:6.1f} s, predicted max/mean "
              f"{_num(r.get('predicted_max_over_mean')):.3f}, measured "
              f"{_num(r.get('measured_max_over_mean')):.3f}", flush=True)
        return r

    def walk(self, scene: Scene, warm: Path, mode: str, frames: list[int]) -> list[dict]:
        a = self.args
        d = self.workdir(scene) / "walk"
        d.mkdir(parents=True, exist_ok=True)
        lines = read_views(scene.workdir / scene.vpath)
        views = full_views(lines)
        vpath = d / f"{scene.name}_walk.vpath"
        vpath.write_text("".join(f"rview {views[i - 1]}\n" for i in frames))
        cache = self.fresh_copy(warm, f"walk_{mode}", scene)
        pattern, stats = d / f"{mode}_%04d.exr", d / f"{mode}.json"
        cmd = [*self.base(scene, SEED_BASE, cache, pattern, stats), *mode_args(mode),
               "--min-rpp", "1", "--max-rpp", str(MAX_RPP), "--tiles", self.tiles_n,
               "--tiling", self.tiling, "--view-path", str(vpath), "--frames",
               f"1:{len(frames)}", *shlex.split(self.args.mode_options)]
        cmd.remove("-vf")
        cmd.remove(scene.view)
        t0 = time.perf_counter()
        wall, cpu = run_timed(cmd, scene.workdir)
        cache.unlink(missing_ok=True)
        s = read_stats(stats)
        by_frame = {f.get("frame"): f for f in s.get("frames", [])}
        rows = []
        for k, original in enumerate(frames, start=1):
            f = by_frame.get(k, {})
            img = Path(str(pattern) % k)
            mean = ""
            if img.exists():
                mean = f"{im.luminance(im.read_exr(img)).mean():.6g}"
                if k not in (1, len(frames)):
                    img.unlink()  # keep the first and last frames only
            g = f.get("guidance", {})
            rows.append({k2: str(v) for k2, v in {
                "kind": "walk", "scene": scene.name, "mode": mode, "run": 0,
                "seed": SEED_BASE, "size": a.size, "threads": a.threads,
                "seconds": f.get("seconds", ""),
                "frame_seconds": (f"{f['seconds'] + g.get('seconds', 0.0):.4f}"
                                  if "seconds" in f else ""), "samples": g.get("samples", ""),
                "mean_rpp": (f"{g['samples'] / a.size**2:.4f}" if "samples" in g else ""),
                "rays_total": f.get("rays", ""), "records_created": f.get("records_created", ""),
                "guidance_seconds": g.get("seconds", ""),
                "guidance_fraction": g.get("guidance_fraction", ""),
                **estimate_columns(g, f.get("seconds")), "frame": original,
                "mean_luminance": mean, "settings": " ".join(self.ambient), "rod": self.rod_id,
                "commit": self.commit, "machine": self.machine,
                "load1": f"{bench_env.load1():.2f}",
                "cpu_seconds": f"{cpu:.4f}" if k == 1 else "",
                "seconds_total": s.get("seconds_total", "") if k == 1 else "",
                "image": os.path.relpath(img, ROOT) if img.exists() else ""}.items()})
        print(f"    walk {mode:9s} {len(frames)} frames: {time.perf_counter() - t0:.0f} s "
              f"(process {wall:.0f} s)", flush=True)
        return rows


# --- regions and metrics ------------------------------------------------------------------------

def regions(maps: Path) -> dict[str, np.ndarray]:
    """task (task.exr >= 1), salient (top 20 % of saliency.exr), periphery (neither), all."""
    task = im.read_exr(maps / "task.exr")[..., 0] >= 1.0 - 1e-6
    sal = im.read_exr(maps / "saliency.exr")[..., 0]
    salient = sal >= np.quantile(sal, 0.8)
    return {"task": task, "salient": salient, "periphery": ~(task | salient),
            "all": np.ones_like(task)}


def add_metrics(r: dict, ref: np.ndarray, masks: dict[str, np.ndarray], flip: bool) -> None:
    img = im.read_exr(ROOT / r["image"])
    for name, mask in masks.items():
        r[f"relmse_{name}"] = f"{im.relmse_region(img, ref, mask):.6g}"
    r["region_pixels"] = "/".join(str(int(masks[k].sum())) for k in ("task", "salient",
                                                                      "periphery"))
    if flip:
        fmap = im.flip_hdr_map(img, ref)
        r["flip_task"] = f"{fmap[masks['task']].mean():.6g}" if masks["task"].any() else ""
        r["flip_all"] = f"{fmap.mean():.6g}"


# --- summaries ------------------------------------------------------------------------------------

def mode_order(modes) -> list[str]:
    base = [m for m in BASE_MODES if m in modes]
    sweep = sorted((m for m in modes if sweep_of(m)), key=lambda m: (sweep_of(m), _num(budget_of(m))))
    return base + sweep


def frame_seconds(r: dict) -> float:
    """The time from view to image: the stats' render seconds plus guidance seconds
    (estimate, maps, tiles); no start-up, scene load, cache file or image I/O."""
    v = _num(r.get("frame_seconds"))
    if v == v:
        return v
    g = _num(r.get("guidance_seconds"))
    base = _num(r.get("seconds" if r.get("kind") == "walk" else "seconds_render"))
    return base + (g if g == g else 0.0)


def summarize(rows: list[dict], scene: str, size: str) -> dict[str, dict]:
    rs = [r for r in rows if r["kind"] == "mode" and r["scene"] == scene and r["size"] == size]
    out = {}
    for mode in mode_order({r["mode"] for r in rs}):
        m = [r for r in rs if r["mode"] == mode]
        col = lambda k: _median([_num(r.get(k)) for r in m])  # noqa: E731
        out[mode] = {"runs": len(m), "frame_seconds": _median(frame_seconds(r) for r in m),
                     **{k: col(k) for k in (
            "seconds", "cpu_seconds", "seconds_render", "mean_rpp", "samples", "rays_total",
            "records_created", "guidance_fraction", "estimate_fraction", "relmse_task", "relmse_salient",
            "relmse_periphery", "relmse_all", "flip_task", "flip_all")},
            "region_pixels": m[0].get("region_pixels", "")}
    u = out.get("uniform", {})
    for s in out.values():
        for key, col in (("speedup", "frame_seconds"), ("speedup_wall", "seconds"),
                         ("speedup_cpu", "cpu_seconds"), ("speedup_rays", "rays_total")):
            s[key] = u.get(col, float("nan")) / s[col] if s[col] else float("nan")
    return out


def adaptive_match(summary: dict[str, dict], family: str = "adaptive") -> dict:
    """Budget at which a sweep's relMSE in its region (SWEEPS: task for adaptive, top-20 %
    saliency for adaptiveSM) equals uniform's: linear interpolation of log relMSE against
    log budget between the two sweep points that bracket it; the seconds there: linear
    interpolation of seconds against budget between the same points."""
    u = summary.get("uniform")
    region = SWEEPS[family]
    pts = sorted(((s["mean_rpp"], s[region], s["frame_seconds"])
                  for m, s in summary.items() if sweep_of(m) == family), key=lambda p: p[0])
    pts = [p for p in pts if all(v == v and v > 0 for v in p)]
    if not u or not pts:
        return {"status": "no data"}
    target = u[region]
    for (b0, e0, t0), (b1, e1, t1) in zip(pts, pts[1:]):
        if (e0 - target) * (e1 - target) <= 0 and e0 != e1:
            w = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            budget = math.exp(math.log(b0) + w * (math.log(b1) - math.log(b0)))
            secs = t0 + (budget - b0) / (b1 - b0) * (t1 - t0)
            return {"status": "interpolated", "budget": budget, "seconds": secs,
                    "speedup": u["frame_seconds"] / secs, "between": (b0, b1)}
    if all(e <= target for _, e, _ in pts):
        b, _, t = pts[0]
        return {"status": "below at every budget", "budget": b, "seconds": t,
                "speedup": u["frame_seconds"] / t, "between": (b, b)}
    b, _, t = pts[-1]
    return {"status": "above at every budget", "budget": b, "seconds": t,
            "speedup": u["frame_seconds"] / t, "between": (b, b)}


def acceptance(summary: dict[str, dict]) -> list[tuple[str, str, str]]:
    """(criterion, verdict, numbers). The speed-up criteria are judged twice: on frame
    seconds (render + guidance) and on the whole rod process (which adds the same
    start-up, cache-file and image I/O to every mode)."""
    u = summary.get("uniform")
    out = []

    def verdict(ok) -> str:
        return "–" if ok is None else ("PASS" if ok else "FAIL")

    for mode, need, region, label in (("TM", 2.5, "relmse_task", "task"),
                                      ("SM", 3.0, "relmse_salient", "top-20 % saliency")):
        s = summary.get(mode)
        if not u or not s:
            out.append((f"{mode} ≥ {need}×", "–", "not run"))
            continue
        ratio = s[region] / u[region]
        ok = verdict(s["speedup"] >= need and ratio <= 1.10)
        ok_wall = verdict(s["speedup_wall"] >= need and ratio <= 1.10)
        out.append((f"{mode}: speed-up ≥ {need}× and {label} relMSE ≤ 1.10 × uniform's",
                    f"{ok} (frame time), {ok_wall} (process time)",
                    f"speed-up {s['speedup']:.2f}× (frame: render + guidance, "
                    f"{s['frame_seconds']:.2f} s against {u['frame_seconds']:.2f} s; whole "
                    f"process {s['speedup_wall']:.2f}×, {s['seconds']:.1f} s against "
                    f"{u['seconds']:.1f} s); {label} relMSE {s[region]:.4g} against "
                    f"{u[region]:.4g} (×{ratio:.2f})"))
    g = [s["guidance_fraction"] for s in summary.values()]
    worst = max((v for v in g if v == v), default=float("nan"))
    fracs = ", ".join(f"{m} {v * 100:.1f} %" for m, v in
                      ((m, s["guidance_fraction"]) for m, s in summary.items()) if v == v)
    e = [s["estimate_fraction"] for s in summary.values()]
    worst_e = max((v for v in e if v == v), default=float("nan"))
    out.append(("rapid estimate ≤ 5 % of render time (the issue's bound; median of the runs, "
                "every mode)", verdict(worst_e <= 0.05 if worst_e == worst_e else None),
                f"largest {worst_e * 100:.2f} %"))
    out.append(("all guidance (estimate, maps, tiles) ≤ 5 % of render time (median of the runs, "
                "every mode)", verdict(worst <= 0.05 if worst == worst else None),
                f"largest {worst * 100:.2f} % ({fracs})"))
    return out


def markdown(rows: list[dict], args) -> str:
    lines = []
    for scene, size in sorted({(r["scene"], r["size"]) for r in rows if r["kind"] == "mode"}):
        summary = summarize(rows, scene, size)
        if not summary:
            continue
        pix = next(iter(summary.values()))["region_pixels"]
        lines += [f"### {scene}, {size} × {size}", "",
                  f"Regions (pixels task/salient/periphery): {pix}. Medians over "
                  f"{max(s['runs'] for s in summary.values())} runs.", "",
                  "| mode | runs | rays/pixel | frame s | speed-up | process s | speed-up "
                  "(process) | rays total | speed-up (rays) | records made | relMSE task | "
                  "salient | periphery | all | FLIP task | FLIP all | estimate % | guidance % |",
                  "|" + "---|" * 18]
        for mode, s in summary.items():
            lines.append(
                f"| {mode} | {s['runs']} | {fmt(s['mean_rpp'], '.2f')} | "
                f"{fmt(s['frame_seconds'], '.2f')} | {fmt(s['speedup'], '.2f')}× | "
                f"{fmt(s['seconds'], '.1f')} | {fmt(s['speedup_wall'], '.2f')}× | "
                f"{fmt(s['rays_total'] / 1e6, '.1f')} M | {fmt(s['speedup_rays'], '.2f')}× | "
                f"{fmt(s['records_created'], '.0f')} | "
                f"{fmt(s['relmse_task'], '.4g')} | {fmt(s['relmse_salient'], '.4g')} | "
                f"{fmt(s['relmse_periphery'], '.4g')} | {fmt(s['relmse_all'], '.4g')} | "
                f"{fmt(s['flip_task'], '.4f')} | {fmt(s['flip_all'], '.4f')} | "
                f"{fmt(s['estimate_fraction'] * 100, '.2f')} | "
                f"{fmt(s['guidance_fraction'] * 100, '.2f')} |")
        ref = [r for r in rows if r["kind"] == "reference" and r["scene"] == scene
               and r["size"] == size]
        if ref:
            lines += ["", f"Reference: {ref[-1]['mode']}, {_num(ref[-1]['seconds']):.0f} s."]
        lines += ["", "Acceptance:", ""]
        for what, verdict, detail in acceptance(summary):
            lines.append(f"- **{verdict}** — {what}: {detail}")
        for family, label in (("adaptive", "task"), ("adaptiveSM", "top-20 % saliency")):
            m = adaptive_match(summary, family)
            if m["status"] == "interpolated":
                lines.append(f"- {family} matches uniform's {label} relMSE at {m['budget']:.2f} "
                             f"rays/pixel (log-log interpolation between {m['between'][0]:.2f} "
                             f"and {m['between'][1]:.2f}): {m['seconds']:.1f} s, speed-up "
                             f"{m['speedup']:.2f}×")
            elif m["status"] != "no data":
                lines.append(f"- {family}: {label} relMSE {m['status']} of the sweep (nearest: "
                             f"{m['budget']:.2f} rays/pixel, {m['seconds']:.1f} s, speed-up "
                             f"{m['speedup']:.2f}× {'or more' if 'below' in m['status'] else ''})")
        lines.append("")
    tiles = [r for r in rows if r["kind"] == "tiles"]
    if tiles:
        lines += ["### Tile cost balance (combined mode)", "",
                  "| scene | size | tiling | tiles | runs | predicted max/mean | "
                  "measured max/mean | s |", "|---|---|---|---|---|---|---|---|"]
        keys = sorted({(r["scene"], r["size"], r["tiling"], int(r["tiles"])) for r in tiles})
        for scene, size, tiling, n in keys:
            rs = [r for r in tiles if (r["scene"], r["size"], r["tiling"], int(r["tiles"]))
                  == (scene, size, tiling, n)]
            lines.append(f"| {scene} | {size} | {tiling} | {n} | {len(rs)} | "
                         f"{fmt(_median(_num(r['predicted_max_over_mean']) for r in rs), '.3f')}"
                         f" | {fmt(_median(_num(r['measured_max_over_mean']) for r in rs), '.2f')}"
                         f" | {fmt(_median(_num(r['seconds']) for r in rs), '.1f')} |")
        lines.append("")
    walk = [r for r in rows if r["kind"] == "walk"]
    if walk:
        lines += ["### Walk-through", "",
                  "| scene | size | mode | frames | total s | median s/frame | first frame s | "
                  "mean rays/pixel | speed-up (total) |", "|---|---|---|---|---|---|---|---|---|"]
        for scene, size in sorted({(r["scene"], r["size"]) for r in walk}):
            ws = [r for r in walk if (r["scene"], r["size"]) == (scene, size)]
            totals = {}
            for mode in mode_order({r["mode"] for r in ws}):
                rs = sorted((r for r in ws if r["mode"] == mode), key=lambda r: int(r["frame"]))
                totals[mode] = sum(frame_seconds(r) for r in rs)
            for mode, total in totals.items():
                rs = sorted((r for r in ws if r["mode"] == mode), key=lambda r: int(r["frame"]))
                fr = [int(r["frame"]) for r in rs]
                step = fr[1] - fr[0] if len(fr) > 1 else 1
                lines.append(
                    f"| {scene} | {size} | {mode} | {len(rs)} ({fr[0]}..{fr[-1]}"
                    f"{f', every {step}th' if step > 1 else ''}) | {total:.0f} | "
                    f"{_median(frame_seconds(r) for r in rs):.2f} | "
                    f"{frame_seconds(rs[0]):.2f} | "
                    f"{_median(_num(r['mean_rpp']) for r in rs):.2f} | "
                    f"{totals.get('uniform', float('nan')) / total:.2f}× |")
        lines.append("")
    commits = sorted({r["commit"] for r in rows})
    machines = sorted({r["machine"] for r in rows})
    loads = [_num(r["load1"]) for r in rows]
    rods = sorted({r.get("rod", "") for r in rows} - {""})
    lines.append(f"rod binary (sha256 prefix): {', '.join(rods) or 'not recorded'}. "
                 f"Commit(s) {', '.join(commits)}; {'; '.join(machines)}; load average "
                 f"(1 min) {min(loads):.1f}–{max(loads):.1f} during the runs.")
    return "\n".join(lines) + "\n"


# --- charts ----------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def chart_modes(rows: list[dict], scene: str, size: str, path: Path) -> None:
    plt = _plt()
    summary = summarize(rows, scene, size)
    fig, axes = plt.subplots(1, 3, figsize=(17, 5), dpi=110)
    colours = {"uniform": "k", "TM": "tab:blue", "SM": "tab:orange", "combined": "tab:green",
               "adaptive": "tab:red", "adaptiveSM": "tab:purple"}
    for ax, key, label in ((axes[0], "relmse_task", "task-region relMSE"),
                           (axes[1], "relmse_salient", "top-20 %-saliency relMSE"),
                           (axes[2], "relmse_all", "whole-image relMSE")):
        raw = [r for r in rows if r["kind"] == "mode" and r["scene"] == scene
               and r["size"] == size]
        for mode, s in summary.items():
            if sweep_of(mode):
                continue
            c = colours.get(mode, "gray")
            ax.scatter([_num(r[key]) for r in raw if r["mode"] == mode],
                       [frame_seconds(r) for r in raw if r["mode"] == mode], color=c,
                       alpha=0.3, s=12)
            ax.scatter([s[key]], [s["frame_seconds"]], color=c, s=60, label=mode, zorder=3,
                       marker="s" if mode == "uniform" else "o")
        for family in SWEEPS:
            sweep = sorted(((s["mean_rpp"], s[key], s["frame_seconds"]) for m, s in summary.items()
                            if sweep_of(m) == family), key=lambda p: p[0])
            if not sweep:
                continue
            c = colours[family]
            ax.plot([p[1] for p in sweep], [p[2] for p in sweep], "-o", color=c, ms=3,
                    alpha=0.6, label=f"{family}, budget sweep")
            for b, e, t in sweep:
                ax.annotate(f"{b:.2f}", (e, t), textcoords="offset points", xytext=(4, 4),
                            fontsize=7, color=c)
        if "uniform" in summary:
            ax.axvline(summary["uniform"][key], color="k", ls=":", lw=0.8)
            ax.axvline(summary["uniform"][key] * 1.1, color="k", ls="--", lw=0.6, alpha=0.5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"{label} against the {_ref_label(rows, scene, size)} reference")
        ax.set_ylabel("seconds per frame (render + guidance)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    threads = next((r["threads"] for r in rows if r["scene"] == scene), "?")
    fig.suptitle(f"{scene} {size}×{size}, ic warm cache, {threads} threads: seconds against "
                 f"relMSE (dotted: uniform's error, dashed: +10 %; labels: rays/pixel)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _ref_label(rows, scene, size) -> str:
    ref = [r for r in rows if r["kind"] == "reference" and r["scene"] == scene
           and r["size"] == size]
    return ref[-1]["mode"] if ref else "uniform high-rpp"


def chart_maps(work: Path, scene: str, size: str, ref_exposure_of: np.ndarray | None,
               path: Path) -> bool:
    """The combined mode's maps of one frame next to its image, like the paper's figures."""
    d = work / f"{scene}-{size}px"
    maps = d / "maps_combined"
    image = sorted(d.glob("maps_combined.exr")) or sorted(d.glob("combined_r*.exr"))
    if not (maps / "task.exr").exists() or not image:
        return False
    plt = _plt()
    from PIL import Image

    img = im.read_exr(image[0])
    exposure = 0.18 / max(float(np.median(im.luminance(img))), 1e-6)
    m = regions(maps)
    reg = np.zeros(m["task"].shape + (3,), dtype=np.float32)
    reg[m["salient"]] = (1.0, 0.6, 0.0)
    reg[m["task"]] = (0.1, 0.4, 1.0)
    panels = [("rapid estimate (direct only)", im.to_srgb(im.read_exr(maps / "estimate.exr"),
                                                          exposure), None),
              ("saliency", im.read_exr(maps / "saliency.exr")[..., 0], "viridis"),
              ("task (fovea around task objects)", im.read_exr(maps / "task.exr")[..., 0],
               "viridis"),
              ("importance (combined)", im.read_exr(maps / "importance.exr")[..., 0], "viridis"),
              ("rays per pixel", im.read_exr(maps / "rpp.exr")[..., 0], "magma"),
              ("tiles (equal predicted cost)",
               np.asarray(Image.open(maps / "tiles.png").convert("RGB")) if
               (maps / "tiles.png").exists() else None, None),
              ("regions: task (blue), top-20 % saliency (orange)", reg, None),
              (f"combined image (exposure {exposure:.2g})", im.to_srgb(img, exposure), None)]
    fig, axes = plt.subplots(2, 4, figsize=(16, 8.6), dpi=100)
    for ax, (title, data, cmap) in zip(axes.flat, panels):
        ax.set_title(title, fontsize=9)
        ax.axis("off")
        if data is None:
            continue
        h = ax.imshow(data, cmap=cmap, interpolation="nearest")
        if cmap:
            fig.colorbar(h, ax=ax, fraction=0.046, pad=0.02)
    fig.suptitle(f"{scene}, {size}×{size}: guidance maps of the combined mode "
                 f"(--importance combined --task '{TASK_GLOB}')", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def chart_tiles(rows: list[dict], path: Path) -> bool:
    tiles = [r for r in rows if r["kind"] == "tiles"]
    if not tiles:
        return False
    plt = _plt()
    scene, size = tiles[-1]["scene"], tiles[-1]["size"]
    counts = sorted({int(r["tiles"]) for r in tiles if r["size"] == size})
    fig, ax = plt.subplots(figsize=(8, 4.8), dpi=110)
    width = 0.2
    for j, (tiling, kind, colour) in enumerate((("strips", "predicted", "tab:blue"),
                                                ("strips", "measured", "lightsteelblue"),
                                                ("kd", "predicted", "tab:red"),
                                                ("kd", "measured", "lightsalmon"))):
        ys = []
        for n in counts:
            rs = [r for r in tiles if r["tiling"] == tiling and int(r["tiles"]) == n
                  and r["size"] == size]
            ys.append(_median(_num(r[f"{kind}_max_over_mean"]) for r in rs))
        xs = [i + (j - 1.5) * width for i in range(len(counts))]
        ax.bar(xs, ys, width, label=f"{tiling}, {kind}", color=colour,
               edgecolor="k", lw=0.4)
        for x, y in zip(xs, ys):
            if y == y:
                ax.annotate(f"{y:.2f}", (x, y), ha="center", va="bottom", fontsize=7)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xticks(range(len(counts)), [f"N = {n}" for n in counts])
    ax.set_ylabel("max / mean tile cost")
    ax.set_title(f"{scene} {size}×{size}, combined: predicted cost (sum of rays per pixel) "
                 f"and measured (per-tile seconds)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def chart_walk(rows: list[dict], path: Path) -> bool:
    walk = [r for r in rows if r["kind"] == "walk"]
    if not walk:
        return False
    plt = _plt()
    keys = sorted({(r["scene"], r["size"]) for r in walk})
    fig, axes = plt.subplots(len(keys), 2, figsize=(13, 4.5 * len(keys)), dpi=110,
                             squeeze=False)
    for (scene, size), (ax, ax2) in zip(keys, axes):
        ws = [r for r in walk if (r["scene"], r["size"]) == (scene, size)]
        for mode in mode_order({r["mode"] for r in ws}):
            rs = sorted((r for r in ws if r["mode"] == mode), key=lambda r: int(r["frame"]))
            x = [int(r["frame"]) for r in rs]
            ax.plot(x, [frame_seconds(r) for r in rs], marker=".", label=mode)
            ax2.plot(x, [_num(r["mean_rpp"]) for r in rs], marker=".", label=mode)
        threads = ws[0]["threads"]
        ax.set_title(f"{scene} walk-through {size}×{size}, {threads} threads, persistent "
                     f"cache from the warm one", fontsize=9)
        ax.set_xlabel("frame")
        ax.set_ylabel("seconds per frame (render + guidance)")
        ax2.set_xlabel("frame")
        ax2.set_ylabel("mean rays per pixel")
        for a in (ax, ax2):
            a.grid(True, alpha=0.3)
            a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def draw_all(rows: list[dict], args) -> None:
    for scene, size in sorted({(r["scene"], r["size"]) for r in rows if r["kind"] == "mode"}):
        p = RESULTS / f"selective_{scene}.png"
        chart_modes(rows, scene, size, p)
        print(f"wrote {os.path.relpath(p, ROOT)}")
        p = RESULTS / f"selective_maps_{scene}.png"
        if chart_maps(args.work, scene, size, None, p):
            print(f"wrote {os.path.relpath(p, ROOT)}")
    for fn, name in ((chart_tiles, "selective_tiles.png"), (chart_walk, "selective_walk.png")):
        if fn(rows, RESULTS / name):
            print(f"wrote bench/results/{name}")


# --- main ----------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Selective rendering: seconds against error by "
                                "region", formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--scenes", default="corridor,colonnade")
    p.add_argument("--size", type=int, default=500, help="pixels per side (default 500)")
    p.add_argument("--runs", type=int, default=3, help="runs per mode (default 3)")
    p.add_argument("--threads", type=int, default=2, help="rod --threads (default 2)")
    p.add_argument("--modes", default="uniform,TM,SM,combined,adaptive")
    p.add_argument("--budgets", default="2,2.5,3,4",
                   help="adaptive --budget-rpp sweep (default 2,2.5,3,4)")
    p.add_argument("--sm-budgets", default="",
                   help="adaptiveSM (adaptive without --task: saliency importance) "
                        "--budget-rpp sweep, judged on the top-20 %% saliency region "
                        "(default none)")
    p.add_argument("--ambient", default=DEFAULT_AMBIENT,
                   help=f"ic options of every render (default {DEFAULT_AMBIENT!r})")
    p.add_argument("--ref-rpp", type=int, default=256,
                   help="reference rays per pixel (default 256: its own sampling error is "
                        "then ~5/256 of uniform's)")
    p.add_argument("--mode-tiles", default="256:kd",
                   help="--tiles N:--tiling of the mode runs and the walk (default 256:kd)")
    p.add_argument("--mode-options", default="",
                   help="more rod render options for the mode runs and the walk (not the warm "
                        "cache or the reference), e.g. '--selective-aa on'")
    p.add_argument("--flip-runs", type=int, default=1,
                   help="HDR-FLIP on the first N runs of each mode (default 1)")
    p.add_argument("--skip-tiles", action="store_true")
    p.add_argument("--tile-scene", default="corridor")
    p.add_argument("--tile-counts", default="16,64,256")
    p.add_argument("--tile-runs", type=int, default=3)
    p.add_argument("--skip-walk", action="store_true")
    p.add_argument("--walk-scenes", default="corridor")
    p.add_argument("--walk-modes", default="uniform,TM,SM,combined")
    p.add_argument("--walk-frames", default="all",
                   help="all, K (every K-th), A:B or A:B:K (default all)")
    p.add_argument("--skip-modes", action="store_true", help="no mode runs (tiles/walk only)")
    p.add_argument("--warm-spp", type=int, default=1,
                   help="rays per pixel of the warm-up render that fills the cache (default 1; "
                        "5: the cache a previous uniform frame of the view leaves, seed 1)")
    p.add_argument("--redo-refs", action="store_true",
                   help="render the warm cache and reference again even when kept")
    p.add_argument("--chart-only", action="store_true", help="redraw from the CSV")
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--work", type=Path, default=RESULTS / "work" / "selective")
    p.add_argument("--csv", type=Path, default=RESULTS / "selective.csv")
    args = p.parse_args(argv)
    args.rod, args.work = args.rod.resolve(), args.work.resolve()
    args.work.mkdir(parents=True, exist_ok=True)
    scenes = [s.strip() for s in args.scenes.split(",") if s.strip()]
    for s in scenes:
        if s not in SCENES:
            p.error(f"--scenes: unknown {s} (known: {', '.join(SCENES)})")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    modes += [f"adaptive@{b.strip()}" for b in args.budgets.split(",") if b.strip()]
    modes += [f"adaptiveSM@{b.strip()}" for b in args.sm_budgets.split(",") if b.strip()]
    for m in modes:
        if m.split("@")[0] not in BASE_MODES:
            p.error(f"--modes: unknown {m}")

    old = bench_env.read_csv(args.csv)
    if args.chart_only:
        rows = old
    else:
        if not (args.rod.is_file() and os.access(args.rod, os.X_OK)):
            print(f"{args.rod}: not found")
            return 1
        help_text = rod_help(args.rod)
        missing = [o for o in ("--importance", "--budget-rpp", "--tiling", "--maps",
                               "--view-path") if o not in help_text]
        if missing:
            print(f"{args.rod}: `rod render --help` lacks {', '.join(missing)}")
            return 1
        commit, machine = bench_env.git_commit(ROOT), machine_name()
        # The binary may be replaced while the benchmark runs: every render uses a copy
        # taken now, named by its hash, and every row records that hash.
        rod_id = bench_env.file_sha256(args.rod)
        snapshot = args.work / f"rod-{rod_id}"
        if not snapshot.exists():
            shutil.copy2(args.rod, snapshot.with_suffix(".tmp"))
            snapshot.with_suffix(".tmp").replace(snapshot)
        print(f"rod: {args.rod} (sha256 {rod_id}), run as {os.path.relpath(snapshot, ROOT)}")
        args.rod = snapshot
        b = Bench(args, commit, machine, rod_id)
        print(f"commit {commit}; {machine}; {args.size} x {args.size}, {args.threads} "
              f"threads, {args.runs} runs; ic {args.ambient}; rod {args.rod}", flush=True)
        new: list[dict] = []

        def save():  # old rows of a (kind, scene, size) that has new rows are dropped
            fresh = {(r["kind"], r["scene"], r["size"]) for r in new}
            keep = [r for r in old if (r["kind"], r["scene"], r["size"]) not in fresh]
            bench_env.write_csv(args.csv, keep + new, COLUMNS)

        for name in scenes:
            scene = SCENES[name]
            if not all(f.exists() for f in scene.paths()):
                print(f"{name}: files missing, skipped")
                continue
            print(f"{name}:", flush=True)
            warm = b.warm_cache(scene, new)
            if args.skip_modes:
                continue
            ref = b.reference(scene, warm, new)
            t0 = time.perf_counter()
            b.render_mode(scene, warm, "combined", 0, maps=True)
            runs = []
            for r in range(args.runs):
                for mode in ["combined", *[m for m in modes if m != "combined"]]:
                    if mode in modes:
                        runs.append(b.render_mode(scene, warm, mode, r))
            masks = regions(b.workdir(scene) / "maps_combined")
            print(f"  regions: task {masks['task'].sum()}, salient {masks['salient'].sum()}, "
                  f"periphery {masks['periphery'].sum()} pixels; metrics ...", flush=True)
            for r in runs:
                add_metrics(r, ref, masks, int(r["run"]) < args.flip_runs)
            new.extend(runs)
            save()
            print(f"  {name}: modes done in {time.perf_counter() - t0:.0f} s", flush=True)
            print(markdown([r for r in new if r["scene"] == name], args), flush=True)
        if not args.skip_tiles and args.tile_scene in SCENES:
            scene = SCENES[args.tile_scene]
            print(f"tiles ({scene.name}, combined):", flush=True)
            warm = b.warm_cache(scene, new)
            for r in range(args.tile_runs):
                for n in [int(x) for x in args.tile_counts.split(",")]:
                    if n > args.size:
                        print(f"    {n} tiles: more strips than the {args.size} rows: skipped")
                        continue
                    for tiling in ("strips", "kd"):
                        new.append(b.render_tiles(scene, warm, n, tiling, r))
            save()
        if not args.skip_walk:
            for name in [s.strip() for s in args.walk_scenes.split(",") if s.strip()]:
                scene = SCENES[name]
                if not (scene.workdir / scene.vpath).exists():
                    print(f"walk {name}: no {scene.vpath}")
                    continue
                frames = parse_walk_frames(args.walk_frames,
                                           len(read_views(scene.workdir / scene.vpath)))
                print(f"walk ({name}, frames {frames[0]}..{frames[-1]}, {len(frames)} "
                      f"frames):", flush=True)
                warm = b.warm_cache(scene, new)
                for mode in [m.strip() for m in args.walk_modes.split(",") if m.strip()]:
                    new.extend(b.walk(scene, warm, mode, frames))
                    save()
        save()
        rows = bench_env.read_csv(args.csv)
        print(f"wrote {os.path.relpath(args.csv, ROOT)} ({len(rows)} rows)")
    if not rows:
        print("no rows")
        return 0
    text = markdown(rows, args)
    (RESULTS / "selective.md").write_text(
        "# Selective rendering (bench/selective.py)\n\n" + text)
    print(text)
    print("wrote bench/results/selective.md")
    draw_all(rows, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
