#!/usr/bin/env bash
# The speed-up of a sharded run through SLURM : a 32-step full-frame rendered
# experiment (1000 grains, 5184 x 3456 px, the rig's blur and noise) processed by
# `fringe slurm --submit` with 1 shard and with 2 shards of one CPU each, on a private one-node
# cluster of this machine (tests/cluster/local_slurm.sh). The wall time runs from the submission
# to the merge job's end (scheduling, the array, the merge: tracking, avalanches, report), and
# the merged tables of both runs must be byte-identical.
#
# Usage: bench/slurm_speedup.sh [BUILD_DIR (build)] [WORK_DIR (/tmp/fringe_slurm_speedup)]
# The rendered experiment is kept in WORK_DIR/images and reused by the next call. Needs root and
# Debian's slurm-wlm and munge (.ci/install-deps).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
work=${2:-/tmp/fringe_slurm_speedup}
fringe=$build/apps/fringe
mkdir -p "$work"
work=$(cd "$work" && pwd)

if [ ! -f "$work/images/experiment.json" ]; then
  echo "rendering the experiment into $work/images (once)" >&2
  "$fringe" synth packing --grains 1000 --phi 0.80 --seed 1 --out "$work/packing.json" >/dev/null
  # 0 -> 1.6 % -> 0 in steps of 0.1 % is 33 steps: the last is left out of the manifest.
  "$fringe" synth sequence --scene "$work/packing.json" --cycles 1 --amplitude 0.016 \
    --strain-step 0.001 --quiet --out "$work/seq" >/dev/null
  python3 - "$work/seq/experiment.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
m["steps"] = m["steps"][:32]
json.dump(m, open(sys.argv[1], "w"), indent=1)
PY
  "$fringe" synth render-sequence "$work/seq/experiment.json" --blur 1 --noise 0.02 \
    --out "$work/images" >/dev/null
fi
steps=$(grep -c '"index"' "$work/images/experiment.json")

cluster=$work/cluster
rm -rf "$cluster"
mkdir -p "$cluster"
# task/affinity pins each task to its CPUs, as a cluster does: a one-CPU task then sees one CPU
# (OpenCV sizes its thread pool from the affinity mask).
LOCAL_SLURM_EXTRA_CONF=TaskPlugin=task/affinity bash "$root/tests/cluster/local_slurm.sh" start "$cluster" >/dev/null
trap 'bash "$root/tests/cluster/local_slurm.sh" stop "$cluster" >/dev/null' EXIT
export SLURM_CONF=$cluster/slurm.conf

# wait_job ID: poll squeue until the job has ended; fail unless it COMPLETED.
wait_job() {
  local state
  while true; do
    state=$(squeue -h -t all -j "$1" -o %T)
    case "$state" in
      COMPLETED) return 0 ;;
      FAILED | CANCELLED* | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY)
        echo "job $1: $state" >&2
        return 1
        ;;
    esac
    sleep 0.1
  done
}

# The scheduler's first pass after a start takes ~3 s: let a trivial job take it.
wait_job "$(sbatch --parsable --output=/dev/null --wrap true)"

declare -A wall
for n in 1 2; do
  out=$work/run_$n
  rm -rf "$out"
  t0=$(date +%s.%N)
  ids=$("$fringe" slurm "$work/images/experiment.json" --out "$out" --shards "$n" \
    --cpus-per-task 1 --submit)
  merge=$(sed -n 's/^merge job \([0-9]*\).*/\1/p' <<<"$ids")
  wait_job "$merge"
  t1=$(date +%s.%N)
  wall[$n]=$(echo "$t1 - $t0" | bc -l)
  printf 'shards %d: %d steps, wall %.1f s (submission to the merge'"'"'s end)\n' "$n" "$steps" \
    "${wall[$n]}"
done
for f in tracks.csv contacts.csv steps.csv; do
  cmp -s "$work/run_1/$f" "$work/run_2/$f" || {
    echo "$f differs between 1 and 2 shards" >&2
    exit 1
  }
done
printf 'speed-up 2 shards / 1 shard: %.2f (tables byte-identical)\n' \
  "$(echo "${wall[1]} / ${wall[2]}" | bc -l)"

# The same detection without SLURM, in this run: 1 process, then 2 processes at once (each one
# worker): what two cores give this work here, the ceiling of the sharded speed-up.
direct() {
  local out=$work/direct_$1 t0 t1 i
  rm -rf "$out"
  t0=$(date +%s.%N)
  for ((i = 0; i < $1; i++)); do
    "$fringe" process "$work/images/experiment.json" --out "$out" --threads 1 \
      --shard "$i/$1" >/dev/null 2>&1 &
  done
  wait
  t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc -l
}
d1=$(direct 1)
d2=$(direct 2)
printf 'without SLURM, detection only: 1 process %.1f s, 2 processes %.1f s: %.2f\n' "$d1" "$d2" \
  "$(echo "$d1 / $d2" | bc -l)"
