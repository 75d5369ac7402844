#!/usr/bin/env bash
# Installs the Debian packages, builds the `ci` preset and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian12.sh
cmake --preset ci
cmake --build --preset ci -j "$(nproc)"
ctest --preset ci
