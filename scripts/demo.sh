#!/usr/bin/env bash
# Installs the Debian packages, builds the `release` preset and renders the demo scene
# through an embedded farm (a scheduler in the rod process, two local rod-worker
# processes) to out/demo.exr and out/demo.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian12.sh
cmake --preset release
cmake --build --preset release -j "$(nproc)" --target rod rod-worker rod-server
mkdir -p out
./build/release/client/rod farm --workers 2 scenes/demo/demo.rad -vf scenes/demo/demo.vf -x 480 -y 360 \
  --spp 32 -lr -1 -o out/demo.exr -o out/demo.png --stats out/demo-stats.json
echo "demo: $(pwd)/out/demo.exr (linear HDR), $(pwd)/out/demo.png (preview), $(pwd)/out/demo-stats.json"
