#!/usr/bin/env bash
#SBATCH --job-name=bliss-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=bliss-merge-%j.out
# The merge step of a sharded `sim eval`, `sim sweep` or `sim tune`: run after every task of
# the job array has ended (submit.sh submits it with --dependency=afterok:<array job>).
# Writes BLISS_OUT/table.txt, runs.csv and results.json: what the single-machine run writes
# (a sweep also its sweep.csv, sweep.json and plots in BLISS_OUT; a tune writes tune.json).
# BLISS_MERGE_ARGS adds `sim merge` flags (e.g. --gate --target 0.05).
set -euo pipefail
: "${BLISS_OUT:?set BLISS_OUT to the results folder}"
: "${BLISS_SHARDS:?set BLISS_SHARDS to the number of shards}"
sim=${BLISS_SIM:-./target/release/sim}
# shellcheck disable=SC2086
if [ "${BLISS_COMMAND:-eval}" = tune ]; then
  files=(--json "$BLISS_OUT/tune.json")
else
  files=(--csv "$BLISS_OUT/runs.csv" --json "$BLISS_OUT/results.json" --out "$BLISS_OUT")
fi
"$sim" merge "$BLISS_OUT"/shard-*-of-"$BLISS_SHARDS".jsonl "${files[@]}" ${BLISS_MERGE_ARGS:-} | tee "$BLISS_OUT/table.txt"
