#!/bin/bash
# A season on a Slurm cluster: one array task per shard of the manifest. Each task runs
# `lapmcap batch` on its shard (from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, minus
# SLURM_ARRAY_TASK_MIN, so --array=1-8 works as well as 0-7) and writes only the files of
# its own sessions into the shared dataset directory; a rerun of the array skips every
# session that is up to date. Exit 1 from a task means some of its sessions failed
# (their error rows are in the dataset); 2 a bad manifest or shard; 3 never (solver
# failures are error rows too).
#
#   sbatch examples/slurm-batch.sh /nas/season-2026/manifest.txt /nas/season-2026/dataset
#
#SBATCH --job-name=lapmcap-season
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --mem=8G
#SBATCH --time=02:00:00
#SBATCH --output=lapmcap-%A_%a.log
set -euo pipefail
MANIFEST=${1:?usage: sbatch slurm-batch.sh MANIFEST DATASET_DIR [study flags]}
OUT=${2:?usage: sbatch slurm-batch.sh MANIFEST DATASET_DIR [study flags]}
shift 2
# rayon (lapmcap's thread pool) follows the CPUs Slurm gave the task.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-2}
exec lapmcap batch --manifest "$MANIFEST" --out "$OUT" --quiet "$@"
