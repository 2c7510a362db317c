#!/bin/bash
# Joins the folders of deploy/slurm/build.sbatch's tasks ($UVU_OUT/shard-*) into the
# dataset $UVU_OUT/dataset. Submit it after the array:
#   sbatch --dependency=afterok:$array deploy/slurm/merge.sbatch
# `uvu merge` refuses to run, naming the missing chunks, when a task's part is incomplete.
#SBATCH --job-name=uvu-merge
#SBATCH --cpus-per-task=2
#SBATCH --output=uvu-merge-%j.log
set -euo pipefail
: "${UVU_OUT:?set UVU_OUT to the output folder of the build array}"
args=()
for dir in "$UVU_OUT"/shard-*; do
    args+=(--data "$dir")
done
# shellcheck disable=SC2086  # UVU_MERGE_ARGS is a list of options
exec "${UVU:-uvu}" merge "${args[@]}" --out "$UVU_OUT/dataset" ${UVU_MERGE_ARGS:-}
