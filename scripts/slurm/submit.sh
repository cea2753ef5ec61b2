#!/usr/bin/env bash
# Submits a sharded `sim eval`, `sim sweep` or `sim tune` to SLURM: a job array of SHARDS
# tasks, then its merge step.
#
#   scripts/slurm/submit.sh SHARDS OUT [eval|sweep|tune] ARGS...
#   scripts/slurm/submit.sh 100 results/narrow worlds/narrow.toml --runs 10000 --seed 1
#   scripts/slurm/submit.sh 40 results/table sweep worlds/standard.toml --plants full-body --runs 400
#
# The command defaults to eval. Prints the two job ids. Results: OUT/shard-K-of-N.jsonl per
# task, then from the merge OUT/table.txt, OUT/runs.csv and OUT/results.json (a sweep also
# writes OUT/sweep.csv, OUT/sweep.json and its plots; a tune writes OUT/tune.json). Extra
# sbatch options (partition, account, time) go in SBATCH_* environment variables, e.g.
# SBATCH_PARTITION=cpu.
set -euo pipefail
if [ $# -lt 3 ]; then
  sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
shards=$1
out=$2
shift 2
command=eval
case "$1" in
  eval | sweep | tune) command=$1; shift ;;
esac
here=$(cd "$(dirname "$0")" && pwd)
# Shard files of an earlier batch in OUT would be resumed (and refused if the batch differs).
if compgen -G "$out/shard-*-of-$shards.jsonl" >/dev/null && [ "${BLISS_CONTINUE:-0}" != 1 ]; then
  echo "$out already has shard files of $shards shards: use a new folder, or BLISS_CONTINUE=1 to resume them" >&2
  exit 1
fi
export BLISS_OUT="$out" BLISS_ARGS="$*" BLISS_SHARDS="$shards" BLISS_COMMAND="$command"
mkdir -p "$out"
array=$(sbatch --parsable --array=0-$((shards - 1)) --export=ALL --output="$out/slurm-%A_%a.out" \
  "$here/eval-array.sbatch")
merge=$(sbatch --parsable --dependency=afterok:"$array" --export=ALL --output="$out/slurm-merge-%j.out" \
  "$here/merge.sbatch")
echo "array job $array ($shards shards of sim $command), merge job $merge; results in $out"
