#!/usr/bin/env python3
"""The render farm on this machine (issue #5): scaling over workers, and a fault run.

scaling   `rod farm --workers N --worker-threads 1` for N = 1, 2 (each worker with one
          core of this 2-core machine) on a selective corridor frame (--size, combined
          importance, --task 'task_*', 1..5 rays per pixel, 64 kd tiles), for `path` and
          for `ic -ab 1` with the centralised cache (cold: the frame builds its cache).
          Also path-walk10: the first 10 frames of the corridor's view path in one job.
          Time = the frame's seconds in stats.json (first lease to assembled frame: what
          the workers share; for the walk, the job's: first lease to last frame), and the
          rod process's wall clock. --runs runs each, N
          interleaved; medians. Parallel efficiency = t(1) / (2 t(2)). It is split in two:
          busy = the workers' seconds in the tiles kept / (N t), the share of the workers'
          time the farm kept filled; and slowdown = the tiles' seconds at 2 workers / at 1,
          what two renders side by side cost each other on this machine's 2 cores.
          efficiency = busy(2) / busy(1) / slowdown.
fault     a --fault-frames-frame job (path, the corridor's view path, --fault-size) on a
          rod-server and 2 rod-workers as processes: every --kill-every seconds one worker
          is killed with SIGKILL and started again; once, half-way, the scheduler is
          killed with SIGKILL and started again on the same store. Reports frames lost
          (frames not assembled), tiles rendered twice and leases the restarted scheduler
          handed out, and checks every frame against a `rod render` of the same frame
          (bit-identical for path).

Rows go to bench/results/farm.csv; farm_scaling.md has the scaling table. `table --csv F`
prints that table again from the scaling rows of a stored CSV. Usage (repository root):
  nice -n 5 bench/.venv/bin/python bench/farm_bench.py scaling
  nice -n 5 bench/.venv/bin/python bench/farm_bench.py fault
  bench/.venv/bin/python bench/farm_bench.py table --csv bench/results/farm_scaling_busy_amd_epyc.csv
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "release"
ROD = BUILD / "client" / "rod"
SERVER = BUILD / "server" / "rod-server"
WORKER = BUILD / "worker" / "rod-worker"
RESULTS = ROOT / "bench" / "results"
CORRIDOR = ROOT / "scenes" / "corridor"
COLUMNS = ["bench", "method", "workers", "run", "frame_seconds", "wall_seconds", "scheduler_seconds", "tile_seconds",
           "records_made",
           "cache_records", "tiles", "tiles_rendered_twice", "tiles_leased", "frames", "frames_lost", "worker_kills",
           "scheduler_kills", "leases_after_restart", "bit_identical_frames", "commit", "machine", "load1"]


def scaling(args) -> list[dict]:
    rows = []
    walk = ["--view-path", "corridor.vpath", "--frames", "1:10"]
    methods = {"path": [], "ic": ["--method", "ic", "-ab", "1", "--cache", "centralised"], "path-walk10": walk}
    for run in range(args.runs):
        for method, extra in methods.items():
            for workers in (1, 2):
                with tempfile.TemporaryDirectory() as tmp:
                    stats = Path(tmp) / "stats.json"
                    view = [] if "walk" in method else ["-vf", "corridor.vf"]
                    out = "out_%04d.exr" if "walk" in method else "out.exr"
                    cmd = [str(ROD), "farm", "--workers", str(workers), "--worker-threads", "1", "corridor.rad",
                           *view, "-x", str(args.size), "-y", str(args.size),
                           "--importance", "combined", "--task", "task_*", "--max-rpp", "5", "--tiles", "64",
                           "-q", "-o", str(Path(tmp) / out), "--stats", str(stats), *extra]
                    t0 = time.monotonic()
                    subprocess.run(cmd, cwd=CORRIDOR, check=True)
                    wall = time.monotonic() - t0
                    s = json.loads(stats.read_text())
                    f = s["frames"][0]
                    # One frame: its seconds; a sequence: the job's (first lease to last frame).
                    row = {"bench": "scaling", "method": method, "workers": workers, "run": run,
                           "frame_seconds": s["seconds"] if "walk" in method else f["seconds"], "wall_seconds": wall, "records_made": f.get("records_made", 0),
                           "cache_records": s.get("cache_records", 0), "tiles": f["tiles"],
                           "tiles_rendered_twice": s.get("tiles_rendered_twice", 0),
                           "scheduler_seconds": sum(x.get("seconds_planning", 0) + x.get("seconds_assembly", 0)
                                                    for x in s["frames"]),
                           "tile_seconds": sum(x.get("seconds_rendering", 0) for x in s["frames"]),
                           "commit": bench_env.git_commit(ROOT), "machine": json.dumps(bench_env.machine()),
                           "load1": bench_env.load1()}
                    print(json.dumps(row), flush=True)
                    rows.append(row)
    return rows


def summarise_scaling(rows: list[dict]) -> str:
    out = ["| method | 1 worker: frame s | 2 workers: frame s | efficiency (frame) | 1 worker: wall s | "
           "2 workers: wall s | efficiency (wall) | records made 1 / 2 | scheduler's planning + assembly s, 1 / 2 | "
           "busy 1 / 2 (runs with tile s) | slowdown (same runs) | efficiency, median of the runs |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for method in ("path", "ic", "path-walk10"):
        mine = [r for r in rows if r["method"] == method]
        if not {1, 2} <= {int(r["workers"]) for r in mine}:
            out.append(f"| {method} | (no run with both 1 and 2 workers) |" + " |" * 10)
            continue

        def med(w, key):
            return statistics.median(float(r[key]) for r in mine if int(r["workers"]) == w)
        f1, f2, w1, w2 = med(1, "frame_seconds"), med(2, "frame_seconds"), med(1, "wall_seconds"), med(2, "wall_seconds")
        r1, r2 = med(1, "records_made"), med(2, "records_made")
        s1, s2 = med(1, "scheduler_seconds"), med(2, "scheduler_seconds")
        # Each run's own 1 : 2 pair (run in turn), as well as the ratio of the medians.
        by_run = {}
        for r in mine:
            by_run.setdefault(r["run"], {})[int(r["workers"])] = r
        pairs = [p for p in by_run.values() if 1 in p and 2 in p]
        runs = (statistics.median(float(p[1]["frame_seconds"]) / (2 * float(p[2]["frame_seconds"])) for p in pairs)
                if pairs else float("nan"))
        # busy and slowdown: medians over the runs that kept the tiles' seconds (older rows did not).
        timed = [p for p in pairs if all(p[w].get("tile_seconds") not in (None, "") for w in (1, 2))]
        if timed:
            def busy(w):
                return statistics.median(float(p[w]["tile_seconds"]) / (w * float(p[w]["frame_seconds"])) for p in timed)
            slowdown = statistics.median(float(p[2]["tile_seconds"]) / float(p[1]["tile_seconds"]) for p in timed)
            split = f"{100 * busy(1):.1f} / {100 * busy(2):.1f} % | {slowdown:.3f}"
        else:
            split = "– | –"
        out.append(f"| {method} | {f1:.2f} | {f2:.2f} | {100 * f1 / (2 * f2):.1f} % | {w1:.2f} | {w2:.2f} | "
                   f"{100 * w1 / (2 * w2):.1f} % | {r1:.0f} / {r2:.0f} | {s1:.2f} / {s2:.2f} | {split} | "
                   f"{100 * runs:.1f} % |")
    return "\n".join(out)


class Proc:
    """A child process with its output in a log file."""

    def __init__(self, cmd: list[str], log: Path):
        self.cmd, self.log = cmd, log
        self.p = subprocess.Popen(cmd, stdout=open(log, "ab"), stderr=subprocess.STDOUT)

    def kill9(self):
        self.p.send_signal(signal.SIGKILL)
        self.p.wait()

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()


def start_server(store: Path, port: int, log: Path) -> tuple[Proc, int]:
    proc = Proc([str(SERVER), "--listen", f"127.0.0.1:{port}", "--store", str(store), "--lease-seconds", "10",
                 "--heartbeat-seconds", "1"], log)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        text = log.read_text(errors="replace")
        at = text.rfind("listening on port ")
        if at >= 0:
            return proc, int(text[at + 18:].split(",")[0])
        time.sleep(0.05)
    raise RuntimeError("rod-server did not start: " + log.read_text(errors="replace")[-2000:])


def rod_json(args: list[str], cwd: Path) -> str:
    return subprocess.run([str(ROD), *args], cwd=cwd, capture_output=True, text=True, check=True).stdout


def fault(args) -> list[dict]:
    work = Path(tempfile.mkdtemp(prefix="rod-fault-"))
    scene = work / "scene"
    shutil.copytree(CORRIDOR, scene)
    store = work / "store"
    server, port = start_server(store, 0, work / "server.log")
    addr = f"127.0.0.1:{port}"

    def worker(k: int) -> Proc:
        return Proc([str(WORKER), "--server", addr, "--id", f"w{k}", "--threads", "1", "--cache-dir",
                     str(work / f"cache{k}"), "-q"], work / f"worker{k}.log")

    workers = [worker(0), worker(1)]
    render = ["corridor.rad", "--view-path", "corridor.vpath", "--frames", f"1:{args.fault_frames}",
              "-x", str(args.fault_size), "-y", str(args.fault_size), "--spp", str(args.fault_spp), "-lr", "-1",
              "--tiles", "16"]
    job = rod_json(["submit", *render, "-q", "--server", addr], scene).strip()
    t0 = time.monotonic()
    kills, scheduler_kills, next_kill, victim = 0, 0, t0 + args.kill_every, 0
    killed_scheduler = False
    status = {}
    while True:
        time.sleep(0.2)
        try:
            listing = rod_json(["jobs", "--server", addr], scene)
        except subprocess.CalledProcessError:
            continue
        line = next((l for l in listing.splitlines() if l.startswith(job + " ")), "")
        state = line.split()[1] if line else "?"
        frames_done = int(line.split()[2].split("/")[0]) if line else 0
        status = {"state": state, "frames_done": frames_done}
        if state in ("DONE", "FAILED", "CANCELLED"):
            break
        now = time.monotonic()
        if now >= next_kill:
            workers[victim].kill9()
            kills += 1
            workers[victim] = worker(victim)
            victim = 1 - victim
            next_kill = now + args.kill_every
            print(f"t={now - t0:.0f} s: killed and restarted worker w{1 - victim}; {frames_done} frames done", flush=True)
        if not killed_scheduler and frames_done >= args.fault_frames // 2:
            server.kill9()
            scheduler_kills += 1
            killed_scheduler = True
            server, _ = start_server(store, port, work / "server2.log")
            print(f"t={now - t0:.0f} s: killed and restarted the scheduler; {frames_done} frames done", flush=True)
    wall = time.monotonic() - t0
    rod_json(["fetch", job, "-o", str(work / "results"), "--server", addr], scene)
    stats = json.loads((work / "results" / "stats.json").read_text())
    frames = stats["frames"]
    # Every frame against a local render of the same frame (path: bit-identical).
    identical = 0
    subprocess.run([str(ROD), "render", *render, "-o", str(work / "local_%04d.exr"), "-q"], cwd=scene, check=True)
    for f in frames:
        n = f["frame"]
        diff = json.loads(rod_json(["diff", str(work / "results" / f"frame_{n:04d}.exr"),
                                    str(work / f"local_{n:04d}.exr")], scene))
        identical += int(diff["max_abs_error"] == 0)
    for w in workers:
        w.stop()
    server.stop()
    row = {"bench": "fault", "method": "path", "workers": 2, "run": 0, "wall_seconds": wall,
           "frames": args.fault_frames, "frames_lost": args.fault_frames - len(frames),
           "tiles_rendered_twice": stats.get("tiles_rendered_twice", 0),
           "tiles_leased": stats.get("tiles_leased", ""), "worker_kills": kills,
           "scheduler_kills": scheduler_kills,
           "leases_after_restart": stats.get("scheduler", {}).get("leases_this_run", ""),
           "tiles": sum(int(f["tiles"]) for f in frames), "bit_identical_frames": identical,
           "commit": bench_env.git_commit(ROOT), "machine": json.dumps(bench_env.machine()), "load1": bench_env.load1()}
    print(json.dumps(row), flush=True)
    shutil.rmtree(work, ignore_errors=True)
    return [row]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["scaling", "fault", "table"])
    ap.add_argument("--csv", type=Path, help="table: the CSV whose scaling rows to tabulate")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--size", type=int, default=500)
    ap.add_argument("--fault-frames", type=int, default=90)
    ap.add_argument("--fault-size", type=int, default=300)
    ap.add_argument("--fault-spp", type=int, default=16)
    ap.add_argument("--kill-every", type=float, default=30)
    args = ap.parse_args()
    if args.what == "table":
        if not args.csv:
            ap.error("table needs --csv")
        print(summarise_scaling([r for r in bench_env.read_csv(args.csv) if r.get("bench") == "scaling"]))
        return
    rows = scaling(args) if args.what == "scaling" else fault(args)
    csv = RESULTS / "farm.csv"
    old = [r for r in bench_env.read_csv(csv) if r.get("bench") != args.what]
    bench_env.write_csv(csv, old + rows, COLUMNS)
    if args.what == "scaling":
        table = summarise_scaling(rows)
        print(table)
        (RESULTS / "farm_scaling.md").write_text(table + "\n")


if __name__ == "__main__":
    main()
