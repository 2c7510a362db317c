#!/usr/bin/env bash
# Trains (or resumes) the shipped small models on a dataset folder and exports each
# finished one to models/NAME: the NEC RVQ-6 tokenizer, the zero-pad baseline (same
# quantizer, iterations and batch) and the evaluator (each its variant's default), then the
# rest of the paper's Table 1 at the same batch and iterations (5200): NEC with
# one codebook and the zero-pad baseline with one (T2M-GPT's tokenizer shape). Each `train`
# call stops, checkpointed, after MAX_MINUTES (default 60) of wall time; rerun this script to
# go on. The generator (models/generator) trains on nec-rvq6's codes afterwards: `python -m
# necro.train --config small-generator`.
#   bash scripts/train-models.sh [DATA]        (DATA defaults to /work/dev-data)
set -uo pipefail
cd "$(dirname "$0")/.."
data="${1:-/work/dev-data}"
minutes="${MAX_MINUTES:-60}"
py=.venv/bin/python
for spec in nec-rvq6:small-nec-rvq6:--default zeropad-rvq6:small-zeropad-rvq6:--default \
    evaluator:small-evaluator:--default nec-vq:small-nec-vq: zeropad-vq:small-zeropad-vq:; do
    IFS=: read -r name config default <<<"$spec"
    $py -m necro.train --config "$config" --data "$data" --out "runs/$name" --threads 1 \
        --max-minutes "$minutes"
    rc=$?
    if [ $rc -eq 3 ]; then
        echo "runs/$name: paused (rerun to resume)"
        continue
    elif [ $rc -ne 0 ]; then
        echo "runs/$name: failed (exit $rc)" >&2
        exit $rc
    fi
    $py -m necro.export "runs/$name" --out "models/$name" $default || exit $?
done
