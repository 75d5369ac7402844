#!/usr/bin/env bash
# Rays/s on the office (the largest shared scene that loads): RoD's path tracing and hit
# queries next to raw rtcIntersect1 on the same Embree scene. Needs the bench venv
# (bash bench/setup_venv.sh) for Radiance's generators, and a release build with
# ROD_BUILD_BENCH=ON. Prints Google Benchmark's table; medians of 5 repetitions.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${ROD_BUILD_DIR:-$root/build/release}/bench/rays_bench"
rad="$(ls -d "$root"/bench/.venv/lib/python3*/site-packages/pyradiance | head -1)"
shared="${ROD_SHARED_SCENES:-$root/../shared/scenes}"
cd "$shared/office/obj/office"
PATH="$rad/bin:$PATH" RAYPATH=".:../../lib" "$bin" --allow-commands --view ../../office.vf \
  model.b90 desk misc window blinds lights lamp picture \
  --benchmark_repetitions=5 --benchmark_report_aggregates_only=true "$@" 2> >(grep -v warning >&2)
