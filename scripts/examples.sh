#!/usr/bin/env bash
# The main job on the bundled samples (samples/, CMU and Tencent Labrador): build a
# dataset from them, print its tables, augment it (rest poses, mirror, topology), export a
# cleaned and an augmented clip back to BVH, and describe and convert each raw file. Everything goes to out/examples/.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --locked --quiet
uvu=./target/debug/uvu
out=out/examples
rm -rf "$out"
mkdir -p "$out/raw"
$uvu build --source bvh --input samples --pipeline pipelines/samples.toml --out "$out/dataset"
$uvu stats --data "$out/dataset"
$uvu export --data "$out/dataset" --clip "bvh/cmu_02_01_walk#0" -o "$out/cmu_02_01_walk_clean.bvh"
$uvu info "$out/cmu_02_01_walk_clean.bvh"
$uvu augment --data "$out/dataset" --out "$out/augmented" --rest-pose 2 --mirror --topology 2
$uvu export --data "$out/augmented" --clip "bvh/cmu_02_01_walk#0+mirror#0" -o "$out/cmu_02_01_walk_mirrored.bvh"
for f in samples/*.bvh; do
    name=$(basename "$f" .bvh)
    $uvu info "$f" --json > "$out/raw/$name.json"
    $uvu convert "$f" -o "$out/raw/$name.bvh"
done
echo "wrote the dataset to $out/dataset and the files to $out/"
