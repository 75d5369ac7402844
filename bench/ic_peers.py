#!/usr/bin/env python3
"""Irradiance cache against rpict: RoD `ic`, RoD `path` and Radiance `rpict`, error against
seconds, on the Cornell box, the stability scenes (scenes/stability/) and the corridor.

For each scene, single-threaded, in one run of this script:
  references  ref-path   RoD `path` at --ref-spp (default 4096; -lr -1 -pj 0), rendered as two
                         halves of --ref-spp/2 with seeds 1 and 2 and averaged, so that its
                         own noise can be estimated: relMSE(half 1, half 2) / 4 ("ref noise",
                         the relMSE the reference itself has against the converged image)
              ref-rpict  rpict at --rpict-ref-options (default -ab 8 -aa .07 -ad 2048 -as 1024
                         -ar 256 -lr 12 -lw 1e-5 -ps 1 -pj 0, plus the scene's extra options;
                         -aa .05 -ad 4096 -as 2048 -ar 512 had not finished the first
                         scanline of leak at 64 x 64 after 13 CPU minutes here)
              Both are kept in --work (bench/results/work/ic_refs/) under a name holding a
              hash of the scene's files and the settings; --reuse-refs uses a kept one
              whose hash matches instead of rendering it again.
  points      rod-ic     rod render --method ic --spp S --threads 1 at each --settings
                         (-aa/-ad/-as) with the scene's -ab/-ar (and extra options); only when
                         `rod render --help` lists `ic` for --method
              rod-path   rod render --method path --spp N --threads 1 -lr -1 -pj 0 at each --spp
                         (--path-pj 0, the default since 2026-12-18: every sample through
                         the pixel's centre, the point rod-ic and rpict trace; the pixel's
                         area average differs by a relMSE of 0.09 on the colonnade at 48 x
                         48, whose hard shadows and checkerboard dominated the errors)
              rpict      rpict -ps 1 -pj 0 (every pixel traced once, at its centre) at the
                         same -ab/-aa/-ad/-as/-ar and extra options as rod-ic
Each point run is one row of bench/results/ic_peers.csv:
  method, scene, setting, spp, run, seed, seconds, cpu_seconds, relmse_path, relmse_rpict,
  bias_path, bias_rpict, relmse_path_all, relmse_rpict_all, source_pixels, records,
  hit_rate, size, threads, commit, machine, load1, reported_seconds, image
  relmse_*  mean over pixels and channels of (a-b)^2 / (b^2 + 1e-2) (image_metrics.relmse)
            against ref-path (_path) and ref-rpict (_rpict), over the pixels that do not
            see a light source; *_all: over every pixel
  bias_*    mean luminance(a) / mean luminance(b) - 1, same pixels as relmse_*
  source_pixels  pixels left out: those that change between rpict -ab 0 -dv+ and -dv-
            (a light source seen directly) and, in a scene with windows (the cabin), those
            whose centre ray's first surface is a window (rtrace -om), grown by one pixel. A source's edge pixels
            are half lit in RoD's pixel-averaged images and all or nothing in rpict's
            -pj 0 ones; with the 1e-2 offset one such pixel (25 against 0.03) adds 5 to
            the relMSE of a 48 x 48 image.
  seconds   wall clock of the renderer's process (RoD: start-up, parse, build, render, EXR
            write; rpict: the octree is built once beforehand, not timed); cpu_seconds:
            user + system CPU of that process; reported_seconds: RoD's stats JSON
            `seconds_render`
  records, hit_rate  rod-ic: the stats JSON's ic.records_made and ic.hit_rate
The references get a row each too (method ref-path / ref-rpict, run 0: the seconds of
their render, the error of one against the other; ref-path's relmse_path holds its
estimated own noise).

Runs go round-robin over a scene's configurations (run 0 of each, then run 1, ...); a
configuration whose first run takes longer than --expensive-seconds gets only as many runs
as fit in --config-budget seconds (at least one). Seeds: RoD's run r uses 1000 + r;
rpict's run r adds r to Radiance's own seed through build/release/bench/librpict_seed.so
(--rpict-seed-lib, LD_PRELOAD; run 0 is rpict's usual image), since rpict seeds its
generator with 0 and would repeat one draw of its noise in every run. Without that
library rpict's runs repeat one image and time only (a warning says so). Rows of (scene, method, size) not run now are kept
from the existing CSV.

Outputs: the CSV; bench/results/ic_<scene>.png per scene (log-log, relMSE against
seconds: left against ref-path, right against ref-rpict; a line per method, points
labelled with -aa/-ad or spp; dashed: where the other reference lies, dotted: ref-path's
own noise); bench/results/ic_peers.md (medians, a table per scene) and
bench/results/ic_peers_summary.json.

Usage (from the repository root; build the release preset first; use `nice`):
  bench/.venv/bin/python bench/ic_peers.py                      # everything (hours)
  ... --scenes leak,corner --size 64 --runs 1 --ref-spp 64 \\
      --rpict-ref-options "-ab 4 -aa .1 -ad 1024 -as 256 -ar 128 -ps 1 -pj 0"   # a try-out
  ... --reuse-refs                 keep the references of an earlier run (same hash)
  ... --skip-rpict                 no rpict points (the rpict reference is still made)
  ... --chart-only                 redraw the charts and the tables from the CSV
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import re
import resource
import shlex
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))
import image_metrics as im  # noqa: E402
import bench_env  # noqa: E402

ROOT = BENCH.parent
SHARED_SCENES = (ROOT / ".." / "shared" / "scenes").resolve()
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"
DEFAULT_RPICT_SEED_LIB = ROOT / "build" / "release" / "bench" / "librpict_seed.so"
RESULTS = BENCH / "results"

COLUMNS = ["method", "scene", "setting", "spp", "run", "seed", "seconds", "cpu_seconds",
           "relmse_path", "relmse_rpict", "bias_path", "bias_rpict", "relmse_path_all",
           "relmse_rpict_all", "source_pixels", "records", "hit_rate", "size", "threads",
           "commit", "machine", "load1", "reported_seconds", "image"]

METHODS = ["rod-ic", "rod-path", "rpict"]
REF_METHODS = ["ref-path", "ref-rpict"]

SEED_BASE = 1000
REF_SEEDS = (1, 2)

# (-aa, -ad, -as) of the points: from coarse to fine; (.2, 512, 128) is rpict's default.
# A finer one, 0.05:2048:512, is close to ref-rpict and costs hours per scene here.
SETTINGS_DEFAULT = "0.3:256:64,0.2:512:128,0.1:1024:256"
SPP_DEFAULT = "4,16,64,256"
RPICT_REF_DEFAULT = "-ab 8 -aa .07 -ad 2048 -as 1024 -ar 256 -lr 12 -lw 1e-5 -ps 1 -pj 0"


@dataclass
class IcScene:
    """A scene of the benchmark: files (in oconv's order) and view relative to workdir."""

    name: str
    workdir: Path
    files: list[str]
    view: str
    ab: int = 8        # -ab of the rod-ic and rpict points (AMBIENT_BOUNCES)
    ar: int = 64       # -ar of the points (rpict's default)
    lr: int = 10       # -lr of the points: above -ab, so that -ab is the limit
    extra: list[str] = field(default_factory=list)  # more options for rod-ic and rpict
    note: str = ""
    raypath: str = "."  # RAYPATH before Radiance's lib, relative to workdir
    rod_options: list[str] = field(default_factory=list)  # more options for every rod run
    # A scene of shared_scenes.py with patterns RoD does not evaluate yet: rpict (points, reference, source mask) renders a copy in which those are
    # neutral (shared_scenes.UNEVALUATED_TYPES: the scene as RoD reads it), so that the two
    # differ by the cache only.
    neutral_of: str = ""
    # Modifiers of the windows (illum and glass) through which the view sees outdoors: the
    # pixels whose first surface carries one are left out as light sources are. Behind
    # the cabin's windows a pixel's centre meets leaves far smaller than the pixel, and a
    # line moved by a thousandth of a foot sees another leaf: those pixels measure
    # geometry, not the cache (one of them held 90 % of a relMSE of 0.49).
    windows: tuple[str, ...] = ()


STABILITY = ROOT / "scenes" / "stability"

# -ab 8 everywhere (with -lr 10, since rpict's -lr 7 would stop ambient rays at the 7th
# reflection): RoD `path -lr 8` keeps 97-99.7 % of the unbounded path's mean luminance on
# these scenes (32 x 32, 512 spp), and rpict's time hardly grows from -ab 4 to -ab 8 (the
# deeper bounces are cached too: corridor 64 x 64, -aa .2 -ad 512, 10.9 s against 11.4 s).
AMBIENT_BOUNCES = 8
SCENES = {
    "cornell": IcScene("cornell", SHARED_SCENES / "cornell", ["cornell.rad"], "cornell.vf",
                       note="shared Cornell box"),
    "leak": IcScene("leak", STABILITY, ["leak.rad"], "leak.vf",
                    note="light through a 1 cm wall (plan view)"),
    "corner": IcScene("corner", STABILITY, ["corner.rad"], "corner.vf",
                      note="gaps and a corner lit indirectly"),
    "hidden_light": IcScene("hidden_light", STABILITY, ["hidden_light.rad"],
                            "hidden_light.vf", note="a small hidden source: splotches"),
    "glossy": IcScene("glossy", STABILITY, ["glossy.rad"], "glossy.vf",
                      extra=["-st", "0.02"],
                      note="glossy floor; -st .02 so that its 0.08 lobe is sampled"),
    "walk": IcScene("walk", STABILITY, ["walk.rad"], "walk.vf",
                    note="first frame of walk.vpath"),
    "corridor": IcScene("corridor", ROOT / "scenes" / "corridor", ["corridor.rad"],
                        "corridor.vf", note="indirect light from sconces"),
    "colonnade": IcScene("colonnade", ROOT / "scenes" / "colonnade", ["colonnade.rad"],
                         "colonnade.vf", note="sun and sky, hard shadows"),
    "office": IcScene("office", SHARED_SCENES / "office" / "obj" / "office",
                      ["model.b90", "desk", "misc", "window", "blinds", "lights", "lamp",
                       "picture"], "../../office.vf", raypath=".:../../lib",
                      rod_options=["--allow-commands"],
                      note="shared office, night (until stop 28 its two brighttext pages were "
                           "neutral for rpict: neutral_of=\"office_night\")"),
    "women": IcScene("women", SHARED_SCENES / "women" / "test" / "renders",
                     ["basic.mat", "chrome.mat", "diorama_walls.rad", "closed_end.rad", "front_cap.rad",
                      "!xform -n plainclothes -s 1.5 -rx 90 -rz -80 -t 1 0 0 -a 9 -rz 40 -i 1 -t -5 2.5 0 "
                      "./woman.rad",
                      "!xform -m chrome -n shiny -s 1.5 -rx 90 -rz -105 -t 1 0 0 -rz 20 -a 9 -rz 40 -i 1 "
                      "-t -5 2.5 0 ./woman.rad", "rect_fixture.rad"], "inside.vf", raypath=".:../../lib",
                     note="shared women: 18 placements of one 49,667-triangle mesh"),
    "cabin": IcScene("cabin", SHARED_SCENES / "cabin" / "obj" / "cabin",
                     ["pattmats", "cabin", "bathroom", "furniture", "winpanes.rad", "mirrors.rad",
                      "summerday", "landscape", "lights.off", "daywindows"], "vf/living2",
                     raypath=".:../../lib", rod_options=["--allow-commands"], ab=1, lr=7,
                     windows=("window_illum", "window_glass"),
                     note="shared cabin, summer noon, living room, -ab 1 (rpict -ab 2 takes 254 s "
                          "at 64 x 46 here: the daylight bounces off 82 instanced trees)"),
}


# --- environment -----------------------------------------------------------------------

def cpu_seconds_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def radiance_env(scene: IcScene) -> dict:
    """Radiance's binaries on PATH (rpict, oconv, the generators of inline commands) and
    RAYPATH: the scene's folders, then Radiance's lib."""
    import pyradiance

    root = Path(pyradiance.__file__).resolve().parent
    env = dict(os.environ)
    env["PATH"] = f"{root / 'bin'}:{env.get('PATH', '')}"
    env["RAYPATH"] = f"{scene.raypath}:{root / 'lib'}"
    return env


def rpict_side(scene: IcScene, work: Path) -> IcScene:
    """The scene rpict renders: itself, or (neutral_of) its neutral copy under work."""
    if not scene.neutral_of:
        return scene
    import dataclasses
    import shared_scenes

    shared = next(s for s in shared_scenes.SCENES if s.name == scene.neutral_of)
    copy, count = shared_scenes.make_neutral_copy(shared, work, shared_scenes.UNEVALUATED_TYPES)
    print(f"  rpict renders a copy with {count} patterns RoD does not evaluate made neutral: "
          f"{os.path.relpath(copy.root, ROOT)}", flush=True)
    return dataclasses.replace(scene, workdir=copy.root / copy.workdir, files=copy.files)


def machine_name() -> str:
    m = bench_env.machine()
    return f"{m['cpu']}, {m['nproc']} cores, {m['mem_gib']:.0f} GiB"


def rod_has_ic(rod: Path) -> bool:
    """True when `rod render --help` lists ic among the --method values."""
    proc = subprocess.run([str(rod), "render", "--help"], capture_output=True, text=True)
    text = proc.stdout + proc.stderr
    return any(re.search(r"\bic\b", line) for line in text.splitlines() if "--method" in line)


def parse_settings(text: str) -> list[tuple[str, str, str]]:
    out = []
    for item in text.split(","):
        parts = item.strip().split(":")
        if len(parts) != 3:
            raise SystemExit(f"--settings: {item!r}: expected AA:AD:AS, e.g. 0.2:512:128")
        out.append(tuple(parts))
    return out


def ambient_options(scene: IcScene, aa: str, ad: str, as_: str) -> list[str]:
    return ["-ab", str(scene.ab), "-aa", aa, "-ad", ad, "-as", as_, "-ar", str(scene.ar),
            "-lr", str(scene.lr), *scene.extra]


def setting_label(options: list[str]) -> str:
    return " ".join(options)


# --- running one render ----------------------------------------------------------------

def run_timed(cmd: list[str], cwd: Path, env: dict | None = None,
              stdout_path: Path | None = None) -> tuple[float, float]:
    """Runs cmd; returns (wall seconds, CPU seconds of the child). Raises on failure."""
    c0, w0 = cpu_seconds_children(), time.perf_counter()
    if stdout_path is not None:
        with open(stdout_path, "wb") as f:
            proc = subprocess.run(cmd, stdout=f, stderr=subprocess.PIPE, cwd=str(cwd), env=env)
    else:
        proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              cwd=str(cwd), env=env)
    wall, cpu = time.perf_counter() - w0, cpu_seconds_children() - c0
    if proc.returncode != 0:
        err = proc.stderr.decode(errors="replace")[-2000:]
        raise RuntimeError(f"exit {proc.returncode}: {shlex.join(cmd)}\n{err}")
    return wall, cpu


def rod_command(rod: Path, scene: IcScene, size: int, method: str, spp: int, seed: int,
                threads: int, options: list[str], out: Path, stats: Path) -> list[str]:
    return [str(rod), "render", *scene.rod_options, *scene.files, "-vf", scene.view, "-x", str(size), "-y",
            str(size), "--method", method, "--spp", str(spp), "--threads", str(threads),
            "--seed", str(seed), *options, "-q", "-o", str(out), "--stats", str(stats)]


def read_stats(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


# --- references --------------------------------------------------------------------------

def scene_hash(scene: IcScene, settings: dict) -> str:
    """sha256 over the scene's files, its view and the settings: the reference's identity."""
    h = hashlib.sha256()
    for name in [*scene.files, scene.view]:
        h.update(name.encode())
        if not name.startswith("!"):  # an inline command: its words are its identity
            h.update((scene.workdir / name).read_bytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    return h.hexdigest()[:12]


def path_options(args) -> list[str]:
    """ref-path's and the rod-path points' options: -pj --path-pj (0: pixel centres)."""
    return ["-lr", "-1", "-pj", f"{args.path_pj:g}"]


def path_reference(scene: IcScene, args, commit: str) -> tuple[np.ndarray, dict]:
    """RoD path at --ref-spp (two halves, seeds 1 and 2, averaged) and its metadata."""
    half = max(1, args.ref_spp // 2)
    settings = {"method": "path", "size": args.size, "spp_each": half, "seeds": REF_SEEDS,
                "options": path_options(args)}
    key = scene_hash(scene, settings)
    stem = args.work / "ic_refs" / f"{scene.name}-path-{args.size}px-{2 * half}spp-{key}"
    image_path, meta_path = stem.with_suffix(".exr"), stem.with_suffix(".json")
    if args.reuse_refs and image_path.exists() and meta_path.exists():
        print(f"  ref-path: reusing {os.path.relpath(image_path, ROOT)}", flush=True)
        return im.read_image(image_path), json.loads(meta_path.read_text())
    stem.parent.mkdir(parents=True, exist_ok=True)
    halves, wall, cpu = [], 0.0, 0.0
    for seed in REF_SEEDS:
        out = stem.parent / f"{stem.name}-seed{seed}.exr"
        cmd = rod_command(args.rod, scene, args.size, "path", half, seed, args.ref_threads,
                          path_options(args), out, out.with_suffix(".json"))
        print(f"  ref-path: {half} spp, seed {seed} ...", flush=True)
        w, c = run_timed(cmd, scene.workdir, radiance_env(scene))
        wall, cpu = wall + w, cpu + c
        halves.append(im.read_image(out))
    image = (halves[0].astype(np.float64) + halves[1]) / 2.0
    noise = im.relmse(halves[0], halves[1]) / 4.0
    im.write_exr(image_path, image)
    meta = {"scene": scene.name, "settings": settings, "seconds": wall, "cpu_seconds": cpu,
            "noise_relmse": noise, "threads": args.ref_threads, "commit": commit,
            "date": time.strftime("%Y-%m-%d %H:%M"), "image": str(image_path)}
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    print(f"  ref-path: {wall:.1f} s, estimated own relMSE {noise:.3g}", flush=True)
    return image.astype(np.float32), meta


def rpict_reference(scene: IcScene, args, octree: Path, env: dict) -> tuple[np.ndarray, dict]:
    options = [*shlex.split(args.rpict_ref_options), *scene.extra]
    ss = args.rpict_ref_supersample
    settings = {"method": "rpict", "size": args.size, "supersample": ss, "options": options}
    key = scene_hash(scene, settings)
    stem = args.work / "ic_refs" / f"{scene.name}-rpict-{args.size}px-{key}"
    image_path, meta_path = stem.with_suffix(".hdr"), stem.with_suffix(".json")
    if args.reuse_refs and image_path.exists() and meta_path.exists():
        print(f"  ref-rpict: reusing {os.path.relpath(image_path, ROOT)}", flush=True)
        image = im.read_image(image_path)
        return downsample(image, ss), json.loads(meta_path.read_text())
    stem.parent.mkdir(parents=True, exist_ok=True)
    n = args.size * ss
    cmd = ["rpict", "-vf", scene.view, "-x", str(n), "-y", str(n), *options, str(octree)]
    print(f"  ref-rpict: {' '.join(options)}{f' at {ss}x{ss} per pixel' if ss > 1 else ''}"
          " ...", flush=True)
    wall, cpu = run_timed(cmd, scene.workdir, env, stdout_path=image_path)
    meta = {"scene": scene.name, "settings": settings, "seconds": wall, "cpu_seconds": cpu,
            "date": time.strftime("%Y-%m-%d %H:%M"), "image": str(image_path)}
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    print(f"  ref-rpict: {wall:.1f} s", flush=True)
    return downsample(im.read_image(image_path), ss), meta


def downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Box filter of factor x factor pixels (the rpict reference's supersampling)."""
    if factor == 1:
        return image
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[: h * factor, : w * factor].reshape(h, factor, w, factor, 3).mean(
        axis=(1, 3)).astype(np.float32)


def window_pixels(scene: IcScene, args, octree: Path, env: dict, shape) -> np.ndarray:
    """True where the first surface of a pixel's centre ray (vwrays -pj 0, rtrace -om: the
    rays rpict -pj 0 traces) carries one of scene.windows."""
    size = ["-x", str(args.size), "-y", str(args.size)]
    rays = subprocess.run(["vwrays", "-ff", "-pj", "0", "-vf", scene.view, *size], cwd=str(scene.workdir),
                          env=env, capture_output=True, check=True).stdout
    names = subprocess.run(["rtrace", "-h-", "-ff", "-om", "-ab", "0", str(octree)], input=rays,
                           cwd=str(scene.workdir), env=env, capture_output=True, check=True).stdout.split()
    if len(names) != shape[0] * shape[1]:
        raise SystemExit(f"{scene.name}: rtrace -om gave {len(names)} modifiers for {shape[1]} x {shape[0]} pixels")
    wanted = {w.encode() for w in scene.windows}
    return np.array([n in wanted for n in names]).reshape(shape)


def source_mask(scene: IcScene, args, octree: Path, env: dict) -> np.ndarray:
    """True where a pixel sees no light source: rpict -ab 0 with -dv+ and -dv- agree there
    (-dv- makes sources black when seen directly), and in no neighbour do they differ;
    nor, for a scene with windows, does it or a neighbour look outdoors through one."""
    images = []
    for dv in ("+", "-"):
        out = args.work / f"ic_{scene.name}_{args.size}px_dv{dv}.hdr"
        cmd = ["rpict", "-vf", scene.view, "-x", str(args.size), "-y", str(args.size),
               "-ab", "0", "-ps", "1", "-pj", "0", f"-dv{dv}", str(octree)]
        run_timed(cmd, scene.workdir, env, stdout_path=out)
        images.append(im.luminance(im.read_image(out)))
    source = np.abs(images[0] - images[1]) > 1e-6
    if scene.windows:
        source |= window_pixels(scene, args, octree, env, source.shape)
    grown = source.copy()
    grown[1:] |= source[:-1]
    grown[:-1] |= source[1:]
    rows = grown.copy()
    grown[:, 1:] |= rows[:, :-1]
    grown[:, :-1] |= rows[:, 1:]
    return ~grown


class Metrics:
    """relMSE and bias against both references, over the pixels of `keep` and over all."""

    def __init__(self, ref_path: np.ndarray, ref_rpict: np.ndarray, keep: np.ndarray):
        self.ref_path, self.ref_rpict, self.keep = ref_path, ref_rpict, keep

    def of(self, image: np.ndarray) -> dict:
        k = self.keep
        out = {"relmse_path_all": im.relmse(image, self.ref_path),
               "relmse_rpict_all": im.relmse(image, self.ref_rpict),
               "source_pixels": int((~k).sum())}
        if k.any():
            out.update(relmse_path=im.relmse(image[k], self.ref_path[k]),
                       relmse_rpict=im.relmse(image[k], self.ref_rpict[k]),
                       bias_path=im.luminance_bias(image[k], self.ref_path[k]),
                       bias_rpict=im.luminance_bias(image[k], self.ref_rpict[k]))
        return out


# --- configurations ------------------------------------------------------------------------

@dataclass
class Config:
    method: str
    setting: str
    spp: int | None
    run_fn: object  # callable(run index) -> (image path, wall, cpu, seed, stats dict)
    max_runs: int
    done: int = 0


def rod_runner(args, scene: IcScene, method: str, spp: int, options: list[str], tag: str):
    def run(r: int):
        seed = SEED_BASE + r
        out = args.work / f"ic_{scene.name}_{tag}_run{r}.exr"
        stats = out.with_suffix(".json")
        cmd = rod_command(args.rod, scene, args.size, method, spp, seed, 1, options, out,
                          stats)
        wall, cpu = run_timed(cmd, scene.workdir, radiance_env(scene))
        return out, wall, cpu, seed, read_stats(stats)
    return run


def rpict_runner(args, scene: IcScene, options: list[str], octree: Path, env: dict, tag: str):
    def run(r: int):
        out = args.work / f"ic_{scene.name}_{tag}_run{r}.hdr"
        cmd = ["rpict", "-vf", scene.view, "-x", str(args.size), "-y", str(args.size),
               *options, "-ps", "1", "-pj", "0", str(octree)]
        run_env, seed = env, ""
        if args.rpict_seed_lib is not None:
            run_env = dict(env, LD_PRELOAD=str(args.rpict_seed_lib), RPICT_SEED=str(r))
            seed = f"radiance+{r}"
        wall, cpu = run_timed(cmd, scene.workdir, run_env, stdout_path=out)
        if args.rpict_seed_lib is not None:
            digest = hashlib.sha256(im.read_image(out).tobytes()).hexdigest()  # pixels, not header
            if r == 0:
                first_image[0] = digest
            elif digest == first_image[0]:
                # An rpict linked statically, or one that seeds another way, ignores the library.
                print(f"  warning: rpict run {r} gave run 0's image: {args.rpict_seed_lib.name} "
                      "did not change its seed", flush=True)
        return out, wall, cpu, seed, {}
    first_image = [""]
    return run


def extra_tag(extra: list[str]) -> str:
    """A file-name part for --rod-ic-options (empty without), so that runs with other
    options do not overwrite each other's images."""
    return "_x" + hashlib.sha256(shlex.join(extra).encode()).hexdigest()[:8] if extra else ""


def scene_configs(args, scene: IcScene, rpict_scene: IcScene, has_ic: bool,
                  octree: Path | None, env: dict, runs: int) -> list[Config]:
    configs = []
    for aa, ad, as_ in args.settings:
        options = ambient_options(scene, aa, ad, as_)
        label = setting_label(options)
        tag = f"aa{aa}_ad{ad}"
        if has_ic and "rod-ic" in args.methods:
            # -pj 0: pixel centres, as rpict -pj 0 below, so both sample the same points.
            extra = shlex.split(args.rod_ic_options)
            configs.append(Config("rod-ic", " ".join([label, "-pj 0", *extra]), args.ic_spp,
                                  rod_runner(args, scene, "ic", args.ic_spp,
                                             options + ["-pj", "0", *extra],
                                             f"ic_{tag}_spp{args.ic_spp}{extra_tag(extra)}"), runs))
        if octree is not None and "rpict" in args.methods:
            configs.append(Config("rpict", label + " -ps 1 -pj 0", None,
                                  rpict_runner(args, rpict_scene, options, octree, env,
                                               f"rpict_{tag}"), runs))
    if "rod-path" in args.methods:
        for spp in args.spp:
            configs.append(Config("rod-path", " ".join(["path", *path_options(args)]), spp,
                                  rod_runner(args, scene, "path", spp, path_options(args),
                                             f"path_{spp}spp"), runs))
    return configs


# --- CSV, summary, charts -----------------------------------------------------------------

def read_csv(path: Path) -> list[dict]:
    return bench_env.read_csv(path)


def write_csv(path: Path, rows: list[dict]) -> None:
    bench_env.write_csv(path, rows, COLUMNS)


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _median(values: list[float]) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def fmt(x: float, spec: str) -> str:
    return "–" if x != x else format(x, spec)


def summarize(rows: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["scene"], r["size"], r["method"], r["setting"], r["spp"]),
                          []).append(r)
    out = []
    for (scene, size, method, setting, spp), rs in groups.items():
        s = {"scene": scene, "size": size, "method": method, "setting": setting, "spp": spp,
             "runs": len(rs), "threads": rs[0]["threads"]}
        for k in ("seconds", "cpu_seconds", "relmse_path", "relmse_rpict", "bias_path",
                  "bias_rpict", "relmse_path_all", "relmse_rpict_all", "source_pixels",
                  "records", "hit_rate", "reported_seconds"):
            s[k] = _median([_num(r.get(k)) for r in rs])
        out.append(s)
    order = {m: i for i, m in enumerate(REF_METHODS + METHODS)}
    out.sort(key=lambda s: (s["scene"], s["size"], order.get(s["method"], 9),
                            _num(s["spp"]) if s["spp"] else 0, s["seconds"]))
    return out


def summary_markdown(summary: list[dict], rows: list[dict]) -> str:
    lines = []
    scenes = []
    for s in summary:
        if (s["scene"], s["size"]) not in scenes:
            scenes.append((s["scene"], s["size"]))
    for scene, size in scenes:
        note = SCENES[scene].note if scene in SCENES else ""
        these = [s for s in summary if (s["scene"], s["size"]) == (scene, size)]
        sources = next((s["source_pixels"] for s in these
                        if s["source_pixels"] == s["source_pixels"]), float("nan"))
        lines.append(f"#### {scene} ({size} × {size}){': ' + note if note else ''}")
        lines.append("")
        seen = "no light source" + (" and look outdoors through no window" if scene in SCENES and
                                    SCENES[scene].windows else "")
        lines.append(f"Errors over the pixels that see {seen} ({fmt(sources, '.0f')} "
                     "left out); the last column over all pixels.")
        lines.append("")
        lines.append("| method | setting | spp | runs | seconds | CPU s | relMSE vs path ref | "
                     "relMSE vs rpict ref | bias vs path ref | bias vs rpict ref | "
                     "records | hit rate | relMSE all pixels (path / rpict ref) |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for s in these:
            rel_path = fmt(s["relmse_path"], ".3g")
            if s["method"] == "ref-path":
                rel_path = f"(own noise {rel_path})"
            lines.append(
                f"| {s['method']} | `{s['setting']}` | {s['spp'] or '–'} | {s['runs']} | "
                f"{fmt(s['seconds'], '.2f')} | {fmt(s['cpu_seconds'], '.2f')} | "
                f"{rel_path} | {fmt(s['relmse_rpict'], '.3g')} | "
                f"{fmt(s['bias_path'], '+.4f')} | {fmt(s['bias_rpict'], '+.4f')} | "
                f"{fmt(s['records'], '.0f')} | {fmt(s['hit_rate'], '.3f')} | "
                f"{fmt(s['relmse_path_all'], '.3g')} / {fmt(s['relmse_rpict_all'], '.3g')} |")
        lines.append("")
    commits = sorted({r["commit"] for r in rows})
    machines = sorted({r["machine"] for r in rows})
    lines.append(f"Commit(s): {', '.join(commits)}. Machine: {'; '.join(machines)}.")
    return "\n".join(lines)


def point_label(s: dict) -> str:
    if s["spp"] and s["method"] == "rod-path":
        return f"{s['spp']}"
    m = re.search(r"-aa (\S+) -ad (\S+)", s["setting"])
    return f"{m.group(1)}/{m.group(2)}" if m else ""


def draw_chart(summary: list[dict], scene: str, size: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ss = [s for s in summary if s["scene"] == scene and s["size"] == size]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), dpi=110)
    markers = {"rod-ic": "o", "rod-path": "s", "rpict": "^"}
    refs = {s["method"]: s for s in ss if s["method"] in REF_METHODS}
    for ax, metric, ref_name in ((axes[0], "relmse_path", "RoD path reference"),
                                 (axes[1], "relmse_rpict", "rpict HQ reference")):
        for method in METHODS:
            pts = [(s["seconds"], s[metric], s) for s in ss if s["method"] == method
                   and s["seconds"] > 0 and s[metric] > 0]
            if not pts:
                continue
            pts.sort(key=lambda p: p[0])
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=markers[method],
                    label=method)
            for x, y, s in pts:
                ax.annotate(point_label(s), (x, y), textcoords="offset points",
                            xytext=(4, 4), fontsize=7)
        # where the other reference lies, and the path reference's own noise
        other = refs.get("ref-rpict" if metric == "relmse_path" else "ref-path")
        if other and other[metric] > 0:
            ax.axhline(other[metric], ls="--", color="grey", lw=1,
                       label=f"{other['method']} ({other[metric]:.2g})")
        if metric == "relmse_path" and "ref-path" in refs and refs["ref-path"][metric] > 0:
            ax.axhline(refs["ref-path"][metric], ls=":", color="black", lw=1,
                       label=f"ref-path own noise ({refs['ref-path'][metric]:.2g})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds (median wall clock, 1 thread)")
        ax.set_ylabel(f"relMSE vs {ref_name} (no source pixels)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{scene} {size}×{size}: relMSE against time "
                 "(labels: -aa/-ad for ic and rpict, spp for path)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def fmt_row_value(v) -> str:
    """A CSV cell: floats with 6 significant digits, everything as text (as read back)."""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


# --- main ----------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="RoD ic vs rpict vs RoD path: error against time",
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--scenes", default=",".join(SCENES),
                   help=f"comma-separated, from {','.join(SCENES)} (default all)")
    p.add_argument("--size", type=int, default=256, help="pixels per side (default 256)")
    p.add_argument("--runs", type=int, default=3, help="runs per configuration (default 3)")
    p.add_argument("--settings", default=SETTINGS_DEFAULT,
                   help=f"-aa:-ad:-as list of the ic and rpict points (default {SETTINGS_DEFAULT})")
    p.add_argument("--spp", default=SPP_DEFAULT, help=f"rod-path spp list (default {SPP_DEFAULT})")
    p.add_argument("--ab", type=int,
                   help=f"-ab of every scene's points (default {AMBIENT_BOUNCES})")
    p.add_argument("--ic-spp", type=int, default=1,
                   help="rod-ic primary rays per pixel (default 1, as rpict -ps 1)")
    p.add_argument("--methods", default=",".join(METHODS),
                   help="which point methods to run (default all: rod-ic,rod-path,rpict)")
    p.add_argument("--skip-rpict", action="store_true",
                   help="no rpict points (the rpict reference is still made or reused)")
    p.add_argument("--reuse-refs", action="store_true",
                   help="use kept references whose hash matches instead of rendering them")
    p.add_argument("--chart-only", action="store_true",
                   help="render nothing: redraw charts and tables from the CSV")
    p.add_argument("--ref-spp", type=int, default=4096, help="spp of ref-path (default 4096)")
    p.add_argument("--path-pj", type=float, default=0.0,
                   help="-pj of ref-path and the rod-path points (default 0: pixel centres, "
                        "where rod-ic -pj 0 and rpict -pj 0 sample; 1: over the pixel)")
    p.add_argument("--ref-threads", type=int, default=1,
                   help="threads of ref-path (default 1; RoD's image is the same for any count)")
    p.add_argument("--rpict-ref-options", default=RPICT_REF_DEFAULT,
                   help=f"options of ref-rpict (default {RPICT_REF_DEFAULT!r})")
    p.add_argument("--rpict-ref-supersample", type=int, default=1,
                   help="ref-rpict at N x N rays per pixel, box-filtered (default 1)")
    p.add_argument("--expensive-seconds", type=float, default=60.0)
    p.add_argument("--config-budget", type=float, default=300.0)
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--rod-ic-options", default="",
                   help="more options for the rod-ic points only, e.g. "
                        "\"--ic-guards behind,leak,gradient,near\"; give such a run "
                        "its own --csv (rows are kept per scene, method and size)")
    p.add_argument("--rpict-seed-lib", type=Path, default=DEFAULT_RPICT_SEED_LIB,
                   help="LD_PRELOAD library that seeds rpict's run r with Radiance's seed + r "
                        "(built with the benchmarks; default %(default)s)")
    p.add_argument("--work", type=Path, default=RESULTS / "work",
                   help="images and kept references (not in git)")
    p.add_argument("--csv", type=Path, default=RESULTS / "ic_peers.csv")
    p.add_argument("--results", type=Path, default=RESULTS,
                   help="where ic_<scene>.png, ic_peers.md and the summary go")
    args = p.parse_args(argv)

    scene_names = [s.strip() for s in args.scenes.split(",") if s.strip()]
    unknown = [s for s in scene_names if s not in SCENES]
    if unknown:
        p.error(f"--scenes: unknown {', '.join(unknown)} (known: {', '.join(SCENES)})")
    args.settings = parse_settings(args.settings)
    args.spp = [int(x) for x in args.spp.split(",") if x.strip()]
    args.methods = {m.strip() for m in args.methods.split(",") if m.strip()}
    if args.skip_rpict:
        args.methods.discard("rpict")
    if args.ab is not None:
        for scene in SCENES.values():
            scene.ab = args.ab
            scene.lr = max(scene.lr, args.ab + 2)
    args.work = args.work.resolve()
    args.rod = args.rod.resolve()
    if "rpict" in args.methods and not args.rpict_seed_lib.is_file():
        print(f"warning: {args.rpict_seed_lib} not found (build the release preset): rpict's "
              "runs will repeat one image, so its error is one draw of its noise", flush=True)
        args.rpict_seed_lib = None
    elif args.rpict_seed_lib is not None:
        args.rpict_seed_lib = args.rpict_seed_lib.resolve()

    commit, machine = bench_env.git_commit(ROOT), machine_name()
    new_rows: list[dict] = []
    kept_rows = read_csv(args.csv)

    if not args.chart_only:
        if not (args.rod.is_file() and os.access(args.rod, os.X_OK)):
            print(f"{args.rod} not found: build the release preset first "
                  "(cmake --preset release && cmake --build --preset release)")
            return 1
        has_ic = rod_has_ic(args.rod)
        if not has_ic:
            print(f"rod-ic: skipped: `{args.rod} render --help` lists no `ic` for --method")
        args.work.mkdir(parents=True, exist_ok=True)
        ran = set()
        for name in scene_names:
            scene = SCENES[name]
            print(f"== {name} ({args.size} x {args.size}), commit {commit}, {machine}",
                  flush=True)
            rp = rpict_side(scene, args.work)
            env = radiance_env(rp)
            octree = args.work / f"ic_{name}.oct"
            with open(octree, "wb") as f:
                subprocess.run(["oconv", *rp.files], stdout=f, env=env, check=True,
                               cwd=str(rp.workdir))
            ref_path, meta_path = path_reference(scene, args, commit)
            ref_rpict, meta_rpict = rpict_reference(rp, args, octree, env)
            base = {"scene": name, "size": args.size, "commit": commit, "machine": machine}
            metrics = Metrics(ref_path, ref_rpict, source_mask(rp, args, octree, env))
            m_path, m_rpict = metrics.of(ref_path), metrics.of(ref_rpict)
            ref_rows = [
                {**base, **m_path, "method": "ref-path", "setting": "path -lr -1",
                 "spp": meta_path["settings"]["spp_each"] * 2, "run": 0, "seed": "1+2",
                 "seconds": f"{meta_path['seconds']:.4f}",
                 "cpu_seconds": f"{meta_path['cpu_seconds']:.4f}",
                 # its relmse_path column holds its own estimated noise (whole image)
                 "relmse_path": meta_path["noise_relmse"], "relmse_path_all": "",
                 "threads": meta_path["threads"],
                 "image": os.path.relpath(meta_path["image"], ROOT)},
                {**base, **m_rpict, "method": "ref-rpict",
                 "setting": " ".join(meta_rpict["settings"]["options"]), "spp": "",
                 "run": 0, "seed": "", "seconds": f"{meta_rpict['seconds']:.4f}",
                 "cpu_seconds": f"{meta_rpict['cpu_seconds']:.4f}", "threads": 1,
                 "image": os.path.relpath(meta_rpict["image"], ROOT)},
            ]
            ref_rows = [{k: fmt_row_value(v) for k, v in r.items()} for r in ref_rows]
            new_rows.extend(ref_rows)
            ran.update((name, str(args.size), m) for m in REF_METHODS)
            configs = scene_configs(args, scene, rp, has_ic, octree, env, args.runs)
            ran.update((name, str(args.size), c.method) for c in configs)
            kept = [r for r in kept_rows if (r["scene"], r["size"], r["method"]) not in ran]
            for r in range(args.runs):
                for c in configs:
                    if c.done >= c.max_runs:
                        continue
                    load1 = os.getloadavg()[0]
                    try:
                        out, wall, cpu, seed, stats = c.run_fn(r)
                    except RuntimeError as e:
                        print(f"  {c.method} {c.setting} spp {c.spp}: {e}\n  -> dropped",
                              flush=True)
                        c.max_runs = c.done
                        continue
                    image = im.read_image(out)
                    ic = stats.get("ic", {})
                    row = {**base, **metrics.of(image), "method": c.method,
                           "setting": c.setting, "spp": c.spp or "", "run": r, "seed": seed,
                           "seconds": f"{wall:.4f}", "cpu_seconds": f"{cpu:.4f}",
                           "records": ic.get("records_made", ""),
                           "hit_rate": ic.get("hit_rate", ""),
                           "threads": 1, "load1": f"{load1:.2f}",
                           "reported_seconds": stats.get("seconds_render", ""),
                           "image": os.path.relpath(out, ROOT)}
                    row = {k: fmt_row_value(v) for k, v in row.items()}
                    new_rows.append(row)
                    write_csv(args.csv, kept + new_rows)
                    c.done += 1
                    if c.done == 1 and wall > args.expensive_seconds:
                        c.max_runs = max(1, min(args.runs, int(args.config_budget // wall)))
                    print(f"  {c.method:8s} {c.setting[:52]:52s} spp {str(c.spp or '-'):>4s} "
                          f"run {r}: {wall:8.2f} s  relMSE path {row['relmse_path']} "
                          f"rpict {row['relmse_rpict']}", flush=True)
            kept_rows = kept
        rows = kept_rows + new_rows
        write_csv(args.csv, rows)
        print(f"wrote {args.csv} ({len(rows)} rows)")
    else:
        rows = kept_rows
    if not rows:
        print("no rows: nothing to summarise")
        return 0

    summary = summarize(rows)
    charts = sorted({(s["scene"], s["size"]) for s in summary})
    for scene, size in charts:
        # one chart per scene: the size of this run (or, with --chart-only, the largest)
        sizes = sorted({s2 for sc, s2 in charts if sc == scene}, key=int)
        if size != (str(args.size) if str(args.size) in sizes else sizes[-1]):
            continue
        chart = args.results / f"ic_{scene}.png"
        draw_chart(summary, scene, size, chart)
        print(f"wrote {chart}")
    text = summary_markdown(summary, rows)
    (args.results / "ic_peers.md").write_text(text + "\n")
    (args.results / "ic_peers_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
