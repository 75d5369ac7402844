#!/usr/bin/env bash
# Create (or update) bench/.venv with the pinned packages of bench/requirements.txt.
# Idempotent: an existing venv is reused; pip skips what is already installed.
# Usage: bash bench/setup_venv.sh        (PYTHON=/usr/bin/python3 to choose the interpreter)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$here/.venv"
python="${PYTHON:-python3}"

if [[ ! -x "$venv/bin/python" ]]; then
  echo "creating $venv with $("$python" --version 2>&1)"
  "$python" -m venv "$venv" || {
    echo "python3 -m venv failed: on Debian install python3-venv (apt-get install python3-venv)" >&2
    exit 1
  }
fi

if ! "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
      -r "$here/requirements.txt"; then
  echo "pip install -r $here/requirements.txt failed" >&2
  exit 1
fi

"$venv/bin/python" - <<'PY'
import importlib.metadata as md, os, subprocess, sys
for name in ["mitsuba", "drjit", "pyradiance", "flip-evaluator", "numpy", "matplotlib",
             "OpenEXR", "pillow"]:
    print(f"{name:15s} {md.version(name)}")
print(f"{'python':15s} {sys.version.split()[0]}")
import mitsuba as mi
mi.set_variant("scalar_rgb")
print(f"{'mitsuba variant':15s} {mi.variant()}")
import pyradiance
root = os.path.dirname(pyradiance.__file__)
rpict = os.path.join(root, "bin", "rpict")
out = subprocess.run([rpict, "-version"], capture_output=True, text=True)
print(f"{'rpict':15s} {out.stdout.strip() or out.stderr.strip()}")
print(f"{'radiance bin':15s} {os.path.join(root, 'bin')}")
print(f"{'RAYPATH lib':15s} {os.path.join(root, 'lib')}")
PY
