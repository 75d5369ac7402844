#!/usr/bin/env python3
"""Every composition of ../shared/scenes rendered by RoD (`path`) and by Radiance's rpict.

For each composition of shared/scenes/README.md ("How to load and render each scene":
working directory, file order, RAYPATH=.:../../lib, Radiance's binaries on PATH for the
inline commands) this runs

  rod    rod render --allow-commands FILES... -vf VIEW -x 200 -y 150 --method path
         --spp N -lr -1 --threads 2 --seed RUN -o X.exr --stats X.json
         at each --spp (default 4, 16, 64, 256), and at 64 spp with -lr N for each
         rpict -ab N below (same number of bounces);
  rpict  oconv FILES... > X.oct   (timed on its own, not counted in rpict's time), then
         rpict -t 3600 -vf VIEW -x 200 -y 150 SETTING X.oct > X.hdr
         at the README's setting and one higher setting (Scene.rpict);
  rpict-neutral  (office only) rpict as above on a copy of the scene in --work in which
         every pattern and texture (brightfunc, colorpict, brighttext, texfunc; gensky's
         skyfunc too) is replaced by a neutral one (factor 1, no normal perturbation):
         the scene as RoD reads it today, so that RoD's remaining differences are its own.

Scenes RoD cannot load yet (cabin: `instance`, women: `mesh`) are run once each: the
error line and exit status are recorded, and rpict is not run for them (the README gives
its times).

Each run is one row of bench/results/shared_scenes/runs.csv:
  renderer, scene, setting, spp, run, seed, threads, seconds, cpu_seconds,
  seconds_total, seconds_render, rays, rays_per_s, mean_luminance, exit_status,
  message, commit, machine, date, load1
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
  load1          the machine's 1-minute load average just before the run
  oconv rows     renderer "oconv" / "oconv-neutral": its wall time, for the record
Runs go round-robin over the configurations (run 0 of everything, then run 1, ...), so
that a change in background load touches every configuration alike. A configuration
whose first run takes longer than --expensive-seconds gets only as many runs as fit in
--config-budget seconds (at least 1). rpict-neutral runs once (--neutral-runs): it is
there for its image, not its time.

Pictures (bench/results/shared_scenes/<scene>_rod_vs_rpict.png): RoD at the highest spp
next to rpict at each setting (and rpict-neutral), all multiplied by the same exposure:
the one that brings the log-average luminance of rpict's README-setting image to 0.18,
the way the shared/scenes preview-rpict-*.png were made (their exposure is reproduced to
0.3 % with Rec. 709 weights in the log-average, see EXPOSURE_WEIGHTS), then clipped and
sRGB-encoded (cornell: exposure 1, as its shared PNGs). The last panels map
log2(L_RoD / L_rpict) on 5 x 5 pixel boxes, to tame the path tracer's noise.

The markdown (bench/results/shared_scenes.md, to be merged into bench/README.md, so its
links are relative to bench/) is generated; the hand-written findings in
bench/results/shared_scenes/findings.md, if present, are appended to it.

Usage (from the repository root; build the release preset first):
  bench/.venv/bin/python bench/shared_scenes.py            # everything (about 80 min)
  ... --runs 3 --spp 4,16,64,256 --scenes office_night,office_day
  ... --renderers rpict-neutral   run only these; keep the CSV's rows of the others
  ... --chart-only                redraw the pictures and the markdown from the CSV,
                                  results/shared_scenes/summary.json and --work
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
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
import bench_env  # noqa: E402

ROOT = BENCH.parent
SHARED = (ROOT / ".." / "shared" / "scenes").resolve()
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"
RESULTS = BENCH / "results" / "shared_scenes"
DEFAULT_WORK = Path("/tmp/rod_shared_scenes")

COLUMNS = ["renderer", "scene", "setting", "spp", "run", "seed", "threads", "seconds",
           "cpu_seconds", "seconds_total", "seconds_render", "rays", "rays_per_s",
           "mean_luminance", "exit_status", "message", "commit", "machine", "date", "load1"]
RENDERERS = ["rod", "rpict", "rpict-neutral"]

SPP_DEFAULT = [4, 16, 64, 256]
FULL_SETTING = "path -lr -1"
MATCHED_SPP = 64          # spp of the bounce-limited RoD runs (-lr N against rpict -ab N)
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
    workdir: Path           # relative to root
    files: list[str]        # oconv / rod inputs in order ('!' = inline command)
    view: str               # relative to workdir
    raypath: str            # RAYPATH for rpict ('LIB' = pyradiance's lib folder)
    rpict: list[tuple[str, list[str]]]  # (label, options); the first is the README's
    matched_lr: list[int] = field(default_factory=list)  # RoD -lr N runs, N = rpict's -ab
    oconv_options: list[str] = field(default_factory=lambda: ["-f"])
    loads: bool = True      # False: RoD is expected to refuse it
    exposure: float | None = None  # pictures: None = log-average to 0.18, else this factor
    neutral_control: bool = False  # also run rpict on a pattern-free copy
    # Luminance above which a pixel of the rpict image sees a light source (then also
    # compared without those pixels, dilated by one pixel); None: not done.
    emitter_luminance: float | None = None
    root: Path = SHARED


# The higher setting for the office is -ab 2 with rpict's defaults (-aa .2 -ad 512 -as 128
# -ar 64): 85 s of CPU on this machine. -ab 2 -aa .1 -ad 1024 -as 256 was tried and
# stopped: it had done 11 % of the picture after 2.7 CPU minutes (20-odd CPU minutes, an
# hour of wall clock at the machine's load, per run).
OFFICE_RPICT = [
    ("-ab 1 (README)", ["-ab", "1"]),
    ("-ab 2", ["-ab", "2"]),
]

SCENES = [
    Scene("cornell", Path("cornell"), ["cornell.rad"], "cornell.vf", ".:LIB",
          [("-ab 2 (README)", ["-ab", "2"]),
           ("-ab 8 -aa .1 -ad 1024 -as 512 -ar 128 -lw 1e-4 -ps 1 (README converged)",
            ["-ab", "8", "-aa", ".1", "-ad", "1024", "-as", "512", "-ar", "128",
             "-lw", "1e-4", "-ps", "1"])],
          matched_lr=[2], oconv_options=[], exposure=1.0, emitter_luminance=3.0),
    Scene("office_night", Path("office/obj/office"),
          ["model.b90", "desk", "misc", "window", "blinds", "lights", "lamp", "picture"],
          "../../office.vf", ".:../../lib", OFFICE_RPICT, matched_lr=[1, 2],
          neutral_control=True),
    Scene("office_day", Path("office/obj/office"),
          ["!gensky 7 12 17 | xform -rx -90 -ry 90", "sky", "model.b90", "desk", "misc",
           "window", "blinds", "lamp", "picture"],
          "../../office.vf", ".:../../lib", OFFICE_RPICT, matched_lr=[1, 2],
          neutral_control=True),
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
    return bench_env.git_commit(ROOT)


def machine_name() -> str:
    m = bench_env.machine()
    return f"{m['nproc']} x {m['cpu']}"


def cpu_seconds_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd: list[str], cwd: Path, env: dict, stdout=subprocess.PIPE):
    """Run cmd at lowered priority; return (CompletedProcess, wall s, CPU s)."""
    c0, w0 = cpu_seconds_children(), time.perf_counter()
    proc = subprocess.run(["nice", "-n", "10", *cmd], cwd=str(cwd), env=env, stdout=stdout,
                          stderr=subprocess.PIPE)
    return proc, time.perf_counter() - w0, cpu_seconds_children() - c0


# --- the pattern-free copy (rpict-neutral) ----------------------------------------------

PATTERN_TYPES = {"brightfunc", "colorfunc", "brightdata", "colordata", "colorpict",
                 "brighttext", "colortext"}
TEXTURE_TYPES = {"texfunc", "texdata"}
MIXTURE_TYPES = {"mixfunc", "mixdata", "mixpict", "mixtext"}
NEUTRAL_CAL = "{ shared_scenes.py: neutral pattern and texture }\none = 1;\nzero = 0;\n"
# The patterns and textures RoD does not evaluate (it ignores them with a warning): what
# ic_peers.py makes neutral for rpict. RoD evaluates brightfunc, colorfunc, brightdata,
# colorpict and texfunc since 2026-12-24, colordata and texdata since 2026-12-25 (stop 27),
# brighttext and colortext since stop 28: none of these types is left.
UNEVALUATED_TYPES: set[str] = set()
_TYPE_WORD = re.compile(r"(?<!\S)(" + "|".join(sorted(PATTERN_TYPES | TEXTURE_TYPES
                                                      | MIXTURE_TYPES)) + r")(?!\S)")


def _items(text: str) -> list[tuple[str, str]]:
    """Radiance scene text as ("cmd", line) and ("word", word) items, comments dropped."""
    items, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("!"):
            cmd = line
            while cmd.endswith("\\") and i + 1 < len(lines):
                i += 1
                cmd += "\n" + lines[i]
            items.append(("cmd", cmd))
        else:
            for w in re.findall(r'"[^"]*"|\S+', line):
                if w.startswith("#"):
                    break
                items.append(("word", w))
        i += 1
    return items


def neutralize_text(text: str, where: str,
                    types: set[str] | None = None) -> tuple[str, int]:
    """Replace every pattern by `brightfunc one` and every texture by a zero texfunc
    (only those of `types`, when given), keeping each one's modifier and name; everything
    else is re-emitted as it was."""
    items, out, k, count = _items(text), [], 0, 0

    def word() -> str:
        nonlocal k
        if k >= len(items) or items[k][0] != "word":
            raise ValueError(f"{where}: primitive cut short near item {k}")
        k += 1
        return items[k - 1][1]

    while k < len(items):
        if items[k][0] == "cmd":
            out.append(items[k][1])
            k += 1
            continue
        mod, typ, name = word(), word(), word()
        if typ == "alias":
            out.append(f"{mod} alias {name} {word()}")
            continue
        lists = []
        for _ in range(3):
            n = int(word())
            lists.append([word() for _ in range(n)])
        if typ in MIXTURE_TYPES:
            raise ValueError(f"{where}: {typ} {name!r}: mixtures are not neutralized")
        if types is not None and typ not in types:
            body = "\n".join(f"{len(a)} {' '.join(a)}".rstrip() for a in lists)
            out.append(f"{mod} {typ} {name}\n{body}")
        elif typ in PATTERN_TYPES:
            out.append(f"{mod} brightfunc {name}\n2 one neutral.cal\n0\n0")
            count += 1
        elif typ in TEXTURE_TYPES:
            out.append(f"{mod} texfunc {name}\n4 zero zero zero neutral.cal\n0\n0")
            count += 1
        else:
            body = "\n".join(f"{len(a)} {' '.join(a)}".rstrip() for a in lists)
            out.append(f"{mod} {typ} {name}\n{body}")
    return "\n\n".join(out) + "\n", count


def make_neutral_copy(scene: Scene, work: Path,
                      types: set[str] | None = None) -> tuple[Scene, int]:
    """A copy of the scene's top folder under work/neutral/<scene>/ with every pattern
    and texture neutral (only those of `types`, when given: then under
    work/neutral/<scene>-partial/); inline commands on the command line are run and saved
    as files."""
    top = scene.workdir.parts[0]
    dest = work / "neutral" / (scene.name if types is None else f"{scene.name}-partial")
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(SHARED / top, dest / top)
    wd = dest / scene.workdir
    (wd / "neutral.cal").write_text(NEUTRAL_CAL)
    count = 0
    for path in sorted(p for p in wd.iterdir() if p.is_file()):
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        if _TYPE_WORD.search(text):
            new, n = neutralize_text(text, path.name, types)
            path.write_text(new)
            count += n
    files = []
    for k, arg in enumerate(scene.files):
        if not arg.startswith("!"):
            files.append(arg)
            continue
        proc = subprocess.run(["/bin/sh", "-c", arg[1:]], cwd=str(wd), env=scene_env(scene),
                              capture_output=True, check=True)
        new, n = neutralize_text(proc.stdout.decode(), arg, types)
        name = f"inline-{k}.rad"
        (wd / name).write_text(f"# {arg}\n{new}")
        files.append(name)
        count += n
    return dataclasses.replace(scene, root=dest, files=files), count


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
        proc, wall, cpu = timed(cmd, scene.root / scene.workdir, env)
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


def rpict_runner(scene: Scene, octree: Path, options: list[str], tag: str, work: Path):
    env = scene_env(scene)

    def run(i: int) -> dict:
        out = work / f"{scene.name}-{tag}-run{i}.hdr"
        cmd = ["rpict", "-t", "3600", "-vf", scene.view, "-x", str(WIDTH), "-y", str(HEIGHT),
               *options, str(octree)]
        with open(out, "wb") as f:
            proc, wall, cpu = timed(cmd, scene.root / scene.workdir, env, stdout=f)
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


def build_octree(scene: Scene, octree: Path) -> tuple[float, float]:
    with open(octree, "wb") as f:
        proc, wall, cpu = timed(["oconv", *scene.oconv_options, *scene.files],
                                scene.root / scene.workdir, scene_env(scene), stdout=f)
    if proc.returncode != 0:
        raise RuntimeError(f"oconv failed for {scene.name}: {proc.stderr.decode()[-2000:]}")
    return wall, cpu


def refused_run(rod: Path, scene: Scene, work: Path) -> dict:
    """A scene RoD does not load yet: its one-line error and exit status."""
    out, stats = work / f"{scene.name}-rod.exr", work / f"{scene.name}-rod.json"
    cmd = rod_cmd(rod, scene, 4, 0, out, stats)
    proc, wall, cpu = timed(cmd, scene.root / scene.workdir, scene_env(scene))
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
        if r["renderer"] in RENDERERS and r["exit_status"] == "0":
            groups.setdefault((r["scene"], r["renderer"], r["setting"], r["spp"]), []).append(r)
    out: dict[str, list[dict]] = {}
    for (scene, renderer, setting, spp), rs in groups.items():
        s = {"renderer": renderer, "setting": setting, "spp": spp, "runs": len(rs)}
        for k in ("seconds", "cpu_seconds", "seconds_total", "seconds_render", "rays",
                  "rays_per_s", "mean_luminance"):
            s[k] = median([num(r[k]) for r in rs])
        s["rays_per_cpu_s"] = median([num(r["rays"]) / num(r["cpu_seconds"]) for r in rs])
        s["seconds_min"] = min(num(r["seconds"]) for r in rs)
        s["seconds_max"] = max(num(r["seconds"]) for r in rs)
        out.setdefault(scene, []).append(s)
    order = {name: k for k, name in enumerate(RENDERERS)}
    for ss in out.values():
        ss.sort(key=lambda s: (order[s["renderer"]], s["setting"] != FULL_SETTING,
                               s["setting"], num(s["spp"]) if s["spp"] else 0, s["seconds"]))
    return out


def f(x, spec) -> str:
    return "–" if x != x else format(x, spec)


def rays_text(x) -> str:
    return "–" if x != x else f"{x / 1e6:.2f} M"


def util_text(rows: list[dict]) -> str:
    """Share of a core each thread got: min, median, max over the render rows."""
    u = sorted(num(r["cpu_seconds"]) / (num(r["seconds"]) * num(r["threads"])) for r in rows
               if r["renderer"] in RENDERERS and r["exit_status"] == "0"
               and num(r["seconds"]) > 1)
    u = [x for x in u if x == x]
    if not u:
        return "an unknown share"
    return f"{u[0]:.2f}–{u[-1]:.2f} (median {statistics.median(u):.2f})"


def short(setting: str) -> str:
    return setting.split(" (")[0]


def summary_markdown(summary: dict[str, list[dict]], rows: list[dict], extra: dict,
                     luminance: dict, pictures: dict, md_dir: Path, findings: str) -> str:
    commits = sorted({r["commit"] for r in rows if r["renderer"] == "rod"})
    machines = sorted({r["machine"] for r in rows})
    dates = sorted({r.get("date", "") for r in rows} - {""})
    L = ["### Every shared scene: RoD `path` and rpict (`bench/shared_scenes.py`)", ""]
    loads = [num(r.get("load1")) for r in rows if r["renderer"] in RENDERERS]
    loads = [x for x in loads if x == x]
    load_text = (f"1-minute load average {min(loads):.1f}–{max(loads):.1f} before the runs"
                 if loads else extra.get("load_note", "its load not recorded"))
    L.append(f"Machine: {'; '.join(machines)} (`nproc` x `/proc/cpuinfo` model name), a VM "
             f"shared with other work ({load_text}); every process under `nice -n 10`, one "
             "render at a time. "
             f"RoD at commit {', '.join(commits)} (release preset). "
             f"Date: {', '.join(dates) or dt.date.today().isoformat()}. "
             "Raw rows: [`runs.csv`](results/shared_scenes/runs.csv); regenerate with "
             "`bench/.venv/bin/python bench/shared_scenes.py` (about 80 minutes here).")
    L.append("")
    oconv = extra.get("oconv", {})
    L.append(f"Every composition as `shared/scenes/README.md` loads it (working directory, "
             f"file order, `RAYPATH=.:../../lib`, pyradiance's binaries on `PATH`), "
             f"`-x {WIDTH} -y {HEIGHT}` (both renderers shrink it to keep square pixels: "
             f"office 200×135, cornell 150×150). "
             f"RoD: `rod render --allow-commands FILES -vf VIEW -x {WIDTH} -y {HEIGHT} "
             f"--method path --spp N -lr -1 --threads {ROD_THREADS} --seed RUN`, and "
             f"`-lr N` at {MATCHED_SPP} spp for each rpict `-ab N` (the same number of "
             "bounces). rpict: **single-threaded**, on an octree built beforehand by `oconv` "
             "(not included; oconv took "
             + ", ".join(f"{k} {v:.2f} s" for k, v in oconv.items()) + "). "
             "`rpict-neutral`: rpict on a copy of the scene whose patterns and textures are "
             "all neutral (factor 1, no normal perturbation; gensky's `skyfunc` too), i.e. "
             "the scene as RoD reads it; run once, for its image.")
    L.append("")
    L.append("Columns: **wall s** is the median wall clock of the whole process (RoD: "
             "scene parse with its inline commands, Embree build, render, EXR write); "
             "**CPU s** its user+system CPU (both threads for RoD); **render s** RoD's "
             "render loop alone (stats JSON `seconds_render`); **rays/s** RoD: all rays "
             "(camera+shadow+bounce) / render s over 2 threads, rpict: the rays of its "
             "final `-t` report (every ray, shadow and ambient included) / wall s on 1 "
             "thread; **rays / CPU s** the same rays over CPU s, which the machine's load "
             "moves less (a ray is not the same work in both: rpict's carry patterns and "
             "the ambient cache). **× rpict** columns: RoD wall s / rpict wall s, and RoD CPU s / "
             "rpict CPU s, at each rpict setting. On this busy machine a thread got "
             f"{util_text(rows)} of a core (CPU s / (wall s × threads) over the runs), so "
             "wall times are up to several times what an idle machine gives and move by "
             "tens of percent between runs (min–max shown); CPU seconds are steadier. "
             "Compare within a table, not with other machines.")
    L.append("")
    warnings = extra.get("warnings", {})
    for scene, ss in summary.items():
        rp = [s for s in ss if s["renderer"] == "rpict"]
        head = ("| renderer | setting | spp | runs | wall s (median) | min–max | CPU s | "
                "render s | rays | rays/s | rays / CPU s | mean L |")
        sep = "|---|---|---|---|---|---|---|---|---|---|---|---|"
        for s in rp:
            head += f" × rpict `{short(s['setting'])}` wall / CPU |"
            sep += "---|"
        L += [f"**{scene}**", "", head, sep]
        for s in ss:
            line = (f"| {s['renderer']} | `{s['setting']}` | {s['spp'] or '–'} | {s['runs']} | "
                    f"{f(s['seconds'], '.2f')} | {f(s['seconds_min'], '.1f')}–"
                    f"{f(s['seconds_max'], '.1f')} | {f(s['cpu_seconds'], '.2f')} | "
                    f"{f(s['seconds_render'], '.2f')} | {rays_text(s['rays'])} | "
                    f"{f(s['rays_per_s'] / 1e6, '.2f')} M | "
                    f"{f(s['rays_per_cpu_s'] / 1e6, '.2f')} M | {f(s['mean_luminance'], '.4g')} |")
            for r in rp:
                if s["renderer"] == "rod":
                    line += (f" {f(s['seconds'] / r['seconds'], '.3g')} / "
                             f"{f(s['cpu_seconds'] / r['cpu_seconds'], '.3g')} |")
                else:
                    line += " |"
            L.append(line)
        L.append("")
        if warnings.get(scene):
            L.append(f"RoD's warnings for {scene} (one per pattern/texture type and file "
                     "of first use; the material underneath is used):")
            L.append("")
            L += [f"    {w}" for w in warnings[scene]]
            L.append("")
    refused = extra.get("refused", [])
    if refused:
        L.append("Scenes RoD does not load yet (`rod render` as above, any spp), the whole "
                 "of stderr:")
        L.append("")
        L.append("| scene | exit status | stderr (one line) |")
        L.append("|---|---|---|")
        for r in refused:
            L.append(f"| {r['scene']} | {r['exit_status']} | `{r['message']}` |")
        L.append("")
    if luminance:
        L.append("Luminance (0.265 R + 0.670 G + 0.065 B, linear radiance). *mean*: "
                 "median over the runs of the mean over all pixels; *median pixel* and "
                 "*10 brightest px* (the share of the image's summed luminance in its 10 "
                 "brightest pixels: fireflies show there) from the last run's image. "
                 "`-lr N` against `-ab N`: direct light plus N diffuse bounces in both, but "
                 "RoD's `-lr` also counts specular events (glass) and rpict's does not.")
        L.append("")
        L.append("| scene | RoD setting | spp | RoD mean L | rpict | rpict mean L | "
                 "RoD / rpict (mean) | RoD / rpict (median pixel) | 10 brightest px: "
                 "RoD / rpict | RoD / rpict (mean without the pixels that see the light) |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for scene, entries in luminance.items():
            for e in entries:
                L.append(f"| {scene} | `{e['rod_setting']}` | {e['rod_spp']} | {e['rod']:.4g} | "
                         f"{e['renderer']} `{short(e['setting'])}` | {e['rpict']:.4g} | "
                         f"**{e['ratio']:.3f}** | "
                         f"{f(e.get('median_ratio', float('nan')), '.3f')} | "
                         f"{f(100 * e.get('top10_rod', float('nan')), '.1f')} % / "
                         f"{f(100 * e.get('top10_rpict', float('nan')), '.1f')} % | "
                         + (f"{e['no_emitter_ratio']:.3f} ({e['emitter_pixels']} px left out) |"
                            if "no_emitter_ratio" in e else "– |"))
        L.append("")
    for scene, png in pictures.items():
        rel = os.path.relpath(png, md_dir)
        L.append(f"![{scene}: RoD against rpict]({rel})")
        L.append("")
    if findings:
        L.append(findings.strip())
        L.append("")
    return "\n".join(L)


# --- pictures ------------------------------------------------------------------------

def log_average_exposure(image: np.ndarray) -> float:
    lum = image.astype(np.float64) @ EXPOSURE_WEIGHTS
    return LOG_AVERAGE_KEY / float(np.exp(np.mean(np.log(np.maximum(lum, 1e-10)))))


def top_share(lum: np.ndarray, n: int = 10) -> float:
    """Share of the image's summed luminance held by its n brightest pixels."""
    flat = np.sort(lum.ravel())[::-1]
    return float(flat[:n].sum() / flat.sum()) if flat.sum() > 0 else float("nan")


def dilate(mask: np.ndarray) -> np.ndarray:
    """Grow a boolean mask by one pixel (3 x 3)."""
    p = np.pad(mask, 1)
    h, w = mask.shape
    return np.any([p[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)


def box_mean(x: np.ndarray, k: int) -> np.ndarray:
    h, w = (x.shape[0] // k) * k, (x.shape[1] // k) * k
    return x[:h, :w].reshape(h // k, k, w // k, k).mean(axis=(1, 3))


def draw_comparison(title: str, panels: list[tuple[str, np.ndarray]],
                    ratios: list[tuple[str, np.ndarray, np.ndarray]], path: Path,
                    exposure: float, how: str) -> None:
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = 5
    cols = 3
    rows = (len(panels) + len(ratios) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(13.5, 4.4 * rows), dpi=100)
    axes = np.atleast_1d(axes).ravel()
    for ax, (label, image) in zip(axes, panels):
        ax.imshow(im.to_srgb(image, exposure), interpolation="nearest")
        ax.set_title(f"{textwrap.fill(label, 52)}\nmean L {im.luminance(image).mean():.4g}",
                     fontsize=9)
        ax.set_xticks([])  # keep the frame: a clipped-white window must not merge with
        ax.set_yticks([])  # the page

    for ax, (label, a, b) in zip(axes[len(panels):], ratios):
        la, lb = box_mean(im.luminance(a), k), box_mean(im.luminance(b), k)
        ratio = np.log2(np.maximum(la, 1e-9) / np.maximum(lb, 1e-9))
        shown = ax.imshow(ratio, cmap="RdBu_r", vmin=-2, vmax=2, interpolation="nearest")
        ax.set_title(textwrap.fill(f"log2({label}) on {k}×{k} px boxes", 52)
                     + "\nred: RoD brighter, blue: RoD darker", fontsize=9)
        ax.axis("off")
        fig.colorbar(shown, ax=ax, fraction=0.035)
    for ax in axes[len(panels) + len(ratios):]:
        ax.axis("off")
    fig.suptitle(f"{title}: the same exposure ×{exposure:.3g} for every picture ({how}), "
                 "clipped, sRGB", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def scene_pictures(scene: Scene, summary: list[dict], images: dict, results: Path):
    """The comparison picture of one scene; returns its path or None."""
    def image(renderer, setting, spp=""):
        key = (scene.name, renderer, setting, str(spp))
        return im.read_image(images[key]) if key in images and Path(images[key]).exists() \
            else None

    full = [s for s in summary if s["renderer"] == "rod" and s["setting"] == FULL_SETTING]
    if not full:
        return None
    top = max(full, key=lambda s: num(s["spp"]))
    rod = image("rod", FULL_SETTING, top["spp"])
    if rod is None:
        return None
    panels = [(f"RoD path -lr -1, {top['spp']} spp", rod)]
    rp = [(label, image("rpict", label)) for label, _ in scene.rpict]
    rp = [(label, x) for label, x in rp if x is not None]
    if not rp:
        return None
    panels += [(f"rpict {label}", x) for label, x in rp]
    ratios = [(f"L RoD {top['spp']} spp / L rpict {short(rp[-1][0])}", rod, rp[-1][1])]
    neutral = {label: image("rpict-neutral", label) for label, _ in scene.rpict}
    neutral = {label: x for label, x in neutral.items() if x is not None}
    if neutral:
        label = list(neutral)[-1]
        panels.append((f"rpict-neutral {label} (patterns and textures neutral: the scene "
                       "as RoD reads it)", neutral[label]))
    # The bounce-matched map: the last rpict setting -ab N with a RoD -lr N image, against
    # its pattern-free version where there is one.
    for label, x in reversed(rp):
        ab = re.search(r"-ab (\d+)", label)
        matched = image("rod", f"path -lr {ab.group(1)}", MATCHED_SPP) if ab else None
        if matched is None:
            continue
        ref_name, ref = ((f"rpict-neutral {short(label)}", neutral[label]) if label in neutral
                         else (f"rpict {short(label)}", x))
        ratios.append((f"L RoD -lr {ab.group(1)} {MATCHED_SPP} spp / L {ref_name}",
                       matched, ref))
        break
    if scene.exposure is None:
        exposure = log_average_exposure(rp[0][1])
        how = f"log-average of rpict {short(rp[0][0])} → 0.18, as the shared previews"
    else:
        exposure, how = scene.exposure, "as the shared cornell PNGs"
    png = results / f"{scene.name}_rod_vs_rpict.png"
    draw_comparison(scene.name, panels, ratios, png, exposure, how)
    return png


def luminance_entries(scene: Scene, summary: list[dict], images: dict) -> list[dict]:
    rod_runs = [s for s in summary if s["renderer"] == "rod"]
    full = [s for s in rod_runs if s["setting"] == FULL_SETTING]
    if not full:
        return []
    top = max(full, key=lambda s: num(s["spp"]))
    out = []
    for s in summary:
        if s["renderer"] not in ("rpict", "rpict-neutral"):
            continue
        ab = re.search(r"-ab (\d+)", s["setting"])
        matched = [r for r in rod_runs if ab and r["setting"] == f"path -lr {ab.group(1)}"]
        for r in [top] + matched:
            e = {"rod_setting": r["setting"], "rod_spp": r["spp"], "rod": r["mean_luminance"],
                 "renderer": s["renderer"], "setting": s["setting"],
                 "rpict": s["mean_luminance"],
                 "ratio": r["mean_luminance"] / s["mean_luminance"]}
            ka = (scene.name, "rod", r["setting"], str(r["spp"]))
            kb = (scene.name, s["renderer"], s["setting"], "")
            if all(k in images and Path(images[k]).exists() for k in (ka, kb)):
                la = im.luminance(im.read_image(images[ka]))
                lb = im.luminance(im.read_image(images[kb]))
                e.update(median_ratio=float(np.median(la) / np.median(lb)),
                         top10_rod=top_share(la), top10_rpict=top_share(lb))
                if scene.emitter_luminance is not None:
                    keep = ~dilate(lb > scene.emitter_luminance)
                    e["no_emitter_ratio"] = float(la[keep].mean() / lb[keep].mean())
                    e["emitter_pixels"] = int((~keep).sum())
            out.append(e)
    return out


# --- main ----------------------------------------------------------------------------

def build_configs(args, scenes, rod, renderers, spp_list, base, rows, extra):
    warnings, configs = extra["warnings"], []
    for scene in scenes:
        if not scene.loads:
            if "rod" in renderers:
                r = refused_run(rod, scene, args.work)
                rows.append({**base, "renderer": "rod", "scene": scene.name,
                             "setting": FULL_SETTING, "spp": 4, "run": 0, **r})
                extra["refused"] = [x for x in extra["refused"] if x["scene"] != scene.name]
                extra["refused"].append({"scene": scene.name, **r})
                print(f"{scene.name}: rod exit {r['exit_status']}: {r['message']}", flush=True)
            continue
        if "rod" in renderers:
            for spp in spp_list:
                configs.append(Config("rod", scene, FULL_SETTING, spp,
                                      rod_runner(rod, scene, spp, args.work, warnings),
                                      args.runs))
            for lr in scene.matched_lr:
                configs.append(Config("rod", scene, f"path -lr {lr}", MATCHED_SPP,
                                      rod_runner(rod, scene, MATCHED_SPP, args.work, warnings,
                                                 lr), args.runs))
        variants = []
        if "rpict" in renderers and scene.rpict:
            variants.append(("rpict", scene, args.runs))
        if "rpict-neutral" in renderers and scene.rpict and scene.neutral_control:
            copy, count = make_neutral_copy(scene, args.work)
            print(f"{scene.name}: neutral copy in {copy.root}: {count} patterns and textures "
                  "replaced", flush=True)
            variants.append(("rpict-neutral", copy, args.neutral_runs))
        for renderer, sc, runs in variants:
            tag = renderer.replace("rpict", "oconv")
            octree = args.work / f"{scene.name}-{tag}.oct"
            wall, cpu = build_octree(sc, octree)
            extra["oconv"][scene.name if renderer == "rpict" else f"{scene.name} ({tag})"] = wall
            rows.append({**base, "renderer": tag, "scene": scene.name,
                         "setting": " ".join(sc.oconv_options), "run": 0, "threads": 1,
                         "seconds": wall, "cpu_seconds": cpu, "exit_status": 0,
                         "message": octree.name})
            for k, (label, opts) in enumerate(sc.rpict):
                configs.append(Config(renderer, sc, label, None,
                                      rpict_runner(sc, octree, opts, f"{renderer}-{k}",
                                                   args.work), runs))
    return configs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="RoD path and rpict on every shared scene",
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--scenes", help="comma-separated subset of "
                   + ",".join(s.name for s in SCENES))
    p.add_argument("--renderers", default=",".join(RENDERERS),
                   help="comma-separated subset of " + ",".join(RENDERERS) + " to run; the "
                   "CSV's rows of the others are kept")
    p.add_argument("--spp", help="comma-separated spp list (default 4,16,64,256)")
    p.add_argument("--runs", type=int, default=3, help="runs per configuration (default 3)")
    p.add_argument("--neutral-runs", type=int, default=1, help="runs of rpict-neutral")
    p.add_argument("--expensive-seconds", type=float, default=200.0,
                   help="a configuration whose first run is slower gets fewer runs")
    p.add_argument("--config-budget", type=float, default=600.0,
                   help="seconds an expensive configuration may take in all (>= 1 run)")
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--work", type=Path, default=DEFAULT_WORK,
                   help="rendered images, octrees, stats JSON, neutral copies (outside git)")
    p.add_argument("--results", type=Path, default=RESULTS)
    p.add_argument("--markdown", type=Path, default=BENCH / "results" / "shared_scenes.md")
    p.add_argument("--chart-only", action="store_true",
                   help="render nothing: redraw from the CSV, summary.json and --work")
    args = p.parse_args(argv)

    scenes = SCENES
    if args.scenes:
        wanted = args.scenes.split(",")
        scenes = [s for s in SCENES if s.name in wanted]
    renderers = [r for r in args.renderers.split(",") if r]
    if unknown := set(renderers) - set(RENDERERS):
        p.error(f"--renderers: unknown {sorted(unknown)}")
    spp_list = [int(x) for x in args.spp.split(",")] if args.spp else SPP_DEFAULT
    csv_path = args.results / "runs.csv"
    extra_path = args.results / "summary.json"
    args.work.mkdir(parents=True, exist_ok=True)
    today = dt.date.today().isoformat()

    old_rows = read_csv(csv_path)
    extra = json.loads(extra_path.read_text()) if extra_path.exists() else {}
    extra.setdefault("warnings", {})
    extra.setdefault("refused", [])
    extra.setdefault("oconv", {})
    extra.setdefault("images", [])
    for r in old_rows:  # rows written before the date column existed
        r["date"] = r.get("date") or extra.get("date", "")
    images = {(e[0], e[1], e[2], str(e[3])): e[4] for e in extra["images"]}

    if args.chart_only:
        rows = old_rows
    else:
        if "rod" in renderers and not args.rod.exists():
            print(f"{args.rod} not found: build the release preset first", file=sys.stderr)
            return 1
        # A private copy, so that a rebuild of the release tree by someone else cannot
        # swap the binary between runs.
        rod = args.work / "rod"
        if "rod" in renderers:
            shutil.copy2(args.rod, rod)
        commit = git_commit()
        base = {"commit": commit, "machine": machine_name(), "date": today}
        new_rows: list[dict] = []
        configs = build_configs(args, scenes, rod, renderers, spp_list, base, new_rows, extra)
        print(f"{len(configs)} configurations, up to {args.runs} runs each; commit "
              f"{commit}; {base['machine']}", flush=True)
        for run in range(max([args.runs, args.neutral_runs])):
            for c in configs:
                if c.done >= c.max_runs:
                    continue
                load1 = os.getloadavg()[0]
                r = c.run_fn(run)
                r["load1"] = load1
                images[(c.scene.name, c.renderer, c.setting, str(c.spp or ""))] = str(r.pop("image"))
                new_rows.append({**base, "renderer": c.renderer, "scene": c.scene.name,
                                 "setting": c.setting, "spp": c.spp or "", "run": run, **r})
                c.done += 1
                if c.done == 1 and r["seconds"] > args.expensive_seconds:
                    c.max_runs = max(1, min(c.max_runs, int(args.config_budget // r["seconds"])))
                rps = r["rays_per_s"]
                print(f"{c.scene.name:12s} {c.renderer:13s} {c.setting[:30]:30s} "
                      f"spp {str(c.spp or '-'):>4s} run {run}: {r['seconds']:7.2f} s wall, "
                      f"{r['cpu_seconds']:7.2f} s CPU, "
                      f"{(rps / 1e6 if rps else float('nan')):6.2f} M rays/s, "
                      f"mean L {r['mean_luminance']:.4g}", flush=True)
        # Replace the rows of every (renderer, scene) that ran now; keep the others.
        ran = {(r["renderer"], r["scene"]) for r in new_rows}
        rows = [r for r in old_rows if (r["renderer"], r["scene"]) not in ran] + new_rows
        write_csv(csv_path, rows)
        extra["date"] = today
        extra["images"] = [[*k, v] for k, v in sorted(images.items())]
        extra_path.write_text(json.dumps(extra, indent=2) + "\n")
        rows = read_csv(csv_path)
        print(f"wrote {csv_path} ({len(rows)} rows)")

    summary = summarize(rows)
    luminance: dict[str, list[dict]] = {}
    pictures: dict[str, Path] = {}
    for scene in SCENES:
        ss = summary.get(scene.name)
        if not ss or not scene.rpict:
            continue
        if entries := luminance_entries(scene, ss, images):
            luminance[scene.name] = entries
        if png := scene_pictures(scene, ss, images, args.results):
            pictures[scene.name] = png
            print(f"wrote {png}")
        elif (old := args.results / f"{scene.name}_rod_vs_rpict.png").exists():
            pictures[scene.name] = old  # images in --work gone: keep the earlier picture
            print(f"kept {old} (its images are not in {args.work})")
    findings_path = args.results / "findings.md"
    findings = findings_path.read_text() if findings_path.exists() else ""
    text = summary_markdown(summary, rows, extra, luminance, pictures, BENCH, findings)
    args.markdown.write_text(text + "\n")
    print(f"wrote {args.markdown}")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
