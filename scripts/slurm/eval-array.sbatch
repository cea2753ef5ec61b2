#!/usr/bin/env bash
#SBATCH --job-name=bliss-eval
#SBATCH --cpus-per-task=1
#SBATCH --output=bliss-eval-%A_%a.out
# One shard of a sharded `sim eval` (or `sim sweep`, `sim tune`), run as one task of a SLURM
# job array (one task per shard; `--shard slurm` reads SLURM_ARRAY_TASK_ID and
# SLURM_ARRAY_TASK_COUNT).
# Usually submitted by scripts/slurm/submit.sh; by hand:
#
#   sbatch --array=0-99 --export=ALL,BLISS_OUT=results/narrow,BLISS_ARGS="worlds/narrow.toml --runs 10000 --seed 1" \
#       scripts/slurm/eval-array.sbatch
#
# BLISS_OUT   folder of the shards' results files (shard-K-of-N.jsonl), shared by all nodes
# BLISS_ARGS  the command's arguments (split on spaces) of the whole batch
# BLISS_COMMAND  eval (default), sweep or tune
# BLISS_SIM   the sim binary (default ./target/release/sim, relative to the submit folder)
#
# A task that is re-queued (node failure, preemption) continues its shard with --resume.
set -euo pipefail
: "${BLISS_OUT:?set BLISS_OUT to the results folder}"
: "${BLISS_ARGS:?set BLISS_ARGS to the sim eval arguments}"
command=${BLISS_COMMAND:-eval}
case "$command" in
  eval) quiet=(--quiet) ;; # no progress bar in the log; sweep and tune have none
  sweep | tune) quiet=() ;;
  *) echo "BLISS_COMMAND must be eval, sweep or tune, not '$command'" >&2; exit 2 ;;
esac
sim=${BLISS_SIM:-./target/release/sim}
mkdir -p "$BLISS_OUT"
file="$BLISS_OUT/shard-${SLURM_ARRAY_TASK_ID}-of-${SLURM_ARRAY_TASK_COUNT}.jsonl"
# Resume only a file whose header line is complete (a task killed while writing it left
# nothing worth keeping).
if [ -s "$file" ] && [ "$(wc -l <"$file")" -ge 1 ]; then
  results=(--resume "$file")
else
  results=(--stream "$file")
fi
# shellcheck disable=SC2086 # BLISS_ARGS is a list of arguments
exec "$sim" "$command" $BLISS_ARGS --shard slurm "${results[@]}" --jobs "${SLURM_CPUS_PER_TASK:-1}" "${quiet[@]}"
