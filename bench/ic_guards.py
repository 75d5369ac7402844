#!/usr/bin/env python3
"""Which cache guard buys what: `rod render --method ic` on the scenes where irradiance
caching is known to fail (scenes/stability/, and Cornell), at a default and a careful
setting, with each guard set of `--ic-guards`, against a high-spp `path` reference that
follows the same number of bounces (`-ab N` is `path -lr N` in a diffuse scene: both
follow light over N + 1 surfaces, the last one lit directly), so
that the error is the cache's interpolation, not the truncation both share.

  bench/.venv/bin/python bench/ic_guards.py [--size 128] [--ref-spp 1024] [--runs 1]

Writes bench/results/ic_guards.csv, ic_guards.md (median table) and ic_guards.png (relMSE
against seconds, one panel per scene, one marker per guard set), plus the images.
"""
from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import bench_env  # noqa: E402
import image_metrics as im  # noqa: E402

SCENES = {
    "leak": (ROOT / "scenes" / "stability", "leak.rad", "leak.vf"),
    "corner": (ROOT / "scenes" / "stability", "corner.rad", "corner.vf"),
    "hidden_light": (ROOT / "scenes" / "stability", "hidden_light.rad", "hidden_light.vf"),
    "glossy": (ROOT / "scenes" / "stability", "glossy.rad", "glossy.vf"),
    "cornell": (ROOT.parent / "shared" / "scenes" / "cornell", "cornell.rad", "cornell.vf"),
}
SETTINGS = {
    "default": ["-ab", "2", "-aa", "0.2", "-ad", "512", "-as", "128", "-ar", "64"],
    "careful": ["-ab", "3", "-aa", "0.1", "-ad", "1024", "-as", "256", "-ar", "128"],
}
SEED_BASE = 1000
GUARDS = ["none", "behind,leak", "behind,leak,gradient", "behind,leak,gradient,near",
          "behind,leak,gradient,near,occlusion", "all"]


def render(rod: Path, scene: str, size: int, extra: list[str], out: Path, threads: int) -> tuple[float, dict]:
    folder, rad, vf = SCENES[scene]
    stats = out.with_suffix(".json")
    cmd = [str(rod), "render", rad, "-vf", vf, "-x", str(size), "-y", str(size), "-q",
           "--threads", str(threads), "-o", str(out), "--stats", str(stats)] + extra
    start = time.monotonic()
    subprocess.run(cmd, cwd=folder, check=True)
    return time.monotonic() - start, json.loads(stats.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--ref-threads", type=int, default=2)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--settings", default=",".join(SETTINGS), help="default,careful")
    ap.add_argument("--guards", default=";".join(GUARDS), help="guard sets separated by ;")
    ap.add_argument("--rod", type=Path, default=ROOT / "build" / "release" / "client" / "rod")
    ap.add_argument("--table-only", action="store_true", help="redraw the table and chart from the CSV")
    args = ap.parse_args()
    work = ROOT / "bench" / "results" / "work" / "ic_guards"
    work.mkdir(parents=True, exist_ok=True)
    env = bench_env.machine()
    commit = bench_env.git_commit(ROOT)
    rows = []
    for scene in ([] if args.table_only else args.scenes.split(",")):
        for setting, options in SETTINGS.items():
            if setting not in args.settings.split(","):
                continue
            lr = int(options[options.index("-ab") + 1])
            # Every reference sample through the pixel's centre (-pj 0), the point ic traces:
            # against a pixel's area average, the edges of the bench and the chest dominated
            # every error (the guards' differences hid in it).
            ref = work / f"{scene}-path-lr{lr}-{args.size}-{args.ref_spp}-pj0.exr"
            if not ref.exists():
                seconds, _ = render(args.rod, scene, args.size, ["--method", "path", "--spp", str(args.ref_spp),
                                                                 "-lr", str(lr), "-lw", "0", "-pj", "0"], ref,
                                    args.ref_threads)
                print(f"{scene}: path -lr {lr} reference {args.ref_spp} spp in {seconds:.1f} s", flush=True)
            reference = im.read_image(ref)
            for guards in args.guards.split(";"):
                for r in range(args.runs):
                    out = work / f"{scene}-{setting}-{guards.replace(',', '+')}-run{r}.exr"
                    # Run r draws seed 1000 + r: the error of one draw scatters by some 10 %,
                    # as much as a guard may change it, so the table takes medians of draws.
                    seconds, j = render(args.rod, scene, args.size,
                                        ["--method", "ic", "--spp", "1", "-pj", "0", "--seed", str(SEED_BASE + r),
                                         "--ic-guards", guards] + options,
                                        out, args.threads)
                    row = {"scene": scene, "setting": setting, "guards": guards, "run": r, "seed": SEED_BASE + r,
                           "seconds": j["seconds_render"], "records": j["ic"]["records"],
                           "leaks_plugged": j["ic"]["leaks_plugged"],
                           "relmse": im.relmse(im.read_image(out), reference),
                           "bias": im.luminance_bias(im.read_image(out), reference),
                           "threads": args.threads, "commit": commit,
                           "machine": f"{env['cpu']}, {env['nproc']} cores, {env['mem_gib']} GiB"}
                    print(row, flush=True)
                    rows.append(row)
    # Rows of configurations not run this time stay (a few at a time fit a busy machine).
    csv_path = ROOT / "bench" / "results" / "ic_guards.csv"
    if csv_path.exists():
        with csv_path.open() as f:
            done = {(x["scene"], x["setting"], x["guards"]) for x in rows}
            rows = [x for x in csv.DictReader(f) if (x["scene"], x["setting"], x["guards"]) not in done] + rows
    if not args.table_only:
        with csv_path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

    def med(scene, setting, guards, key):
        values = [float(x[key]) for x in rows if (x["scene"], x["setting"], x["guards"]) == (scene, setting, guards)]
        return statistics.median(values) if values else float("nan")

    scenes = list(dict.fromkeys(x["scene"] for x in rows))
    lines = [f"{args.size}x{args.size}, 1 spp at pixel centres, {args.threads} threads, medians of "
             f"{args.runs}; reference: `path -lr N -lw 0 -pj 0` for `-ab N` at {args.ref_spp} spp; "
             f"commit {', '.join(sorted({x['commit'] for x in rows}))}; {env['cpu']}.", "",
             "| scene | setting | guards | seconds | records | relMSE | bias |", "|---|---|---|---|---|---|---|"]
    for scene in scenes:
        for setting in SETTINGS:
            for guards in GUARDS:
                if med(scene, setting, guards, "seconds") != med(scene, setting, guards, "seconds"):
                    continue  # not run
                lines.append(f"| {scene} | {setting} | {guards} | {med(scene, setting, guards, 'seconds'):.2f} | "
                             f"{med(scene, setting, guards, 'records'):.0f} | {med(scene, setting, guards, 'relmse'):.5f} | "
                             f"{100 * med(scene, setting, guards, 'bias'):+.1f} % |")
    (ROOT / "bench" / "results" / "ic_guards.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(scenes), figsize=(4 * len(scenes), 3.6), squeeze=False)
    markers = dict(zip(GUARDS, "ox^sDv"))  # one per guard set (zip would drop the rest)
    for ax, scene in zip(axes[0], scenes):
        for setting, colour in (("default", "tab:blue"), ("careful", "tab:red")):
            for guards in GUARDS:
                ax.scatter(med(scene, setting, guards, "seconds"), med(scene, setting, guards, "relmse"),
                           marker=markers[guards], color=colour,
                           label=f"{setting}: {guards}" if scene == scenes[0] else None)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(scene)
        ax.set_xlabel("seconds")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("relMSE vs path reference")
    fig.legend(loc="lower center", ncol=4, fontsize=7)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(ROOT / "bench" / "results" / "ic_guards.png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
