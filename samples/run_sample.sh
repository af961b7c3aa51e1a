#!/usr/bin/env bash
# The README's main job: a small synthetic experiment from samples/ (300 grains, 2 shear cycles
# of 0.25 % steps to 5 % strain, 81 steps), rendered into image triplets with camera blur and
# noise, then `fringe process`: detection, tracking, avalanches and report.html.
# Usage: bash samples/run_sample.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
build=${1:-build}
out=${2:-out/sample}
fringe="$build/apps/fringe"
mkdir -p "$out"
start=$(date +%s)
"$fringe" synth packing --grains 300 --phi 0.8 --seed 1 --width 1600 --height 1200 \
  --px-per-mm 5 --out "$out/packing.json" > "$out/packing.log"
"$fringe" synth sequence --scene "$out/packing.json" --cycles 2 --amplitude 0.05 \
  --strain-step 0.0025 --quiet --out "$out/sequence" > "$out/sequence.log"
"$fringe" synth render-sequence "$out/sequence/experiment.json" --blur 0.7 --noise 0.01 \
  --out "$out/images" 2> /dev/null
"$fringe" process "$out/images/experiment.json" --out "$out/run" 2> "$out/process.log"
echo "sample     done in $(( $(date +%s) - start )) s; open $out/run/report.html"
