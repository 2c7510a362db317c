#!/usr/bin/env bash
# The main job on the bundled samples (samples/, CMU and Tencent Labrador): build a
# dataset from them, print its tables, augment it (rest poses, mirror, topology), export a
# cleaned and an augmented clip back to BVH, describe and convert each raw file (BVH, FBX,
# GLB), then run the shipped tokenizer: tokenize, decode, transfer a walk onto the dog,
# reconstruct, generate from a caption and in between two walks, draw pictures (uvu
# render), and evaluate both shipped tokenizers on the dataset. The name embeddings of the
# build and the model commands need the Python side's ONNX Runtime and text encoder:
# scripts/setup-python.sh (idempotent) makes them first, while nothing else runs.
# Everything goes to out/examples/.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup-python.sh
cargo build --locked --quiet --bin uvu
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
for f in samples/*.bvh samples/*.fbx samples/*.glb; do
    name=$(basename "$f")
    $uvu info "$f" --json > "$out/raw/$name.json"
    $uvu convert "$f" -o "$out/raw/$name.bvh"
done
walk=samples/cmu_02_01_walk.bvh
dog=samples/labrador_walkrun_007_first120.bvh
$uvu tokenize "$walk" -o "$out/walk.codes.json"
$uvu decode "$out/walk.codes.json" --skeleton "$walk" -o "$out/walk_decoded.bvh"
$uvu transfer "$walk" --to "$dog" -o "$out/walk_on_dog.bvh"
$uvu reconstruct "$dog" -o "$out/dog_reconstructed.bvh"
$uvu reconstruct "$walk" -o "$out/walk_reconstructed.bvh"
# Text to motion (models/generator) on both skeletons, and a walk between the two walks.
$uvu generate "walk, active" --skeleton "$walk" --seconds 4 -o "$out/generated_walk.bvh"
$uvu generate "walk, active" --skeleton "$dog" --seconds 4 -o "$out/generated_walk_on_dog.bvh"
$uvu inbetween "$walk" samples/cmu_07_12_brisk_walk.bvh --frames 30 --text "walk" -o "$out/between.bvh"
# Pictures (uvu render): the cleaned walk, its mirror and its transfer onto the dog, four
# poses each (README: docs/examples.png), and the walk against its reconstruction, joints
# coloured by their error (models/nec-rvq6/card.md: reconstruction.gif).
$uvu render "bvh/cmu_02_01_walk#0" --data "$out/dataset" --poses 4 \
    --compare "$out/cmu_02_01_walk_mirrored.bvh" "$out/walk_on_dog.bvh" -o "$out/examples.png"
$uvu render "$out/cmu_02_01_walk_clean.bvh" --compare "$out/walk_reconstructed.bvh" --errors \
    --size 480x240 --fps 15 -o "$out/walk_reconstructed.gif"
$uvu eval --data "$out/dataset" --split all --model models/nec-rvq6 --model models/zeropad-rvq6 \
    -o "$out/metrics.json"
echo "wrote the dataset to $out/dataset and the files to $out/"
echo "look at it: $uvu view $out/dataset --input samples --model models/nec-rvq6"
