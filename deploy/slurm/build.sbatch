#!/bin/bash
# uvu build as a Slurm array: task I of N builds part I/N of the input into
# $UVU_OUT/shard-I; deploy/slurm/merge.sbatch then joins them into $UVU_OUT/dataset.
#
#   export UVU_SOURCE=bvh UVU_INPUT=/shared/raw UVU_OUT=/shared/built
#   array=$(sbatch --parsable --array=0-15 deploy/slurm/build.sbatch)
#   sbatch --dependency=afterok:$array deploy/slurm/merge.sbatch
#
# A task that failed or was cancelled resumes where it stopped when submitted again
# (`uvu build` skips the chunks it finished); give the array's size, which a one-task
# resubmission cannot know:
#   sbatch --array=3 --export=ALL,UVU_SHARDS=16 deploy/slurm/build.sbatch
#
# Environment: UVU (the binary, default `uvu` on PATH), UVU_SOURCE (default bvh),
# UVU_INPUT and UVU_OUT (folders every node sees), UVU_SHARDS (default: the array's task
# count), UVU_BUILD_ARGS (more `uvu build` options, e.g. "--pipeline FILE").
#SBATCH --job-name=uvu-build
#SBATCH --cpus-per-task=2
#SBATCH --output=uvu-build-%A_%a.log
set -euo pipefail
: "${UVU_INPUT:?set UVU_INPUT to the raw folder}" "${UVU_OUT:?set UVU_OUT to the output folder}"
: "${SLURM_ARRAY_TASK_ID:?submit this as an array: sbatch --array=0-N}"
shards=${UVU_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}
mkdir -p "$UVU_OUT"
# shellcheck disable=SC2086  # UVU_BUILD_ARGS is a list of options
exec "${UVU:-uvu}" build --source "${UVU_SOURCE:-bvh}" --input "$UVU_INPUT" \
    --out "$UVU_OUT/shard-$SLURM_ARRAY_TASK_ID" --shard "$SLURM_ARRAY_TASK_ID/$shards" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" ${UVU_BUILD_ARGS:-}
