#!/usr/bin/env python3
"""The paper's Fig. 6 analogue (Debattista et al. 2005; issue #5): building the
irradiance cache of a first frame, time against workers, for the cache modes none,
centralised and distributed, over shaped links.

Each worker runs in its own network namespace, joined to the scheduler's by a veth pair
on a bridge (10.77.0.0/24; the scheduler listens on 10.77.0.1). Both ends of every veth
are shaped with `tc qdisc ... tbf` to --rates (100 Mbit/s like the paper's Fast Ethernet,
and 1 Gbit/s); worker-to-worker traffic (distributed mode) crosses two shaped links.
This kernel has tbf and htb but no netem: --delay-ms D adds latency with delay_proxy.py
instead, D each way on every link: one proxy in front of the scheduler (the workers connect
to it) and one in each worker's namespace in front of its CachePeerService (rod-worker
--peer-listen 127.0.0.1:P --peer-advertise its address's proxy), so a round trip between
any two parties takes 2 D more. Each worker gets a fixed
CPU share (a cgroup-v1 cpu quota of 2 cores / --max-workers, one render thread), so that
N workers have N shares and the 2 cores are never oversubscribed: N = --max-workers uses
the whole machine.

The job: the corridor's first view, `ic -ab --ab` (1), uniform --spp, --size, --tiles, a cold
cache, --ic-buffer records per exchange. Reported per run: the frame's seconds (first
lease to assembled frame), records computed by all workers (stats.json, tiles kept),
records the scheduler holds, the extra records over the single worker's run of the same
mode (duplicates: records computed again because a worker did not yet have another's),
and bytes exchanged (rod-worker --stats: with the scheduler and with peers).

Needs root (ip netns, tc, cgroups). Rows: bench/results/farm_network.csv, chart
farm_network.png. Usage (repository root):
  bench/.venv/bin/python bench/farm_network.py [--workers 1,2,4,8] [--rates 100mbit,1gbit]
"""
from __future__ import annotations

import argparse
import json
import select
import shutil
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
ROD, SERVER, WORKER = BUILD / "client" / "rod", BUILD / "server" / "rod-server", BUILD / "worker" / "rod-worker"
RESULTS = ROOT / "bench" / "results"
CORRIDOR = ROOT / "scenes" / "corridor"
CGROUP = Path("/sys/fs/cgroup/cpu")
BRIDGE, HOST_IP = "rodbr0", "10.77.0.1"
COLUMNS = ["mode", "rate", "workers", "run", "frame_seconds", "records_made", "cache_records", "duplicates",
           "bytes_scheduler", "bytes_peers", "bytes_total", "tiles_rendered_twice", "cpu_share",
           "delay_ms", "commit", "machine"]


def sh(*cmd: str, check: bool = True) -> None:
    subprocess.run(list(cmd), check=check, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def teardown(n: int) -> None:
    for i in range(1, n + 1):
        sh("ip", "netns", "del", f"rodw{i}", check=False)
        sh("ip", "link", "del", f"rodh{i}", check=False)
        cg = CGROUP / f"rodw{i}"
        if cg.exists():
            cg.rmdir()
    sh("ip", "link", "del", BRIDGE, check=False)


def burst(rate: str) -> str:
    # tbf needs a bucket of at least rate / HZ; 1 ms of the rate, and at least 64 kB.
    bits = float(rate.rstrip("bit").replace("m", "e6").replace("g", "e9"))
    return f"{max(64_000, int(bits / 8 / 1000))}b"


def setup(n: int, rate: str, share: float) -> None:
    teardown(n)
    sh("ip", "link", "add", BRIDGE, "type", "bridge")
    sh("ip", "addr", "add", f"{HOST_IP}/24", "dev", BRIDGE)
    sh("ip", "link", "set", BRIDGE, "up")
    for i in range(1, n + 1):
        ns, host, inner = f"rodw{i}", f"rodh{i}", f"rodn{i}"
        sh("ip", "netns", "add", ns)
        sh("ip", "link", "add", host, "type", "veth", "peer", "name", inner)
        sh("ip", "link", "set", inner, "netns", ns)
        sh("ip", "link", "set", host, "master", BRIDGE)
        sh("ip", "link", "set", host, "up")
        sh("ip", "netns", "exec", ns, "ip", "addr", "add", f"10.77.0.{10 + i}/24", "dev", inner)
        sh("ip", "netns", "exec", ns, "ip", "link", "set", inner, "up")
        sh("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up")
        for where in ([], ["ip", "netns", "exec", ns]):
            dev = host if not where else inner
            sh(*where, "tc", "qdisc", "add", "dev", dev, "root", "tbf", "rate", rate, "burst", burst(rate),
               "latency", "100ms")
        cg = CGROUP / ns
        cg.mkdir(exist_ok=True)
        (cg / "cpu.cfs_period_us").write_text("100000")
        (cg / "cpu.cfs_quota_us").write_text(str(int(100000 * share)))


PROXY = Path(__file__).resolve().parent / "delay_proxy.py"
PEER_PORT, PEER_PROXY_PORT = 47000, 47001  # inside each worker's namespace (--delay-ms)


def start_proxy(listen: str, target: str, delay_ms: float, started: list, netns: str | None = None
                ) -> tuple[subprocess.Popen, int]:
    """delay_proxy.py from `listen` to `target` (in `netns` when given), added to `started`
    at once (so the caller stops it whatever happens next), and the port it bound."""
    cmd = [sys.executable, str(PROXY), listen, target, str(delay_ms)]
    if netns:
        cmd = ["nsenter", f"--net=/run/netns/{netns}", *cmd]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    started.append(proc)
    ready, _, _ = select.select([proc.stdout], [], [], 10)  # it binds in well under a second
    line = proc.stdout.readline() if ready else ""
    if not line.startswith("listening on "):
        raise RuntimeError(f"delay_proxy.py {listen} -> {target} did not start within 10 s")
    return proc, int(line.split()[2])


def run_one(mode: str, rate: str, n: int, args, work: Path) -> dict:
    store = work / f"store-{mode}-{rate}-{n}"
    log = work / "server.log"
    server = subprocess.Popen([str(SERVER), "--listen", f"{HOST_IP}:0", "--insecure", "--store", str(store),
                               "-q"], stdout=open(log, "w"), stderr=subprocess.STDOUT)
    port = 0
    for _ in range(400):
        text = log.read_text()
        if "listening on port " in text:
            port = int(text.split("listening on port ")[1].split(",")[0])
            break
        time.sleep(0.05)
    addr = f"{HOST_IP}:{port}"
    proxies, workers = [], []
    out = work / "results"
    try:  # whatever fails, no proxy, worker or scheduler outlives the run
        workers_addr = addr  # where the workers reach the scheduler
        if args.delay_ms > 0:
            proxy, proxy_port = start_proxy(f"{HOST_IP}:0", addr, args.delay_ms, proxies)
            workers_addr = f"{HOST_IP}:{proxy_port}"
        for i in range(1, n + 1):
            ns, stats, ip = f"rodw{i}", work / f"w{i}.json", f"10.77.0.{10 + i}"
            stats.unlink(missing_ok=True)
            peer = f"--peer-listen {ip}:0"
            if args.delay_ms > 0:
                start_proxy(f"{ip}:{PEER_PROXY_PORT}", f"127.0.0.1:{PEER_PORT}", args.delay_ms, proxies, ns)
                peer = f"--peer-listen 127.0.0.1:{PEER_PORT} --peer-advertise {ip}:{PEER_PROXY_PORT}"
            cmd = (f"echo $$ > {CGROUP / ns / 'cgroup.procs'}; exec {WORKER} --server {workers_addr} --id w{i} "
                   f"--threads 1 {peer} --insecure --cache-dir {work / f'cache{i}'} --stats {stats} -q")
            # nsenter, not `ip netns exec`: the latter mounts a fresh /sys, without the cgroups.
            workers.append(subprocess.Popen(["nsenter", f"--net=/run/netns/{ns}", "sh", "-c", cmd]))
        shutil.rmtree(out, ignore_errors=True)
        submit = [str(ROD), "submit", "corridor.rad", "-vf", "corridor.vf", "-x", str(args.size), "-y",
                  str(args.size), "--spp", str(args.spp), "--method", "ic", "-ab", str(args.ab), "--cache", mode,
                  "--ic-buffer", str(args.ic_buffer), "--tiles", str(args.tiles), "-q", "--server", addr]
        job = subprocess.run(submit, cwd=CORRIDOR, capture_output=True, text=True, check=True).stdout.strip()
        subprocess.run([str(ROD), "watch", job, "-q", "--server", addr], cwd=CORRIDOR, check=True,
                       stdout=subprocess.DEVNULL)
        subprocess.run([str(ROD), "fetch", job, "-o", str(out), "--server", addr], check=True,
                       stdout=subprocess.DEVNULL)
    finally:
        # The workers first (they send what their buffers hold), then the scheduler, then
        # the proxies between them.
        for proc in (*workers, server, *proxies):
            if proc.poll() is None:
                proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    stats = json.loads((out / "stats.json").read_text())
    frame = stats["frames"][0]
    b_sched = b_peers = 0
    for i in range(1, n + 1):
        s = json.loads((work / f"w{i}.json").read_text())
        b_sched += s["scheduler"]["bytes_sent"] + s["scheduler"]["bytes_received"]
        b_peers += s.get("peers", {}).get("bytes_sent", 0)
    return {"mode": mode, "rate": rate, "workers": n, "frame_seconds": frame["seconds"],
            "records_made": frame.get("records_made", 0), "cache_records": stats.get("cache_records", 0),
            "bytes_scheduler": b_sched, "bytes_peers": b_peers, "bytes_total": b_sched + b_peers,
            "tiles_rendered_twice": stats.get("tiles_rendered_twice", 0)}


def chart(rows: list[dict], path: Path, ab: int) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    rates = sorted({r["rate"] for r in rows})
    fig, axes = plt.subplots(1, len(rates), figsize=(5.5 * len(rates), 4.2), squeeze=False)
    for ax, rate in zip(axes[0], rates):
        for mode, marker in (("none", "o"), ("centralised", "s"), ("distributed", "^")):
            counts = sorted({int(r["workers"]) for r in rows if r["rate"] == rate and r["mode"] == mode})
            pts = [(n, statistics.median(float(r["frame_seconds"]) for r in rows
                                         if r["rate"] == rate and r["mode"] == mode and int(r["workers"]) == n))
                   for n in counts]
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, label=mode)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("workers (each 1/8 of this 2-core machine)")
        ax.set_ylabel("seconds to render the first frame (cold cache)")
        delays = {float(r.get("delay_ms") or 0) for r in rows if r["rate"] == rate}
        latency = f", +{max(delays):g} ms each way" if max(delays, default=0) > 0 else ""
        ax.set_title(f"corridor 1st frame, ic -ab {ab}, links {rate}{latency}")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", default="1,2,4,8")
    ap.add_argument("--rates", default="100mbit,1gbit")
    ap.add_argument("--modes", default="none,centralised,distributed")
    ap.add_argument("--max-workers", type=int, default=8)
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--spp", type=int, default=1)
    ap.add_argument("--tiles", type=int, default=64)
    ap.add_argument("--ic-buffer", type=int, default=64)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--ab", type=int, default=1, help="ambient bounces of the job")
    ap.add_argument("--delay-ms", type=float, default=0,
                    help="one-way latency added to every link by delay_proxy.py (0: none)")
    ap.add_argument("--tag", default="", help="suffix of the CSV and chart names (e.g. _ab2)")
    ap.add_argument("--chart-only", action="store_true", help="redraw the chart from farm_network.csv")
    args = ap.parse_args()
    if args.chart_only:
        chart(bench_env.read_csv(RESULTS / f"farm_network{args.tag}.csv"), RESULTS / f"farm_network{args.tag}.png", args.ab)
        return
    counts = [int(x) for x in args.workers.split(",")]
    share = 2.0 / args.max_workers
    rows = []
    work = Path(tempfile.mkdtemp(prefix="rod-net-"))
    try:
        for rate in args.rates.split(","):
            for run in range(args.runs):
                for n in counts:
                    setup(n, rate, share)
                    for mode in args.modes.split(","):
                        row = run_one(mode, rate, n, args, work)
                        row.update({"run": run, "cpu_share": share, "delay_ms": args.delay_ms,
                                    "commit": bench_env.git_commit(ROOT),
                                    "machine": json.dumps(bench_env.machine())})
                        print(json.dumps(row), flush=True)
                        rows.append(row)
                    teardown(n)
    finally:
        teardown(max(counts))
        shutil.rmtree(work, ignore_errors=True)
    for r in rows:  # against the single worker's run of the same mode, rate and run
        one = [x for x in rows if x["mode"] == r["mode"] and x["rate"] == r["rate"] and x["run"] == r["run"]
               and int(x["workers"]) == 1]
        r["duplicates"] = int(r["records_made"]) - int(one[0]["records_made"]) if one else ""
    bench_env.write_csv(RESULTS / f"farm_network{args.tag}.csv", rows, COLUMNS)
    chart(rows, RESULTS / f"farm_network{args.tag}.png", args.ab)


if __name__ == "__main__":
    main()
