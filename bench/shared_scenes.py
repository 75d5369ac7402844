#!/usr/bin/env python3
"""Every composition of ../shared/scenes rendered by RoD (`path`) and by Radiance's rpict.

For each composition of shared/scenes/README.md ("How to load and render each scene":
working directory, file order, RAYPATH=.:../../lib, Radiance's binaries on PATH for the
inline commands) this runs

  RoD    rod render --allow-commands FILES... -vf VIEW -x 200 -y 150 --method path
         --spp N -lr -1 --threads 2 --seed RUN -o X.exr --stats X.json
         at each --spp (default 4, 16, 64, 256);
  rpict  oconv FILES... > X.oct   (timed on its own, not counted in rpict's time), then
         rpict -t 3600 -vf VIEW -x 200 -y 150 SETTING X.oct > X.hdr
         at the README's setting and one higher-quality setting (RPICT_SETTINGS).

Scenes RoD cannot load yet (cabin: `instance`, women: `mesh`) are run once each: the
error line and exit status are recorded, and rpict is not run for them (the README gives
its times).

Each run is one row of bench/results/shared_scenes/runs.csv:
  renderer, scene, setting, spp, run, seed, threads, seconds, cpu_seconds,
  seconds_total, seconds_render, rays, rays_per_s, mean_luminance, exit_status,
  message, commit, machine
  seconds        wall clock of the whole process (RoD: parse, inline commands, Embree
                 build, render, EXR write; rpict: octree already built), from Python
  cpu_seconds    user + system CPU of that process (and its children)
  seconds_total  RoD's stats JSON (everything after process start-up); rpict: = seconds
  seconds_render RoD's stats JSON (the render loop only); rpict: empty
  rays           RoD: camera + shadow + bounce rays (stats JSON). rpict: the ray count of
                 its final `-t` report (Radiance's nrays: every ray traced, shadow and
                 ambient rays included)
  rays_per_s     RoD: rays / seconds_render (stats JSON, 2 threads). rpict: rays /
                 seconds (one thread)
  mean_luminance mean over all pixels of 0.265 R + 0.670 G + 0.065 B (linear radiance,
                 W sr^-1 m^-2, no exposure)
  oconv rows     renderer "oconv": its wall time, for the record
Runs go round-robin over the configurations (run 0 of everything, then run 1, ...), so
that a change in background load touches every configuration alike. A configuration
whose first run takes longer than --expensive-seconds gets only as many runs as fit in
--config-budget seconds (at least 1).

Pictures (bench/results/shared_scenes/<scene>_rod_vs_rpict.png): RoD at the highest spp
next to rpict at each setting, all multiplied by the same exposure: the one that brings
the log-average luminance of rpict's README-setting image to 0.18, the way the
shared/scenes preview-rpict-*.png were made (their exposure is reproduced to 0.3 % with
Rec. 709 weights in the log-average, see EXPOSURE_WEIGHTS), then clipped and sRGB-encoded.
A fourth panel maps log2(L_RoD / L_rpict) of the higher-quality rpict setting, on 5 x 5
pixel boxes to tame the path tracer's noise.

Usage (from the repository root; build the release preset first):
  bench/.venv/bin/python bench/shared_scenes.py            # everything (about an hour)
  ... --runs 3 --spp 4,16,64,256 --scenes office_night,office_day
  ... --chart-only      redraw the pictures and the markdown from the CSV and --work
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import os
import re
import resource
import shutil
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

ROOT = BENCH.parent
SHARED = (ROOT / ".." / "shared" / "scenes").resolve()
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"
RESULTS = BENCH / "results" / "shared_scenes"
DEFAULT_WORK = Path("/tmp/rod_shared_scenes")

COLUMNS = ["renderer", "scene", "setting", "spp", "run", "seed", "threads", "seconds",
           "cpu_seconds", "seconds_total", "seconds_render", "rays", "rays_per_s",
           "mean_luminance", "exit_status", "message", "commit", "machine"]

SPP_DEFAULT = [4, 16, 64, 256]
FULL_SETTING = "path -lr -1"
WIDTH, HEIGHT = 200, 150
ROD_THREADS = 2

# Weights of the log-average that sets the pictures' exposure. The shared previews
# (shared/scenes/*/preview-rpict-*.png) were made with Rec. 709 weights: with them the
# exposure computed from our rpict -ab 1 office render matches the preview's to 0.3 %;
# with Radiance's 0.265/0.670/0.065 it is 3 % off.
EXPOSURE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
LOG_AVERAGE_KEY = 0.18


@dataclass
class Scene:
    name: str
    workdir: Path           # relative to SHARED
    files: list[str]        # oconv / rod inputs in order ('!' = inline command)
    view: str               # relative to workdir
    raypath: str            # RAYPATH for rpict ('LIB' = pyradiance's lib folder)
    rpict: list[tuple[str, list[str]]]  # (label, options); the first is the README's
    matched_lr: list[int] = field(default_factory=list)  # RoD -lr N runs, N = rpict's -ab
    oconv_options: list[str] = field(default_factory=lambda: ["-f"])
    loads: bool = True      # False: RoD is expected to refuse it
    exposure: float | None = None  # pictures: None = log-average to 0.18, else this factor


# The higher setting for the office is -ab 2 with rpict's defaults (-aa .2 -ad 512 -as 128
# -ar 64): 85 s of CPU on this machine. -ab 2 -aa .1 -ad 1024 -as 256 was tried and
# stopped: it had done 11 % of the picture after 2.7 CPU minutes (20-odd CPU minutes, an
# hour of wall clock at the machine's load, per run).
OFFICE_RPICT = [
    ("-ab 1 (README)", ["-ab", "1"]),
    ("-ab 2", ["-ab", "2"]),
]

# spp of the bounce-limited RoD runs (-lr N, compared with rpict -ab N).
MATCHED_SPP = 64

SCENES = [
    Scene("cornell", Path("cornell"), ["cornell.rad"], "cornell.vf", ".:LIB",
          [("-ab 2 (README)", ["-ab", "2"]),
           ("-ab 8 -aa .1 -ad 1024 -as 512 -ar 128 -lw 1e-4 -ps 1 (README converged)",
            ["-ab", "8", "-aa", ".1", "-ad", "1024", "-as", "512", "-ar", "128",
             "-lw", "1e-4", "-ps", "1"])],
          matched_lr=[2], oconv_options=[], exposure=1.0),
    Scene("office_night", Path("office/obj/office"),
          ["model.b90", "desk", "misc", "window", "blinds", "lights", "lamp", "picture"],
          "../../office.vf", ".:../../lib", OFFICE_RPICT, matched_lr=[1, 2]),
    Scene("office_day", Path("office/obj/office"),
          ["!gensky 7 12 17 | xform -rx -90 -ry 90", "sky", "model.b90", "desk", "misc",
           "window", "blinds", "lamp", "picture"],
          "../../office.vf", ".:../../lib", OFFICE_RPICT, matched_lr=[1, 2]),
    Scene("cabin", Path("cabin/obj/cabin"),
          ["pattmats", "cabin", "bathroom", "furniture", "winpanes.rad", "mirrors.rad",
           "summerday", "landscape", "lights.off", "daywindows"],
          "vf/living2", ".:../../lib", [], oconv_options=["-f", "-r", "8192"], loads=False),
    Scene("women", Path("women/test/renders"),
          ["basic.mat", "chrome.mat", "diorama_walls.rad", "closed_end.rad", "front_cap.rad",
           "!xform -n plainclothes -s 1.5 -rx 90 -rz -80 -t 1 0 0 -a 9 -rz 40 -i 1 "
           "-t -5 2.5 0 ./woman.rad",
           "!xform -m chrome -n shiny -s 1.5 -rx 90 -rz -105 -t 1 0 0 -rz 20 -a 9 -rz 40 "
           "-i 1 -t -5 2.5 0 ./woman.rad",
           "rect_fixture.rad"],
          "inside.vf", ".:../../lib", [], loads=False),
]


# --- environment -------------------------------------------------------------------

def radiance_paths() -> tuple[Path, Path]:
    import pyradiance

    root = Path(pyradiance.__file__).resolve().parent
    return root / "bin", root / "lib"


def scene_env(scene: Scene) -> dict:
    bin_dir, lib_dir = radiance_paths()
    env = dict(os.environ)
    env["PATH"] = f"{bin_dir}:{env.get('PATH', '')}"
    env["RAYPATH"] = scene.raypath.replace("LIB", str(lib_dir))
    return env


def git_commit() -> str:
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                                "lib", "client", "CMakeLists.txt"],
                               capture_output=True, text=True).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (subprocess.CalledProcessError, FileNotFoundError):
        return "none"


def machine_name() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} x {model}"


def cpu_seconds_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd: list[str], cwd: Path, env: dict, stdout=subprocess.PIPE):
    """Run cmd at lowered priority; return (CompletedProcess, wall s, CPU s)."""
    c0, w0 = cpu_seconds_children(), time.perf_counter()
    proc = subprocess.run(["nice", "-n", "10", *cmd], cwd=str(cwd), env=env, stdout=stdout,
                          stderr=subprocess.PIPE)
    return proc, time.perf_counter() - w0, cpu_seconds_children() - c0


# --- runs ----------------------------------------------------------------------------

@dataclass
class Config:
    renderer: str
    scene: Scene
    setting: str
    spp: int | None
    run_fn: object  # callable(run) -> row dict
    max_runs: int
    done: int = 0


def rod_cmd(rod: Path, scene: Scene, spp: int, seed: int, out: Path, stats: Path,
            lr: int = -1) -> list[str]:
    return [str(rod), "render", "--allow-commands", *scene.files, "-vf", scene.view,
            "-x", str(WIDTH), "-y", str(HEIGHT), "--method", "path", "--spp", str(spp),
            "-lr", str(lr), "--threads", str(ROD_THREADS), "--seed", str(seed),
            "-o", str(out), "--stats", str(stats)]


def warnings_of(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("rod: warning:")]


def rod_runner(rod: Path, scene: Scene, spp: int, work: Path, warnings: dict, lr: int = -1):
    env = scene_env(scene)

    def run(i: int) -> dict:
        out = work / f"{scene.name}-rod-lr{lr}-{spp}spp-run{i}.exr"
        stats_path = work / f"{scene.name}-rod-lr{lr}-{spp}spp-run{i}.json"
        cmd = rod_cmd(rod, scene, spp, i, out, stats_path, lr)
        proc, wall, cpu = timed(cmd, SHARED / scene.workdir, env)
        stderr = proc.stderr.decode(errors="replace")
        if proc.returncode != 0:
            raise RuntimeError(f"rod failed ({proc.returncode}) in {scene.workdir}: "
                               f"{' '.join(cmd)}\n{stderr[-2000:]}")
        warnings.setdefault(scene.name, warnings_of(stderr))
        st = json.loads(stats_path.read_text())
        image = im.read_image(out)
        return {"seed": i, "threads": st["threads"], "seconds": wall, "cpu_seconds": cpu,
                "seconds_total": st["seconds_total"], "seconds_render": st["seconds_render"],
                "rays": st["rays"]["total"], "rays_per_s": st["rays_per_second"],
                "mean_luminance": float(im.luminance(image).mean()), "exit_status": 0,
                "message": f"{st['width']}x{st['height']}; {len(warnings_of(stderr))} warnings",
                "image": out}
    return run


RPICT_REPORT = re.compile(r"rpict: (\d+) rays, ([0-9.]+)% after")


def rpict_runner(scene: Scene, octree: Path, options: list[str], index: int, work: Path):
    env = scene_env(scene)

    def run(i: int) -> dict:
        out = work / f"{scene.name}-rpict-{index}-run{i}.hdr"
        cmd = ["rpict", "-t", "3600", "-vf", scene.view, "-x", str(WIDTH), "-y", str(HEIGHT),
               *options, str(octree)]
        with open(out, "wb") as f:
            proc, wall, cpu = timed(cmd, SHARED / scene.workdir, env, stdout=f)
        stderr = proc.stderr.decode(errors="replace")
        if proc.returncode != 0:
            raise RuntimeError(f"rpict failed ({proc.returncode}): {' '.join(cmd)}\n"
                               f"{stderr[-2000:]}")
        reports = [m for m in RPICT_REPORT.finditer(stderr) if float(m.group(2)) >= 100.0]
        rays = int(reports[-1].group(1)) if reports else None
        image = im.read_image(out)
        h, w = image.shape[:2]
        return {"seed": "", "threads": 1, "seconds": wall, "cpu_seconds": cpu,
                "seconds_total": wall, "seconds_render": "", "rays": rays if rays else "",
                "rays_per_s": rays / wall if rays else "",
                "mean_luminance": float(im.luminance(image).mean()), "exit_status": 0,
                "message": f"{w}x{h}", "image": out}
    return run


def build_octree(scene: Scene, work: Path) -> tuple[Path, float, float]:
    octree = work / f"{scene.name}.oct"
    with open(octree, "wb") as f:
        proc, wall, cpu = timed(["oconv", *scene.oconv_options, *scene.files],
                                SHARED / scene.workdir, scene_env(scene), stdout=f)
    if proc.returncode != 0:
        raise RuntimeError(f"oconv failed for {scene.name}: {proc.stderr.decode()[-2000:]}")
    return octree, wall, cpu


def refused_run(rod: Path, scene: Scene, work: Path) -> dict:
    """A scene RoD does not load yet: its one-line error and exit status."""
    out, stats = work / f"{scene.name}-rod.exr", work / f"{scene.name}-rod.json"
    cmd = rod_cmd(rod, scene, 4, 0, out, stats)
    proc, wall, cpu = timed(cmd, SHARED / scene.workdir, scene_env(scene))
    lines = proc.stderr.decode(errors="replace").strip().splitlines()
    errors = [ln for ln in lines if ln.startswith("rod: error:")]
    return {"seed": 0, "threads": ROD_THREADS, "seconds": wall, "cpu_seconds": cpu,
            "exit_status": proc.returncode,
            "message": errors[-1] if errors else (lines[-1] if lines else ""),
            "stderr_lines": len(lines), "wrote_image": out.exists()}


# --- CSV and summary -----------------------------------------------------------------

def fmt_cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: fmt_cell(r.get(k, "")) for k in COLUMNS})


def read_csv(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def median(values) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def summarize(rows: list[dict]) -> dict[str, list[dict]]:
    """Per scene: one entry per (renderer, setting, spp) with medians and the run count."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["renderer"] in ("rod", "rpict") and r["exit_status"] == "0":
            groups.setdefault((r["scene"], r["renderer"], r["setting"], r["spp"]), []).append(r)
    out: dict[str, list[dict]] = {}
    for (scene, renderer, setting, spp), rs in groups.items():
        s = {"renderer": renderer, "setting": setting, "spp": spp, "runs": len(rs)}
        for k in ("seconds", "cpu_seconds", "seconds_total", "seconds_render", "rays",
                  "rays_per_s", "mean_luminance"):
            s[k] = median([num(r[k]) for r in rs])
        s["seconds_min"] = min(num(r["seconds"]) for r in rs)
        s["seconds_max"] = max(num(r["seconds"]) for r in rs)
        out.setdefault(scene, []).append(s)
    for ss in out.values():
        ss.sort(key=lambda s: (s["renderer"] != "rod", s["setting"] != FULL_SETTING,
                               s["setting"], num(s["spp"]) if s["spp"] else 0, s["seconds"]))
    return out


def f(x, spec) -> str:
    return "–" if x != x else format(x, spec)


def rays_text(x) -> str:
    return "–" if x != x else f"{x / 1e6:.2f} M"


def summary_markdown(summary: dict[str, list[dict]], rows: list[dict], refused: list[dict],
                     warnings: dict, luminance: dict, pictures: dict, oconv: dict,
                     md_dir: Path) -> str:
    commits = sorted({r["commit"] for r in rows})
    machines = sorted({r["machine"] for r in rows})
    dates = sorted({r.get("date", "") for r in rows} - {""})
    L = []
    L.append("### Every shared scene: RoD `path` and rpict (`bench/shared_scenes.py`)")
    L.append("")
    L.append(f"Machine: {'; '.join(machines)}, shared with other work (load average 5–8 "
             "on 2 cores during these runs), every process under `nice`, one render at a "
             f"time. Commit {', '.join(commits)} (`-dirty`: the working tree under `lib/` "
             f"or `client/` had uncommitted changes when `rod` was built). "
             f"Date: {', '.join(dates) or dt.date.today().isoformat()}. "
             "Raw rows: [`runs.csv`](results/shared_scenes/runs.csv).")
    L.append("")
    L.append(f"Every composition as `shared/scenes/README.md` loads it (working directory, "
             f"file order, `RAYPATH=.:../../lib`, pyradiance's binaries on `PATH`), "
             f"`-x {WIDTH} -y {HEIGHT}` (both renderers shrink it to keep square pixels). "
             f"RoD: `rod render --allow-commands FILES -vf VIEW -x {WIDTH} -y {HEIGHT} "
             f"--method path --spp N -lr -1 --threads {ROD_THREADS} --seed RUN`. "
             "rpict: single-threaded, on an octree built beforehand by `oconv` (not timed "
             "with it: " + ", ".join(f"{k} {v:.2f} s" for k, v in oconv.items()) + ").")
    L.append("")
    L.append("Columns: **wall s** is the median wall clock of the whole process (RoD: "
             "scene parse with its inline commands, Embree build, render, EXR write); "
             "**CPU s** its user+system CPU; **render s** RoD's render loop alone (stats "
             "JSON); **rays/s** RoD: all rays (camera+shadow+bounce) / render s over 2 "
             "threads, rpict: the rays of its final `-t` report (every ray, shadow and "
             "ambient included) / wall s on 1 thread. **× rpict** columns: RoD wall s / "
             "rpict wall s at each rpict setting. With a busy machine, wall times move by "
             "tens of percent from run to run (min–max given); CPU seconds move much less.")
    L.append("")
    for scene, ss in summary.items():
        rp = [s for s in ss if s["renderer"] == "rpict"]
        head = ("| renderer | setting | spp | runs | wall s (median) | min–max | CPU s | "
                "render s | rays | rays/s | mean L |")
        sep = "|---|---|---|---|---|---|---|---|---|---|---|"
        for k, s in enumerate(rp):
            head += f" × rpict `{s['setting'].split(' (')[0]}` wall / CPU |"
            sep += "---|"
        L.append(f"**{scene}**")
        L.append("")
        L.append(head)
        L.append(sep)
        for s in ss:
            line = (f"| {s['renderer']} | `{s['setting']}` | {s['spp'] or '–'} | {s['runs']} | "
                    f"{f(s['seconds'], '.2f')} | {f(s['seconds_min'], '.1f')}–"
                    f"{f(s['seconds_max'], '.1f')} | {f(s['cpu_seconds'], '.2f')} | "
                    f"{f(s['seconds_render'], '.2f')} | {rays_text(s['rays'])} | "
                    f"{f(s['rays_per_s'] / 1e6, '.2f')} M | {f(s['mean_luminance'], '.4g')} |")
            for r in rp:
                line += (f" {f(s['seconds'] / r['seconds'], '.3g')} / "
                         f"{f(s['cpu_seconds'] / r['cpu_seconds'], '.3g')} |")
            L.append(line)
        L.append("")
        if scene in warnings and warnings[scene]:
            L.append(f"RoD's warnings for {scene} (one per pattern/texture type; the "
                     "material underneath is used):")
            L.append("")
            for w in warnings[scene]:
                L.append(f"    {w}")
            L.append("")
    if refused:
        L.append("Scenes RoD does not load yet (`rod render` as above, any spp):")
        L.append("")
        L.append("| scene | exit status | the one line on stderr |")
        L.append("|---|---|---|")
        for r in refused:
            L.append(f"| {r['scene']} | {r['exit_status']} | `{r['message']}` |")
        L.append("")
    if luminance:
        L.append("Mean luminance (0.265 R + 0.670 G + 0.065 B over all pixels, linear "
                 "radiance; median over the runs) of RoD at the highest spp, and of RoD "
                 "limited to as many reflections as rpict's `-ab` (`-lr N` against `-ab N`: "
                 "direct light plus N diffuse bounces, but RoD's `-lr` also counts specular "
                 "ones), against rpict:")
        L.append("")
        L.append("| scene | RoD setting | spp | RoD mean L | rpict setting | rpict mean L | "
                 "RoD / rpict |")
        L.append("|---|---|---|---|---|---|---|")
        for scene, entries in luminance.items():
            for e in entries:
                L.append(f"| {scene} | `{e['rod_setting']}` | {e['rod_spp']} | {e['rod']:.4g} | "
                         f"`{e['setting']}` | {e['rpict']:.4g} | **{e['ratio']:.3f}** |")
        L.append("")
    for scene, png in pictures.items():
        rel = os.path.relpath(png, md_dir)
        L.append(f"![{scene}: RoD against rpict]({rel})")
        L.append("")
    return "\n".join(L)


# --- pictures ------------------------------------------------------------------------

def log_average_exposure(image: np.ndarray) -> float:
    lum = image.astype(np.float64) @ EXPOSURE_WEIGHTS
    return LOG_AVERAGE_KEY / float(np.exp(np.mean(np.log(np.maximum(lum, 1e-10)))))


def box_mean(x: np.ndarray, k: int) -> np.ndarray:
    h, w = (x.shape[0] // k) * k, (x.shape[1] // k) * k
    return x[:h, :w].reshape(h // k, k, w // k, k).mean(axis=(1, 3))


def draw_comparison(scene: str, rod_image: np.ndarray, rod_label: str,
                    rpict_images: list[tuple[str, np.ndarray]], path: Path,
                    fixed_exposure: float | None) -> None:
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if fixed_exposure is None:
        exposure = log_average_exposure(rpict_images[0][1])
        how = (f"log-average of {rpict_images[0][0].split(' (')[0]} → 0.18, as the shared "
               "previews")
    else:
        exposure, how = fixed_exposure, "as the shared cornell PNGs"
    panels = [(rod_label, rod_image)] + rpict_images
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.4), dpi=110)
    axes = axes.ravel()
    for ax, (label, image) in zip(axes, panels):
        ax.imshow(im.to_srgb(image, exposure), interpolation="nearest")
        ax.set_title(f"{textwrap.fill(label, 48)}\nmean L {im.luminance(image).mean():.4g}",
                     fontsize=9)
        ax.axis("off")
    ax = axes[len(panels)]
    k = 5
    a = box_mean(im.luminance(rod_image), k)
    b = box_mean(im.luminance(rpict_images[-1][1]), k)
    ratio = np.log2(np.maximum(a, 1e-9) / np.maximum(b, 1e-9))
    shown = ax.imshow(ratio, cmap="RdBu_r", vmin=-2, vmax=2, interpolation="nearest")
    ref = rpict_images[-1][0].split(" (")[0]
    ax.set_title(textwrap.fill(f"log2(L RoD / L {ref}) on {k}x{k} px boxes", 48)
                 + "\nred: RoD brighter, blue: RoD darker", fontsize=9)
    ax.axis("off")
    fig.colorbar(shown, ax=ax, fraction=0.035)
    for ax in axes[len(panels) + 1:]:
        ax.axis("off")
    fig.suptitle(f"{scene}: the same exposure ×{exposure:.3g} for all ({how}), clipped, sRGB",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


# --- main ----------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="RoD path and rpict on every shared scene",
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--scenes", help="comma-separated subset of "
                   + ",".join(s.name for s in SCENES))
    p.add_argument("--spp", help="comma-separated spp list (default 4,16,64,256)")
    p.add_argument("--runs", type=int, default=3, help="runs per configuration (default 3)")
    p.add_argument("--expensive-seconds", type=float, default=200.0,
                   help="a configuration whose first run is slower gets fewer runs")
    p.add_argument("--config-budget", type=float, default=600.0,
                   help="seconds an expensive configuration may take in all (>= 1 run)")
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--work", type=Path, default=DEFAULT_WORK,
                   help="rendered images, octrees and stats JSON (outside git)")
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--markdown", type=Path, default=BENCH / "results" / "shared_scenes.md")
    p.add_argument("--chart-only", action="store_true",
                   help="render nothing: redraw from the CSV and the images in --work")
    args = p.parse_args(argv)

    scenes = SCENES
    if args.scenes:
        wanted = args.scenes.split(",")
        scenes = [s for s in SCENES if s.name in wanted]
    spp_list = [int(x) for x in args.spp.split(",")] if args.spp else SPP_DEFAULT
    csv_path = args.results / "runs.csv"
    extra_path = args.results / "summary.json"
    args.work.mkdir(parents=True, exist_ok=True)
    commit, machine = git_commit(), machine_name()
    today = dt.date.today().isoformat()

    if args.chart_only:
        rows = read_csv(csv_path)
        extra = json.loads(extra_path.read_text())
    else:
        if not args.rod.exists():
            print(f"{args.rod} not found: build the release preset first", file=sys.stderr)
            return 1
        # A private copy, so that a rebuild of the release tree by someone else cannot
        # swap the binary between runs.
        rod = args.work / "rod"
        shutil.copy2(args.rod, rod)
        rows: list[dict] = []
        warnings: dict[str, list[str]] = {}
        refused: list[dict] = []
        oconv: dict[str, float] = {}
        configs: list[Config] = []
        base = {"commit": commit, "machine": machine}
        for scene in scenes:
            if not scene.loads:
                r = refused_run(rod, scene, args.work)
                row = {**base, "renderer": "rod", "scene": scene.name,
                       "setting": "path -lr -1", "spp": 4, "run": 0, **r}
                rows.append(row)
                refused.append({"scene": scene.name, **r})
                print(f"{scene.name}: rod exit {r['exit_status']}: {r['message']}", flush=True)
                continue
            for spp in spp_list:
                configs.append(Config("rod", scene, "path -lr -1", spp,
                                      rod_runner(rod, scene, spp, args.work, warnings),
                                      args.runs))
            for lr in scene.matched_lr:
                configs.append(Config("rod", scene, f"path -lr {lr}", MATCHED_SPP,
                                      rod_runner(rod, scene, MATCHED_SPP, args.work, warnings,
                                                 lr), args.runs))
            if scene.rpict:
                octree, wall, cpu = build_octree(scene, args.work)
                oconv[scene.name] = wall
                rows.append({**base, "renderer": "oconv", "scene": scene.name,
                             "setting": " ".join(scene.oconv_options), "run": 0,
                             "threads": 1, "seconds": wall, "cpu_seconds": cpu,
                             "exit_status": 0, "message": str(octree.name)})
                for k, (label, opts) in enumerate(scene.rpict):
                    configs.append(Config("rpict", scene, label, None,
                                          rpict_runner(scene, octree, opts, k, args.work),
                                          args.runs))
        print(f"{len(configs)} configurations, up to {args.runs} runs each; commit {commit}; "
              f"{machine}", flush=True)
        images: dict[tuple, str] = {}
        for run in range(args.runs):
            for c in configs:
                if c.done >= c.max_runs:
                    continue
                r = c.run_fn(run)
                image = r.pop("image")
                images[(c.scene.name, c.renderer, c.setting, c.spp)] = str(image)
                rows.append({**base, "renderer": c.renderer, "scene": c.scene.name,
                             "setting": c.setting, "spp": c.spp or "", "run": run, **r})
                c.done += 1
                if c.done == 1 and r["seconds"] > args.expensive_seconds:
                    c.max_runs = max(1, min(args.runs, int(args.config_budget // r["seconds"])))
                rps = r["rays_per_s"]
                print(f"{c.scene.name:12s} {c.renderer:5s} {c.setting[:34]:34s} "
                      f"spp {str(c.spp or '-'):>4s} run {run}: {r['seconds']:7.2f} s wall, "
                      f"{r['cpu_seconds']:7.2f} s CPU, "
                      f"{(rps / 1e6 if rps else float('nan')):6.2f} M rays/s, "
                      f"mean L {r['mean_luminance']:.4g}", flush=True)
        write_csv(csv_path, rows)
        # The last run's image of each configuration, for the pictures.
        extra = {"date": today, "warnings": warnings, "refused": refused, "oconv": oconv,
                 "images": [[*k[:3], str(k[3] or ""), v] for k, v in images.items()]}
        extra_path.write_text(json.dumps(extra, indent=2) + "\n")
        rows = read_csv(csv_path)
        print(f"wrote {csv_path} ({len(rows)} rows)")

    for r in rows:
        r["date"] = extra.get("date", today)
    summary = summarize(rows)
    images = {tuple(e[:4]): e[4] for e in extra["images"]}
    luminance: dict[str, list[dict]] = {}
    pictures: dict[str, Path] = {}
    for scene in SCENES:
        ss = summary.get(scene.name)
        if not ss or not scene.rpict:
            continue
        rod_runs = [s for s in ss if s["renderer"] == "rod"]
        rp_runs = [s for s in ss if s["renderer"] == "rpict"]
        if not rod_runs or not rp_runs:
            continue
        full = [s for s in rod_runs if s["setting"] == FULL_SETTING]
        if not full:
            continue
        top = max(full, key=lambda s: num(s["spp"]))
        for s in rp_runs:
            ab = re.search(r"-ab (\d+)", s["setting"])
            matched = [r for r in rod_runs
                       if ab and r["setting"] == f"path -lr {ab.group(1)}"]
            for r in [top] + matched:
                luminance.setdefault(scene.name, []).append(
                    {"rod_setting": r["setting"], "rod_spp": r["spp"], "rod": r["mean_luminance"],
                     "setting": s["setting"], "rpict": s["mean_luminance"],
                     "ratio": r["mean_luminance"] / s["mean_luminance"]})
        key = (scene.name, "rod", top["setting"], top["spp"])
        if key not in images or not Path(images[key]).exists():
            continue
        rod_image = im.read_image(images[key])
        rp_images = []
        for label, _ in scene.rpict:
            k = (scene.name, "rpict", label, "")
            if k in images and Path(images[k]).exists():
                rp_images.append((f"rpict {label}", im.read_image(images[k])))
        if not rp_images:
            continue
        png = args.results / f"{scene.name}_rod_vs_rpict.png"
        draw_comparison(scene.name, rod_image, f"RoD path -lr -1, {top['spp']} spp", rp_images,
                        png, scene.exposure)
        pictures[scene.name] = png
        print(f"wrote {png}")

    text = summary_markdown(summary, rows, extra["refused"], extra["warnings"], luminance,
                            pictures, extra["oconv"], BENCH)
    args.markdown.write_text(text + "\n")
    print(f"wrote {args.markdown}")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
