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
    """Short commit of `root`, with -dirty when lib/, client/ or CMakeLists.txt differ."""
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "lib", "client", "CMakeLists.txt"],
                               capture_output=True, text=True).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (subprocess.CalledProcessError, FileNotFoundError):
        return "none"
