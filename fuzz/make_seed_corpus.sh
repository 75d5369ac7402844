#!/bin/sh
# Seed corpus for radiance_parser_fuzz: every text file of the shared scenes (scene files,
# .norm, .rad, .mat, .cal, view files) up to 64 KiB, one corpus file each.
# Usage: fuzz/make_seed_corpus.sh [corpus_dir]   (default: build/fuzz/corpus/radiance_parser)
# The shared scenes are ../shared/scenes beside the checkout, or $ROD_SHARED_SCENES.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
scenes=${ROD_SHARED_SCENES:-$(dirname "$root")/shared/scenes}
out=${1:-$root/build/fuzz/corpus/radiance_parser}
if [ ! -d "$scenes" ]; then
  echo "make_seed_corpus.sh: no shared scenes at $scenes" >&2
  exit 1
fi
mkdir -p "$out"
count=0
find "$scenes" -type f -size -65k | sort | while IFS= read -r file; do
  # Text files only: grep -I treats a file with NUL bytes as binary.
  if grep -Iq . "$file"; then
    name=$(printf '%s' "${file#"$scenes"/}" | tr '/ ' '__')
    cp "$file" "$out/$name"
  fi
done
count=$(find "$out" -type f | wc -l)
echo "make_seed_corpus.sh: $count seed files in $out"
