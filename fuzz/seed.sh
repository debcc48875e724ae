#!/usr/bin/env bash
# Builds the fuzz targets' seed corpora from files the repository already
# holds (so none is committed twice): every glTF/GLB sample model and
# bad-input case for `gltf`, every RON scene and test scene for `ron`, and
# both, each behind the byte that picks its format, for `propagate`. Also
# adds every input that ever crashed a target (tests/data/fuzz/).
set -euo pipefail
cd "$(dirname "$0")/.."
out=fuzz/corpus
rm -rf "$out"
mkdir -p "$out/gltf" "$out/ron" "$out/propagate"
n=0
while IFS= read -r -d '' f; do
  n=$((n + 1))
  cp "$f" "$out/gltf/seed-$n"
  { printf '\x01'; cat "$f"; } > "$out/propagate/seed-gltf-$n"
done < <(find scenes tests/data -type f \( -name '*.gltf' -o -name '*.glb' \) -print0)
while IFS= read -r -d '' f; do
  n=$((n + 1))
  cp "$f" "$out/ron/seed-$n"
  { printf '\x00'; cat "$f"; } > "$out/propagate/seed-ron-$n"
done < <(find scenes tests/data -type f -name '*.ron' -print0)
for t in gltf ron propagate; do
  if [ -d "tests/data/fuzz/$t" ]; then
    cp tests/data/fuzz/"$t"/* "$out/$t/" 2>/dev/null || true
  fi
done
echo "seed corpora: $(ls "$out/gltf" | wc -l) glTF, $(ls "$out/ron" | wc -l) RON, $(ls "$out/propagate" | wc -l) propagate"
