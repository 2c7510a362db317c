#!/usr/bin/env bash
# The main job on the bundled samples: describe each file and convert it back to BVH,
# writing into out/examples/. (Until `uvu build` lands, this is `uvu info` + `uvu convert`.)
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --locked --release --quiet
out=out/examples
mkdir -p "$out"
for f in samples/*.bvh; do
    name=$(basename "$f" .bvh)
    ./target/release/uvu info "$f"
    ./target/release/uvu info "$f" --json > "$out/$name.json"
    ./target/release/uvu convert "$f" -o "$out/$name.bvh"
done
echo "wrote $(ls "$out" | wc -l) files to $out/"
