#!/bin/sh
# Seed corpus for radiance_binary_fuzz: the shared scenes' octrees up to 64 KiB (frozen,
# from oconv -f), a frozen and an unfrozen octree and a mesh made by Radiance's oconv and
# obj2mesh when pyradiance's binaries are found, and the octrees and meshes that the fuzz
# binary writes itself (ROD_WRITE_BINARY_SEEDS) when it is built.
# Usage: fuzz/make_binary_seeds.sh [fuzz_binary] [corpus_dir]
#   defaults: build/fuzz/fuzz/radiance_binary_fuzz, build/fuzz/corpus/radiance_binary
# Radiance's binaries: $ROD_RADIANCE_BIN, else pyradiance's in bench/.venv, else $PATH.
# The shared scenes are ../shared/scenes beside the checkout, or $ROD_SHARED_SCENES.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
scenes=${ROD_SHARED_SCENES:-$(dirname "$root")/shared/scenes}
binary=${1:-$root/build/fuzz/fuzz/radiance_binary_fuzz}
out=${2:-$root/build/fuzz/corpus/radiance_binary}
mkdir -p "$out"

if [ -d "$scenes" ]; then
  find "$scenes" -type f \( -name '*.oct' -o -name '*.rtm' \) -size -65k | sort | while IFS= read -r file; do
    name=$(printf '%s' "${file#"$scenes"/}" | tr '/ ' '__')
    cp "$file" "$out/$name"
    chmod u+w "$out/$name"
  done
else
  echo "make_binary_seeds.sh: no shared scenes at $scenes (skipped)" >&2
fi

# Where Radiance's oconv and obj2mesh are.
radbin=""
for dir in ${ROD_RADIANCE_BIN:-} "$root"/bench/.venv/lib/python3*/site-packages/pyradiance/bin; do
  if [ -x "$dir/oconv" ] && [ -x "$dir/obj2mesh" ]; then
    radbin=$dir
    break
  fi
done
if [ -z "$radbin" ] && command -v oconv >/dev/null 2>&1 && command -v obj2mesh >/dev/null 2>&1; then
  radbin=$(dirname "$(command -v oconv)")
fi

if [ -n "$radbin" ]; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  cat > "$work/scene.rad" <<'SCENE'
void plastic red 0 0 5 .5 .1 .1 .02 .05
red polygon red 0 0 9 0 0 0 1 0 0 0 1 0
void plastic blue 0 0 5 .1 .1 .5 .01 .02
void alias red2 red
blue alias red3 red
inherit alias red4 blue
red3 sphere ball 0 0 4 1 2 3 .5
red4 cone funnel 0 0 8 0 0 0 0 0 1.5 1 .25
red2 ring disc 0 0 8 0 0 -1 0 0 1 0 2.5
void glow lamp 0 0 4 10 9 8 0
lamp source sun 0 0 4 .3 .2 .9 .53
SCENE
  cat > "$work/materials.rad" <<'MATS'
void plastic red 0 0 5 .5 .1 .1 0 0
void plastic blue 0 0 5 .1 .1 .5 0 0
MATS
  cat > "$work/tiny.obj" <<'OBJ'
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0.5
vt 0 0
vt 1 0
vt 1 1
vn 0 0 1
vn 0.6 0 0.8
usemtl red
f 1/1/1 2/2/1 3/3/2
usemtl blue
f 1 3 4
OBJ
  (cd "$work" && "$radbin/oconv" -f scene.rad > frozen.oct && "$radbin/oconv" scene.rad > unfrozen.oct &&
    "$radbin/obj2mesh" -a materials.rad tiny.obj tiny.rtm)
  cp "$work/frozen.oct" "$out/oconv_frozen.oct"
  cp "$work/unfrozen.oct" "$out/oconv_unfrozen.oct"
  cp "$work/tiny.rtm" "$out/obj2mesh_tiny.rtm"
else
  echo "make_binary_seeds.sh: no oconv and obj2mesh (set ROD_RADIANCE_BIN; skipped)" >&2
fi

if [ -x "$binary" ]; then
  ROD_WRITE_BINARY_SEEDS="$out" "$binary"
else
  echo "make_binary_seeds.sh: no fuzz binary at $binary (cmake --build <dir> --target radiance_binary_fuzz; skipped)" >&2
fi
count=$(find "$out" -type f | wc -l)
echo "make_binary_seeds.sh: $count seed files in $out"
