#!/usr/bin/env bash
# The metric regression (issue 7): rebuild the bundled evaluation set (samples/) and, where
# ../shared/data is present, the dev corpus' test split with the transfer benchmark (one
# topology variant of every clip); evaluate the shipped tokenizers with the shipped
# evaluator, and the shipped generator (`uvu eval --generate`: text to motion on the test
# captions); `uvu eval --check` each against its committed metrics/ file (2% relative
# tolerance, each metric in its own direction, per subset, seen/unseen, source and the
# transfer figures). UPDATE=1 rewrites metrics/ instead (after retraining a shipped model).
set -euo pipefail
cd "$(dirname "$0")/.."
uvu=${UVU:-./target/debug/uvu}  # UVU=target/release/uvu: the same figures, faster
out=out/ci-eval
rm -rf "$out"
mkdir -p "$out" metrics
# The rows of the paper's Table 1 that this project trains: NEC with RVQ and with one
# codebook, the zero-pad baseline with RVQ and with one (T2M-GPT's tokenizer shape).
models=(--model models/nec-rvq6 --model models/zeropad-rvq6 --model models/nec-vq
    --model models/zeropad-vq --evaluator models/evaluator)
check() {
    local name=$1
    shift
    $uvu eval "$@" "${models[@]}" -o "$out/$name.json"
    if [ "${UPDATE:-0}" = 1 ]; then
        cp "$out/$name.json" "metrics/$name.json"
    else
        $uvu eval --check "metrics/$name.json" --against "$out/$name.json"
    fi
}
$uvu build --source bvh --input samples --pipeline pipelines/samples.toml --out "$out/samples" --json >/dev/null
check samples --data "$out/samples" --split all
if [ -d ../shared/data ]; then
    $uvu build --source bvh --input ../shared/data --pipeline pipelines/dev.toml --out "$out/dev" --json >/dev/null
    $uvu augment --data "$out/dev" --out "$out/dev-topology" --topology 1 --json >/dev/null
    check dev-test --data "$out/dev" --split test --transfer "$out/dev-topology"
    # Text to motion: the shipped generator beside its references on the test captions.
    models=(--generate models/generator --evaluator models/evaluator)
    check dev-generate --data "$out/dev" --split test
else
    echo "SKIPPED: the dev test split regression needs ../shared/data"
fi
