#!/usr/bin/env python3
"""Cornell box, 256 x 256: RoD `path` against Mitsuba 3 `path` and Radiance `rpict`,
time against error.

Each run of a configuration is one row of bench/results/cornell_peers.csv:
  method, scene, setting, spp, run, seed, seconds, cpu_seconds,
  relmse_ref, relmse_black, bias_ref, bias_black, flip_ref, flip_black,
  threads, commit, machine, image
where *_ref compares with shared/scenes/cornell/reference-mitsuba-4096spp.exr (Mitsuba's
cornell_box() as given: its emitter also reflects light) and *_black with
scenes/cornell-reference/mitsuba-black-emitter-4096spp.exr (emitter BSDF black: the
scene that cornell.rad describes, so the right answer for RoD and rpict).
  relmse = mean over pixels and channels of (a-b)^2 / (b^2 + 1e-2)
  bias   = mean luminance(a) / mean luminance(b) - 1, luminance = 0.265R+0.670G+0.065B
  flip   = mean FLIP (flip-evaluator, LDR, 67 ppd) of sRGB images at exposure 1
seconds: wall clock of the render. RoD: the whole `rod render` process (scene load and
EXR write included). Mitsuba: the `mi.render` call in this process (scene already
loaded). rpict: the rpict process (the octree is built once beforehand, not timed).
cpu_seconds: user + system CPU of the same span. load1: the 1-minute load average
when the run started (the machine is shared; other work inflates wall time and, on
this virtual machine, CPU time too). reported_seconds: the renderer's own render
time (RoD's stats JSON `seconds_render`; Mitsuba: same as seconds; rpict: none).

Runs go round-robin over the configurations (run 1 of everything, then run 2, ...)
so that a change in background load touches every method alike. A configuration
whose first run takes longer than --expensive-seconds gets only as many runs as fit
in --config-budget seconds (at least 1); the summary lists the count.

Variants: --rod-lw V1,V2 adds rod-path at other -lw values (method rod-path-lw<V>; -lw is
the Russian-roulette weight: a ray below it goes on with probability weight / V), and
--mitsuba-rr-depth D1,D2 Mitsuba at other rr_depth values (mitsuba-path-rr<D>). The
defaults (rod's -lw 1e-4, the ground truth's rr_depth 8) keep the names rod-path and
mitsuba-path. Rows of a method not run now are kept from the CSV, variants included.

Usage (from the repository root):
  bash bench/setup_venv.sh && bench/.venv/bin/python bench/cornell_peers.py
  ... --skip-rod                   Mitsuba and rpict only
  ... --reuse-peers                run RoD only, keep the CSV's other rows (Mitsuba, rpict, variants)
  ... --chart-only                 redraw the chart and summary from the CSV
  ... --quick                      spp 4, 16, 64; 2 runs; cheap rpict settings only
  ... --append-readme              append the summary to bench/README.md
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import os
import resource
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
SHARED_CORNELL = (ROOT / ".." / "shared" / "scenes" / "cornell").resolve()
DEFAULT_ROD = ROOT / "build" / "release" / "client" / "rod"
DEFAULT_REF = SHARED_CORNELL / "reference-mitsuba-4096spp.exr"
DEFAULT_BLACK_REF = ROOT / "scenes" / "cornell-reference" / "mitsuba-black-emitter-4096spp.exr"
RESULTS = BENCH / "results"

COLUMNS = ["method", "scene", "setting", "spp", "run", "seed", "seconds", "cpu_seconds",
           "relmse_ref", "relmse_black", "bias_ref", "bias_black", "flip_ref", "flip_black",
           "threads", "commit", "machine", "load1", "reported_seconds", "image"]

SPP_FULL = [4, 16, 64, 256, 1024]
SPP_QUICK = [4, 16, 64]

# rpict settings: (label, options). The last is the converged one of shared/scenes/README.md.
RPICT_FULL = [
    ("-ab 2", ["-ab", "2"]),
    ("-ab 4", ["-ab", "4"]),
    ("-ab 8 -aa .15 -ad 512 -as 256 -ar 64 -lw 1e-3",
     ["-ab", "8", "-aa", ".15", "-ad", "512", "-as", "256", "-ar", "64", "-lw", "1e-3"]),
    ("-ab 8 -aa .1 -ad 1024 -as 512 -ar 128 -lw 1e-4 -ps 1",
     ["-ab", "8", "-aa", ".1", "-ad", "1024", "-as", "512", "-ar", "128", "-lw", "1e-4",
      "-ps", "1"]),
]
RPICT_QUICK = RPICT_FULL[:2]

# Seeds of the runs start here: the references were rendered with seed 0, and a Mitsuba
# render with the reference's seed would repeat the reference's first samples exactly.
SEED_BASE = 1000


def cpu_seconds_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cpu_seconds_self() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def git_commit() -> str:
    return bench_env.git_commit(ROOT)


def machine_name() -> str:
    m = bench_env.machine()
    return f"{m['cpu']}, {m['nproc']} cores, {m['mem_gib']:.0f} GiB"


def radiance_paths() -> tuple[Path, Path]:
    import pyradiance

    root = Path(pyradiance.__file__).resolve().parent
    return root / "bin", root / "lib"


@dataclass
class Config:
    method: str
    scene: str
    setting: str
    spp: int | None
    run_fn: object  # callable(run) -> (image, seconds, cpu_seconds, seed, reported_seconds)
    max_runs: int
    done: int = 0
    rows: list = field(default_factory=list)


class Metrics:
    def __init__(self, ref: Path, black_ref: Path):
        self.ref = im.read_image(ref)
        self.black = im.read_image(black_ref) if black_ref.exists() else None
        if self.black is None:
            print(f"warning: {black_ref} missing: *_black columns left empty", file=sys.stderr)

    def of(self, image: np.ndarray) -> dict:
        out = {"relmse_ref": im.relmse(image, self.ref),
               "bias_ref": im.luminance_bias(image, self.ref),
               "flip_ref": im.flip_ldr(image, self.ref)}
        if self.black is not None:
            out.update(relmse_black=im.relmse(image, self.black),
                       bias_black=im.luminance_bias(image, self.black),
                       flip_black=im.flip_ldr(image, self.black))
        else:
            out.update(relmse_black="", bias_black="", flip_black="")
        return out


# --- the three renderers -------------------------------------------------------

ROD_LW_DEFAULT = "1e-4"      # rod's (and rpict's) default -lw
MITSUBA_RR_DEFAULT = 8       # the ground truth's rr_depth


def distinct(values: str, parse) -> list:
    """The comma-separated values, each parsed (so that 1e-3 and 0.001 are one), first
    occurrences only: a value given twice would run twice with the same seeds."""
    return list(dict.fromkeys(parse(x.strip()) for x in values.split(",") if x.strip()))


def rod_method(lw: str) -> str:
    """rod-path at rod's default -lw, rod-path-lw<v> at another."""
    return "rod-path" if float(lw) == float(ROD_LW_DEFAULT) else f"rod-path-lw{lw}"


def mitsuba_method(emitter: str, rr_depth: int) -> str:
    base = "mitsuba-path" if emitter == "black" else "mitsuba-path-white-emitter"
    return base if rr_depth == MITSUBA_RR_DEFAULT else f"{base}-rr{rr_depth}"


def rod_runner(rod: Path, spp: int, threads: int, work: Path, lw: str = ROD_LW_DEFAULT):
    method = rod_method(lw)

    def run(i: int):
        seed = SEED_BASE + i
        out = work / f"{method}-{spp}spp-run{i}.exr"
        stats = work / f"{method}-{spp}spp-run{i}.json"
        cmd = [str(rod), "render", str(SHARED_CORNELL / "cornell.rad"),
               "-vf", str(SHARED_CORNELL / "cornell.vf"), "-x", "256", "-y", "256",
               "--method", "path", "--spp", str(spp), "--threads", str(threads),
               "--seed", str(seed), "-lr", "-1", "-lw", lw, "-o", str(out), "--stats",
               str(stats)]
        c0, w0 = cpu_seconds_children(), time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - w0, cpu_seconds_children() - c0
        if proc.returncode != 0:
            raise RuntimeError(f"rod failed ({proc.returncode}): {' '.join(cmd)}\n"
                               f"{proc.stderr[-2000:]}")
        try:
            reported = json.loads(stats.read_text()).get("seconds_render", "")
        except (OSError, ValueError):
            reported = ""
        return out, wall, cpu, seed, reported
    return run


def mitsuba_runner(scene, spp: int, threads: int, work: Path, tag: str):
    import mitsuba_cornell as mc

    def run(i: int):
        seed = SEED_BASE + i
        c0 = cpu_seconds_self()
        image, stats = mc.render(scene, spp, seed, threads)
        cpu = cpu_seconds_self() - c0
        out = work / f"{tag}-{spp}spp-run{i}.exr"
        im.write_exr(out, image)
        return out, stats["seconds"], cpu, seed, stats["seconds"]
    return run


def rpict_runner(options: list[str], octree: Path, env: dict, work: Path, label_index: int):
    def run(i: int):
        out = work / f"rpict-{label_index}-run{i}.hdr"
        cmd = ["rpict", "-vf", str(SHARED_CORNELL / "cornell.vf"), "-x", "256", "-y", "256",
               *options, str(octree)]
        c0, w0 = cpu_seconds_children(), time.perf_counter()
        with open(out, "wb") as f:
            proc = subprocess.run(cmd, stdout=f, stderr=subprocess.PIPE, env=env,
                                  cwd=str(work))
        wall, cpu = time.perf_counter() - w0, cpu_seconds_children() - c0
        if proc.returncode != 0:
            raise RuntimeError(f"rpict failed: {' '.join(cmd)}\n{proc.stderr.decode()[-2000:]}")
        return out, wall, cpu, "", ""
    return run


# --- CSV, summary, chart ----------------------------------------------------------

def read_csv(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _median(values: list[float]) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def summarize(rows: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["setting"], r["spp"]), []).append(r)
    out = []
    for (method, setting, spp), rs in groups.items():
        s = {"method": method, "setting": setting, "spp": spp, "runs": len(rs),
             "threads": rs[0]["threads"]}
        for k in ("seconds", "cpu_seconds", "relmse_ref", "relmse_black", "bias_ref",
                  "bias_black", "flip_ref", "flip_black"):
            s[k] = _median([_num(r[k]) for r in rs])
        out.append(s)
    order = {"rod-path": 0, "mitsuba-path": 1, "mitsuba-path-white-emitter": 2, "rpict": 3}
    out.sort(key=lambda s: (order.get(family(s["method"]), 9), s["method"],
                            _num(s["spp"]) if s["spp"] else 0, s["seconds"]))
    return out


def family(method: str) -> str:
    """The renderer of a method name: its variants (-lw<v>, -rr<d>) drawn and sorted alike."""
    for base in ("mitsuba-path-white-emitter", "mitsuba-path", "rod-path"):
        if method.startswith(base):
            return base
    return method


def summary_markdown(summary: list[dict], rows: list[dict]) -> str:
    def f(x, spec):
        return "–" if x != x else format(x, spec)

    lines = ["| method | setting | spp | threads | runs | seconds (median) | CPU s | "
             "relMSE vs ref | relMSE vs black | bias vs ref | bias vs black | "
             "FLIP vs ref | FLIP vs black |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(
            f"| {s['method']} | `{s['setting']}` | {s['spp'] or '–'} | {s['threads']} | "
            f"{s['runs']} | {f(s['seconds'], '.2f')} | {f(s['cpu_seconds'], '.2f')} | "
            f"{f(s['relmse_ref'], '.3g')} | {f(s['relmse_black'], '.3g')} | "
            f"{f(s['bias_ref'], '+.4f')} | {f(s['bias_black'], '+.4f')} | "
            f"{f(s['flip_ref'], '.4f')} | {f(s['flip_black'], '.4f')} |")
    commits = sorted({r["commit"] for r in rows})
    machines = sorted({r["machine"] for r in rows})
    lines.append("")
    lines.append(f"Commit(s): {', '.join(commits)}. Machine: {'; '.join(machines)}.")
    return "\n".join(lines)


def draw_chart(summary: list[dict], path: Path, metric: str, time_key: str = "seconds") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=120)
    methods: dict[str, list[dict]] = {}
    for s in summary:
        methods.setdefault(s["method"], []).append(s)
    markers = {"rod-path": "o", "mitsuba-path": "s", "mitsuba-path-white-emitter": "D",
               "rpict": "^"}
    for method, ss in methods.items():
        pts = [(s[time_key], s[metric], s) for s in ss if s[time_key] > 0 and s[metric] > 0]
        if not pts:
            continue
        pts.sort(key=lambda p: p[0])
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        ax.plot(xs, ys, marker=markers.get(family(method), "x"), label=method,
                linestyle="-" if family(method) == method else "--")
        for x, y, s in pts:
            if s["spp"]:
                label = f"{s['spp']}"
            else:  # rpict: the -ab value, plus a star for the converged setting
                parts = s["setting"].split()
                label = " ".join(parts[:2]) + ("*" if "-ps 1" in s["setting"] else "")
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(5, 4), fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("seconds (median wall clock)" if time_key == "seconds"
                  else "CPU seconds (median, user + system)")
    ref = ("Mitsuba 4096 spp, emitter BSDF black" if metric.endswith("black")
           else "Mitsuba 4096 spp, cornell_box() as given")
    ax.set_ylabel(f"relMSE vs {ref}")
    threads = sorted({str(s["threads"]) for s in summary})
    ax.set_title(f"Cornell 256×256: relMSE against time (threads {', '.join(threads)}; "
                 "labels: spp / rpict -ab, * converged)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


# --- main --------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Cornell 256x256: RoD path vs Mitsuba 3 vs rpict",
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__)
    p.add_argument("--quick", action="store_true", help="spp 4,16,64; 2 runs; rpict -ab 2/4")
    p.add_argument("--skip-rod", action="store_true")
    p.add_argument("--skip-mitsuba", action="store_true")
    p.add_argument("--skip-rpict", action="store_true")
    p.add_argument("--reuse-peers", action="store_true",
                   help="run RoD only; keep the existing CSV's rows of every method not run")
    p.add_argument("--chart-only", action="store_true",
                   help="render nothing: redraw chart and summary from the CSV")
    p.add_argument("--spp", help="comma-separated spp list (default 4,16,64,256,1024)")
    p.add_argument("--runs", type=int, help="runs per configuration (default 5; quick 2)")
    p.add_argument("--expensive-seconds", type=float, default=60.0,
                   help="a configuration whose first run is slower gets fewer runs")
    p.add_argument("--config-budget", type=float, default=240.0,
                   help="seconds an expensive configuration may take in all (>= 1 run)")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for RoD and Mitsuba (rpict is single-threaded); default 1")
    p.add_argument("--rod-lw", default=ROD_LW_DEFAULT,
                   help="comma-separated -lw values of rod-path (default %(default)s, rod's "
                        "own; -lr -1 throughout: Russian roulette below that weight)")
    p.add_argument("--mitsuba-rr-depth", default=str(MITSUBA_RR_DEFAULT),
                   help="comma-separated rr_depth values of Mitsuba's path (default "
                        "%(default)s, the ground truth's)")
    p.add_argument("--mitsuba-emitters", default="black", choices=["black", "white", "both"],
                   help="black (the Radiance scene), white (cornell_box() as given), or both")
    p.add_argument("--rod", type=Path, default=DEFAULT_ROD)
    p.add_argument("--reference", type=Path, default=DEFAULT_REF)
    p.add_argument("--black-reference", type=Path, default=DEFAULT_BLACK_REF)
    p.add_argument("--csv", type=Path, default=RESULTS / "cornell_peers.csv")
    p.add_argument("--chart", type=Path, default=RESULTS / "cornell_relmse_vs_seconds.png")
    p.add_argument("--chart-metric", choices=["relmse_black", "relmse_ref"],
                   default="relmse_black")
    p.add_argument("--work", type=Path, default=RESULTS / "work",
                   help="where the rendered images go (not kept in git)")
    p.add_argument("--append-readme", action="store_true",
                   help="append the summary table to bench/README.md")
    args = p.parse_args(argv)

    spp_list = ([int(x) for x in args.spp.split(",")] if args.spp
                else SPP_QUICK if args.quick else SPP_FULL)
    runs = args.runs or (2 if args.quick else 5)
    if args.reuse_peers:
        args.skip_mitsuba = args.skip_rpict = True

    commit, machine = git_commit(), machine_name()
    new_rows: list[dict] = []
    ran_methods: set[str] = set()

    if not args.chart_only:
        args.work.mkdir(parents=True, exist_ok=True)
        metrics = Metrics(args.reference, args.black_reference)
        configs: list[Config] = []

        if args.skip_rod:
            print("RoD: skipped (--skip-rod)")
        elif not (args.rod.is_file() and os.access(args.rod, os.X_OK)):
            print(f"RoD: skipped: {args.rod} not found (build the release preset first)")
        else:
            for lw in distinct(args.rod_lw, lambda x: f"{float(x):g}"):
                method = rod_method(lw)
                ran_methods.add(method)
                setting = "path -lr -1" + ("" if method == "rod-path" else f" -lw {lw}")
                for spp in spp_list:
                    configs.append(Config(method, "cornell.rad", setting, spp,
                                          rod_runner(args.rod, spp, args.threads, args.work, lw),
                                          runs))

        if args.skip_mitsuba:
            print("Mitsuba: skipped")
        else:
            import mitsuba_cornell as mc

            emitters = ["black", "white"] if args.mitsuba_emitters == "both" else [
                args.mitsuba_emitters]
            for emitter in emitters:
                for rr_depth in distinct(args.mitsuba_rr_depth, int):
                    method = mitsuba_method(emitter, rr_depth)
                    scene_name = ("cornell_box(), emitter BSDF black" if emitter == "black"
                                  else "cornell_box()")
                    ran_methods.add(method)
                    scene = mc.load_scene(emitter, rr_depth=rr_depth)
                    for spp in spp_list:
                        configs.append(Config(method, scene_name,
                                              f"path max_depth -1 rr_depth {rr_depth} box",
                                              spp, mitsuba_runner(scene, spp, args.threads,
                                                                  args.work, method), runs))

        if args.skip_rpict:
            print("rpict: skipped")
        else:
            bin_dir, lib_dir = radiance_paths()
            env = dict(os.environ)
            env["PATH"] = f"{bin_dir}:{env.get('PATH', '')}"
            env["RAYPATH"] = f".:{lib_dir}"
            octree = args.work / "cornell.oct"
            with open(octree, "wb") as f:
                subprocess.run(["oconv", str(SHARED_CORNELL / "cornell.rad")], stdout=f,
                               env=env, check=True, cwd=str(SHARED_CORNELL))
            ran_methods.add("rpict")
            for k, (label, opts) in enumerate(RPICT_QUICK if args.quick else RPICT_FULL):
                configs.append(Config("rpict", "cornell.rad", label, None,
                                      rpict_runner(opts, octree, env, args.work, k), runs))

        # Rows of the methods that do not run now are kept from the existing CSV; the CSV is
        # rewritten after every run, so an interrupted benchmark keeps what it measured.
        kept_rows = [r for r in read_csv(args.csv) if r["method"] not in ran_methods]
        total = sum(c.max_runs for c in configs)
        print(f"{len(configs)} configurations, up to {runs} runs each ({total} renders at most)"
              f"; threads {args.threads}; commit {commit}; {machine}", flush=True)
        for r in range(runs):
            for c in configs:
                if c.done >= c.max_runs:
                    continue
                load1 = os.getloadavg()[0]
                try:
                    path, seconds, cpu, seed, reported = c.run_fn(r)
                except RuntimeError as e:
                    print(f"{c.method} {c.setting} spp {c.spp}: {e}\n  -> dropped", flush=True)
                    c.max_runs = c.done
                    continue
                image = im.read_image(path)
                row = {"method": c.method, "scene": c.scene, "setting": c.setting,
                       "spp": c.spp or "", "run": r, "seed": seed,
                       "seconds": f"{seconds:.4f}", "cpu_seconds": f"{cpu:.4f}",
                       "threads": 1 if c.method == "rpict" else args.threads,
                       "commit": commit, "machine": machine, "load1": f"{load1:.2f}",
                       "reported_seconds": (f"{reported:.4f}" if isinstance(reported, float)
                                            else reported),
                       "image": os.path.relpath(path, ROOT)}
                m = metrics.of(image)
                row.update({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in m.items()})
                c.rows.append(row)
                new_rows.append(row)
                write_csv(args.csv, kept_rows + new_rows)
                c.done += 1
                if c.done == 1 and seconds > args.expensive_seconds:
                    c.max_runs = max(1, min(runs, int(args.config_budget // seconds)))
                print(f"{c.method:32s} {c.setting[:40]:40s} spp {str(c.spp or '-'):>5s} "
                      f"run {r}: {seconds:8.2f} s (cpu {cpu:7.2f})  relMSE ref "
                      f"{row['relmse_ref']} black {row['relmse_black'] or '-'}  "
                      f"FLIP ref {row['flip_ref']}", flush=True)

    if args.chart_only:
        rows = read_csv(args.csv)
    else:
        rows = kept_rows + new_rows
        write_csv(args.csv, rows)
        print(f"wrote {args.csv} ({len(rows)} rows)")
    if not rows:
        print("no rows: nothing to summarise")
        return 0

    summary = summarize(rows)
    draw_chart(summary, args.chart, args.chart_metric)
    cpu_chart = args.chart.with_name(args.chart.stem.replace("_seconds", "") + "_cpu_seconds.png")
    draw_chart(summary, cpu_chart, args.chart_metric, "cpu_seconds")
    print(f"wrote {args.chart} and {cpu_chart}")
    text = summary_markdown(summary, rows)
    print(text)
    args.csv.with_name(args.csv.stem + "_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.append_readme:
        readme = BENCH / "README.md"
        stamp = dt.datetime.now().strftime("%Y-%m-%d %H:%M")
        with open(readme, "a") as f:
            f.write(f"\n### cornell_peers.py summary, {stamp}\n\n"
                    "Medians per configuration; relMSE/bias/FLIP against the Mitsuba "
                    "4096-spp reference (`ref`) and the black-emitter reference (`black`).\n\n"
                    f"{text}\n")
        print(f"appended the summary to {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
