"""What every bench row records about its run: the machine and the commit."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path


def machine() -> dict:
    """nproc, the CPU's model name and the memory in GiB, from /proc."""
    model, mem_gib = "unknown CPU", 0.0
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem_gib = int(line.split()[1]) / 2**20
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": model, "mem_gib": round(mem_gib, 1)}


def git_commit(root: Path) -> str:
    """Short commit of `root`, with -dirty when lib/, client/, proto/, server/, worker/ or CMakeLists.txt differ."""
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "lib", "client", "proto", "server", "worker", "CMakeLists.txt"],
                               capture_output=True, text=True).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (subprocess.CalledProcessError, FileNotFoundError):
        return "none"


def load1() -> float:
    """The 1-minute load average (0 where the OS has none)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return 0.0


def content_hash(files: list[Path], settings: dict, length: int = 12) -> str:
    """sha256 over the files' names and bytes and the settings (JSON): a result's identity."""
    import hashlib
    import json

    h = hashlib.sha256()
    for f in files:
        h.update(Path(f).name.encode())
        h.update(Path(f).read_bytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    return h.hexdigest()[:length]


def read_csv(path: Path) -> list[dict]:
    """Rows of a CSV with a header as dicts of strings; [] when the file is missing."""
    import csv

    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    """Write rows (missing keys empty, extra keys dropped) atomically through a .tmp file."""
    import csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in columns})
    tmp.replace(path)


def file_sha256(path: Path, length: int = 12) -> str:
    """The first `length` hex digits of the sha256 of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:length]
