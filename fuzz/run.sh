#!/usr/bin/env bash
# Runs every fuzz target for a bounded time, one after the other, and prints per
# target the inputs executed, their rate, the coverage reached and the crashes found. Builds
# nothing: build the targets first (cmake --preset fuzz && cmake --build --preset fuzz).
#   fuzz/run.sh [SECONDS_PER_TARGET] [EXTRA_SEED_DIR] [BUILD_DIR]
# SECONDS_PER_TARGET  default 600 (a long run); FUZZ_TOTAL_SECONDS=60 instead splits 60 s
#                     between the targets (CI).
# EXTRA_SEED_DIR      more starting inputs, read only: the output of `fringe_hostile_corpus DIR`
#                     (DIR/images/..., DIR/json/<loader>/..., DIR/csv/<reader>/...). Each target
#                     takes the folders named for it below, or, when none exists, all of
#                     DIR/json (JSON targets) or DIR/csv (CSV targets).
# BUILD_DIR           the fuzz build (default $FUZZ_BUILD, else build-fuzz): the fuzz_* programs
#                     in BUILD_DIR/fuzz. The seeds are BUILD_DIR/fuzz/seeds (made by
#                     fuzz/make_seeds.sh with $FRINGE as the fringe command, if missing), the
#                     growing corpus BUILD_DIR/fuzz/corpus/<target>, the logs
#                     BUILD_DIR/fuzz/logs/<target>.log.
# Environment: FUZZ_TARGETS="tiff scene" runs only those. Crashes (and out-of-memory inputs,
# timeouts) are kept in fuzz/crashes/<target>/; reproduce one with
# `BUILD_DIR/fuzz/fuzz_<target> fuzz/crashes/<target>/crash-...`. Exit status 1 if any target
# failed.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-600}
extra=${2:-}
build=${3:-${FUZZ_BUILD:-$root/build-fuzz}}
build=$(cd "$build" && pwd)
all_targets=(tiff scene experiment calibration grains step_options avalanche_config forces_config
             csv_table calibration_pairs avalanche_table dem_dump walls_csv)
read -r -a targets <<<"${FUZZ_TARGETS:-${all_targets[*]}}"
if [ -n "${FUZZ_TOTAL_SECONDS:-}" ]; then
  seconds=$((FUZZ_TOTAL_SECONDS / ${#targets[@]}))
  [ "$seconds" -ge 1 ] || seconds=1
fi
if [ -n "$extra" ]; then extra=$(cd "$extra" && pwd); fi

seeds=$build/fuzz/seeds
if [ ! -d "$seeds" ]; then bash "$root/fuzz/make_seeds.sh" "$seeds" "${FRINGE:-}"; fi

# The folders of EXTRA_SEED_DIR for a target (see above).
extra_dirs() {
  local target=$1 kind subdirs=() found=()
  case $target in
    tiff) kind=images; subdirs=(images) ;;
    scene) kind=json; subdirs=(json/scene) ;;
    experiment) kind=json; subdirs=(json/experiment json/manifest) ;;
    calibration) kind=json; subdirs=(json/calibration json/calibration_images json/fit) ;;
    grains) kind=json; subdirs=(json/grains) ;;
    step_options) kind=json; subdirs=(json/config json/detect json/process json/options) ;;
    avalanche_config) kind=json; subdirs=(json/avalanche json/avalanches json/avalanche_config) ;;
    forces_config) kind=json; subdirs=(json/forces json/forces_config) ;;
    csv_table) kind=csv; subdirs=() ;;
    calibration_pairs) kind=csv; subdirs=(csv/pairs csv/calibration_pairs) ;;
    avalanche_table) kind=csv; subdirs=(csv/tracks csv/contacts csv/steps) ;;
    dem_dump) kind=csv; subdirs=(csv/dem csv/dump csv/dumps csv/dem_dump dem) ;;
    walls_csv) kind=csv; subdirs=(csv/walls csv/steps) ;;
  esac
  local d
  for d in "${subdirs[@]}"; do [ -d "$extra/$d" ] && found+=("$extra/$d"); done
  if [ ${#found[@]} -eq 0 ] && [ "$kind" != images ] && [ -d "$extra/$kind" ]; then
    found=("$extra/$kind")
  fi
  if [ ${#found[@]} -gt 0 ]; then printf '%s\n' "${found[@]}"; fi
}

mkdir -p "$build/fuzz/logs"
failed=()
printf '%-18s %8s %12s %9s %7s %7s  %s\n' target seconds executions exec/s cov ft crashes
for t in "${targets[@]}"; do
  program=$build/fuzz/fuzz_$t
  if [ ! -x "$program" ]; then
    echo "run.sh: $program is missing (build with: cmake --build --preset fuzz)" >&2
    failed+=("$t")
    continue
  fi
  corpus=$build/fuzz/corpus/$t
  crashes=$root/fuzz/crashes/$t
  log=$build/fuzz/logs/$t.log
  mkdir -p "$corpus" "$crashes"
  dirs=("$corpus" "$seeds/$t")  # the first is where libFuzzer adds new inputs
  if [ -n "$extra" ]; then
    while IFS= read -r d; do dirs+=("$d"); done < <(extra_dirs "$t")
  fi
  flags=(-max_total_time="$seconds" -rss_limit_mb=1024 -timeout=10 -print_final_stats=1
         -artifact_prefix="$crashes/")
  [ -f "$seeds/$t.dict" ] && flags+=(-dict="$seeds/$t.dict")
  before=$(find "$crashes" -type f | wc -l)
  status=0
  "$program" "${flags[@]}" "${dirs[@]}" >"$log" 2>&1 || status=$?
  after=$(find "$crashes" -type f | wc -l)
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  note=$((after - before))
  if [ "$status" -ne 0 ]; then
    failed+=("$t")
    note="$note (exit $status: $(grep -m1 -E '^==[0-9]+==ERROR|^SUMMARY|deadly signal|^fuzz: ' "$log" |
                                  cut -c1-100); log $log)"
  fi
  printf '%-18s %8s %12s %9s %7s %7s  %s\n' "$t" "$seconds" "${runs:-?}" "${rate:-?}" \
    "${cov:-?}" "${ft:-?}" "$note"
  escapes=$(grep -c 'nlohmann::json exception escaped' "$log" || true)
  if [ "$escapes" -gt 0 ]; then
    grep 'nlohmann::json exception escaped' "$log" | sed 's/^/    /' | cut -c1-150
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "run.sh: failed: ${failed[*]} (inputs in $root/fuzz/crashes/<target>/)" >&2
  exit 1
fi
echo "run.sh: ${#targets[@]} targets, no crash"
