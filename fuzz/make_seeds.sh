#!/usr/bin/env bash
# Writes the fuzz targets' starting inputs: OUT/<target>/ for every target of
# fuzz/CMakeLists.txt, and OUT/<target>.dict (libFuzzer dictionaries: the JSON keys and CSV
# columns the readers know, taken from their sources). Small inputs on purpose: the fuzzer runs
# faster and mutates them better than large ones.
#   fuzz/make_seeds.sh OUT [FRINGE]
# FRINGE is the fringe command (default: build/apps/fringe, then build-test/apps/fringe). With it,
# the seeds include a rendered TIFF pair, the tables of `fringe track` on samples/experiment_small,
# the config.json of `fringe avalanches` and a calibration.json of `fringe calibrate`; without it
# (or where a command fails) only the hand-written seeds below, with a warning.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:?usage: fuzz/make_seeds.sh OUT [FRINGE]}
fringe=${2:-}
if [ -z "$fringe" ]; then
  for candidate in "$root/build/apps/fringe" "$root/build-test/apps/fringe"; do
    if [ -x "$candidate" ]; then fringe=$candidate; break; fi
  done
fi
targets=(tiff scene experiment calibration grains step_options avalanche_config forces_config
         csv_table calibration_pairs avalanche_table dem_dump walls_csv)
rm -rf "$out"
for t in "${targets[@]}"; do mkdir -p "$out/$t"; done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
warn() { echo "make_seeds: warning: $*" >&2; }

# ---------------------------------------------------------------------------------------------
# TIFFs, byte by byte (no image tool needed): every layout the reader handles, tiny.
hex=""     # the file being built, as \xHH escapes for printf
endian=le  # le: "II", be: "MM"
emit() {
  local v x
  for v in "$@"; do printf -v x '\\x%02x' $((v & 255)); hex+=$x; done
}
u16() {
  local v
  for v in "$@"; do
    if [ $endian = le ]; then emit $v $((v >> 8)); else emit $((v >> 8)) $v; fi
  done
}
u32() {
  local v
  for v in "$@"; do
    if [ $endian = le ]; then emit $v $((v >> 8)) $((v >> 16)) $((v >> 24))
    else emit $((v >> 24)) $((v >> 16)) $((v >> 8)) $v; fi
  done
}
# IFD entry: tag, type (3 SHORT, 4 LONG), count, value (inline when it fits, else an offset).
entry() {
  u16 "$1" "$2"
  u32 "$3"
  if [ "$2" = 3 ] && [ "$3" -le 2 ]; then u16 "$4" 0; else u32 "$4"; fi
}
# tiff FILE ENDIAN WIDTH HEIGHT BITS SAMPLES PHOTOMETRIC FORMAT PLANAR TILED COMPRESSION
#   FORMAT 1 uint, 3 float; PLANAR 1 contiguous, 2 separate; TILED 0 strips of 2 rows, 1 tiles of
#   16 x 16; COMPRESSION 1 none, 32773 PackBits (literal runs). Pixels: a ramp.
tiff() {
  local file=$1 w=$3 h=$4 bits=$5 spp=$6 photo=$7 fmt=$8 planar=$9 tiled=${10} comp=${11}
  endian=$2
  hex=""
  local bps=$((bits / 8)) planes=1 cs=$spp bw bh
  if [ "$planar" = 2 ]; then planes=$spp; cs=1; fi
  if [ "$tiled" = 1 ]; then bw=16; bh=16; else bw=$w; bh=2; fi
  local across=$(((w + bw - 1) / bw)) down=$(((h + bh - 1) / bh))
  local blocks=$((across * down * planes))
  # Every block's bytes, raw then (PackBits) encoded, into one data string and its sizes.
  local data="" sizes=() p by bx r c s n v k x
  local floats=(0x00000000 0x3e800000 0x3f000000 0x3f800000)
  local saved=$hex
  for ((p = 0; p < planes; p++)); do
    for ((by = 0; by < down; by++)); do
      for ((bx = 0; bx < across; bx++)); do
        local raw=()
        local rows=$bh
        if [ "$tiled" = 0 ] && [ $(((by + 1) * bh)) -gt "$h" ]; then rows=$((h - by * bh)); fi
        for ((r = 0; r < rows; r++)); do
          for ((c = 0; c < bw; c++)); do
            for ((s = 0; s < cs; s++)); do
              v=$(((bx * bw + c) * 7 + (by * bh + r) * 13 + (s + p) * 50))
              hex=""
              if [ "$fmt" = 3 ]; then u32 $((floats[v % 4]))
              elif [ "$bps" = 2 ]; then u16 $((v * 97 & 65535))
              else emit $v; fi
              raw+=("$hex")
            done
          done
        done
        local block=""
        if [ "$comp" = 32773 ]; then
          n=${#raw[@]}
          for ((k = 0; k < n; k += 128 / 4)); do  # runs of up to 32 samples (<= 128 bytes)
            local run=("${raw[@]:k:32}") joined
            joined=$(printf '%s' "${run[@]}")
            printf -v x '\\x%02x' $((${#joined} / 4 - 1))
            block+=$x$joined
          done
        else
          block=$(printf '%s' "${raw[@]}")
        fi
        data+=$block
        sizes+=($((${#block} / 4)))
      done
    done
  done
  hex=$saved
  # Layout: header, IFD, the arrays that do not fit in an entry, then the pixel data.
  local entries=$((tiled == 1 ? 12 : 11))
  local at=$((8 + 2 + 12 * entries + 4))
  local bits_at=0 fmt_at=0 offsets_at=0 counts_at=0
  if [ "$spp" -gt 2 ]; then bits_at=$at; at=$((at + 2 * spp)); fmt_at=$at; at=$((at + 2 * spp)); fi
  if [ "$blocks" -gt 1 ]; then
    offsets_at=$at; at=$((at + 4 * blocks)); counts_at=$at; at=$((at + 4 * blocks))
  fi
  local offsets=() offset=$at
  for n in "${sizes[@]}"; do offsets+=($offset); offset=$((offset + n)); done
  hex=""
  if [ $endian = le ]; then emit 0x49 0x49 42 0; else emit 0x4d 0x4d 0 42; fi
  u32 8
  u16 $entries
  local bits_value=$bits fmt_value=$fmt off_value=${offsets[0]} cnt_value=${sizes[0]}
  [ "$spp" -gt 2 ] && { bits_value=$bits_at; fmt_value=$fmt_at; }
  [ "$blocks" -gt 1 ] && { off_value=$offsets_at; cnt_value=$counts_at; }
  entry 256 4 1 "$w"
  entry 257 4 1 "$h"
  entry 258 3 "$spp" "$bits_value"
  entry 259 3 1 "$comp"
  entry 262 3 1 "$photo"
  if [ "$tiled" = 0 ]; then entry 273 4 "$blocks" "$off_value"; fi
  entry 277 3 1 "$spp"
  if [ "$tiled" = 0 ]; then
    entry 278 4 1 "$bh"
    entry 279 4 "$blocks" "$cnt_value"
  fi
  entry 284 3 1 "$planar"
  if [ "$tiled" = 1 ]; then
    entry 322 4 1 "$bw"
    entry 323 4 1 "$bh"
    entry 324 4 "$blocks" "$off_value"
    entry 325 4 "$blocks" "$cnt_value"
  fi
  entry 339 3 "$spp" "$fmt_value"
  u32 0
  if [ "$spp" -gt 2 ]; then
    for ((s = 0; s < spp; s++)); do u16 "$bits"; done
    for ((s = 0; s < spp; s++)); do u16 "$fmt"; done
  fi
  if [ "$blocks" -gt 1 ]; then u32 "${offsets[@]}"; u32 "${sizes[@]}"; fi
  printf "$hex$data" >"$file"
}
t=$out/tiff
tiff "$t/gray8.tif" le 8 6 8 1 1 1 1 0 1
tiff "$t/gray16_be.tif" be 8 6 16 1 1 1 1 0 1
tiff "$t/float32.tif" le 6 4 32 1 1 3 1 0 1
tiff "$t/min_is_white.tif" le 8 6 8 1 0 1 1 0 1
tiff "$t/rgb8.tif" le 8 6 8 3 2 1 1 0 1
tiff "$t/rgba8.tif" le 6 4 8 4 2 1 1 0 1
tiff "$t/rgb16_planes.tif" le 6 4 16 3 2 1 2 0 1
tiff "$t/gray8_tiles.tif" le 20 18 8 1 1 1 1 1 1
tiff "$t/rgb8_tiles_planes.tif" be 18 17 8 3 2 1 2 1 1
tiff "$t/gray8_packbits.tif" le 40 6 8 1 1 1 1 0 32773
tiff "$t/rgb16_tiles_packbits.tif" le 17 16 16 3 2 1 1 1 32773

# ---------------------------------------------------------------------------------------------
# JSON.
tiny_scene='{"schema": "fringe.scene/1", "description": "two touching grains",
 "image": {"width": 64, "height": 48, "px_per_mm": 4.0},
 "material": {"fringe_value_N_per_m": 700, "thickness_mm": 3},
 "cell": {"x_left": 1, "x_right": 63, "y_top": 1, "y_bottom": 47},
 "grains": [{"id": 0, "x": 20, "y": 24, "radius": 10, "theta": 0.3,
             "contacts": [{"partner": 1, "angle": 0.0, "normal": 1.5}]},
            {"id": 1, "x": 40, "y": 24, "radius": 10,
             "contacts": [{"partner": 0, "angle": 3.141592653589793, "normal": 1.5}]}],
 "images": {"white": {"bit_depth": 8, "background": [0.78, 0.75, 0.47], "grain": [0.35, 0.24, 0.24]},
            "polarized": {"bit_depth": 16, "field": "dark", "wavelength_nm": 510}},
 "effects": [{"type": "blur", "sigma_px": 0.7}, {"type": "gaussian_noise", "sigma": 0.01, "seed": 3}],
 "allow_unbalanced": true, "force_balance_tolerance": 0.001}'
printf '%s\n' "$tiny_scene" >"$out/scene/tiny.json"
printf '{"schema": "fringe.scene/1", "image": {"width": 8, "height": 8, "px_per_mm": 1}, "grains": []}\n' \
  >"$out/scene/empty.json"
cp "$root/samples/scene_small.json" "$out/scene/scene_small.json"

cp "$root/samples/experiment_small/experiment.json" "$out/experiment/experiment_small.json"
printf '%s\n' '{"schema": "fringe.experiment/1", "px_per_mm": 6.5, "metadata": {"by": "hand"},
 "steps": [{"index": 0, "strain": 0, "direction": 1,
            "walls": {"x_left": 1, "x_right": 99, "y_top": 2, "y_bottom": 80},
            "images": {"white": "w0.tif", "polarized": "p0.tif:green", "uv": "u0.tif"}},
           {"index": 3, "strain": 0.01, "direction": 1, "grains": "g3.json"},
           {"index": 4, "strain": 0.005, "direction": -1, "grains": "g4.json"}]}' \
  >"$out/experiment/hand.json"

cp "$root/samples/experiment_small/step_00000/grains.json" "$out/grains/step_00000.json"
printf '%s\n' '{"schema": "fringe.grains/1", "g2_operator": "sobel",
 "quality": {"flags": ["poor_detection"]},
 "grains": [{"id": 0, "x": 1.5, "y": 2, "radius": 3, "size_class": 1, "g2": 0.5, "g2_sum": 10,
             "g2_pixels": 20, "g4": 0.25, "theta": 0.1, "theta_confidence": 0.9, "pressure": 4,
             "pressure_sigma": 0.5, "energy": 16, "flags": ["edge", "saturated", "no_bar"]},
            {"id": 7, "x": 9, "y": 9, "radius": 4, "g2": null, "flags": []}]}' \
  >"$out/grains/hand.json"
printf '%s\n' '{"schema": "fringe.grains/1", "options": {"g2": {"gradient_operator": "central"}}, "grains": []}' \
  >"$out/grains/options.json"

printf '{}\n' >"$out/step_options/empty.json"
printf '%s\n' '{"radii_px": [41.3, 51.6], "px_per_mm": 6.5, "threshold": 0.5, "edge_rays": 32,
 "subpixel": true, "drop_edge": false,
 "g2": {"gradient_operator": "sobel", "rim_pad_px": 1, "noise_correction": true,
        "noise_max_samples": 100000, "saturation_level": 0.98},
 "orientation": {"binarization": "adaptive", "adaptive_block_px": 15, "refine": true,
                 "refine_iterations": 1, "ambiguity_ratio": 0.8}}' >"$out/step_options/hand.json"

printf '{}\n' >"$out/avalanche_config/empty.json"
printf '%s\n' '{"preset": "paper_experiment", "energy_column": "energy",
 "global": {"threshold": 0.1, "size_measure": "above_zero", "reversal_exclusion_steps": 2, "min_tail": null},
 "plots": "none"}' >"$out/avalanche_config/hand.json"

printf '{}\n' >"$out/forces_config/empty.json"
printf '%s\n' '{"optics": "optics.json", "confirmed_only": true, "chain_steps": 4, "warm_start": false,
 "tangential": true, "restarts": 2, "max_iterations": 50, "threads": 1, "noise_sigma": 0.01}' \
  >"$out/forces_config/hand.json"

printf '%s\n' '{"model": "auto", "confidence": 0.9, "bootstrap": 0, "seed": 1, "folds": 0,
 "cv_relative": true, "detect_saturation": true, "bin_points": 3, "monotone_knots": 12,
 "g2_unit": "1/px^2", "pressure_unit": "N/m"}' >"$out/calibration/fit.json"
printf '%s\n' '{"schema": "fringe.calibration_images/1", "px_per_mm": 9.4,
 "images": [{"polarized": "disk01.tiff", "white": "disk01_white.tiff",
             "grains": [{"x": 120.5, "y": 98.0, "radius": 74.6, "force_N": 2.0}, {"pressure": 3}]}]}' \
  >"$out/calibration/images.json"

# ---------------------------------------------------------------------------------------------
# CSV.
printf 'g2,pressure,sigma\n0.1,10,1\n0.2,21,1\n0.4,39,2\n0.8,82,3\n' >"$out/calibration_pairs/pairs.csv"
printf 'pressure,g2\r\n5,0.05\r\n' >"$out/calibration_pairs/crlf.csv"

printf 'step,x_left,x_right,y_top,y_bottom\n0,10,90,5,95\n1,10.5,89.5,5.2,94.8\n2,11,89,5.4,94.6\n' \
  >"$out/walls_csv/walls.csv"
printf 'step,strain,direction\n0,0,1\n1,0.01,\n2,0.005,-1\n' >"$out/walls_csv/strain.csv"
printf 'step,strain,x_left,x_right,y_top,y_bottom\n0,0,1,9,1,9\n2,0.1,1,9.5,1,9\n' \
  >"$out/walls_csv/both.csv"

cp "$root/samples/experiment_small/sequence.csv" "$out/csv_table/sequence.csv"
printf '# a comment\nid, x ,y\r\n1,2.5,\n\n2,1e3,-4\n' >"$out/csv_table/hand.csv"
cp "$root/samples/experiment_small/sequence.csv" "$out/avalanche_table/sequence.csv"
printf 'step,grain_a,grain_b,energy\n0,1,2,0.5\n1,1,3,\n2, 4 ,5,+1e-3\n' >"$out/avalanche_table/hand.csv"

dump='ITEM: TIMESTEP
1000
ITEM: TIME
0.5
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp ff
0 10
-1 9
0 1
ITEM: ATOMS id type x y z radius
1 1 1.5 2.5 0.5 0.4
2 1 3.0 2.5 0.5 0.4
3 2 5.0 4.0 0.5 0.5

ITEM: TIMESTEP
2000
ITEM: NUMBER OF ATOMS
1
ITEM: BOX BOUNDS xy xz yz pp pp ff
0 10 0.5
-1 9 0
0 1 0
ITEM: ATOMS id type x y z radius
1 1 1.6 2.5 0.5 0.4
'
printf '%s' "$dump" >"$out/dem_dump/atoms.liggghts"
printf '%s' "$dump" | gzip -c >"$out/dem_dump/atoms.liggghts.gz"
printf 'ITEM: TIMESTEP\n5\nITEM: NUMBER OF ENTRIES\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ENTRIES c_p[1] c_p[2] c_f\n1 2 0.5\r\n2 3 1.5\n' \
  >"$out/dem_dump/entries.local"

# ---------------------------------------------------------------------------------------------
# What the fringe command writes.
run() { "$@" >"$work/log" 2>&1 || { warn "failed: $* ($(tail -1 "$work/log"))"; return 1; }; }
if [ -n "$fringe" ] && [ -x "$fringe" ]; then
  printf '%s\n' "$tiny_scene" >"$work/scene.json"
  if run "$fringe" synth render "$work/scene.json" --out "$work/render"; then
    for f in "$work"/render/*.tif*; do cp "$f" "$out/tiff/rendered_$(basename "$f")"; done
  fi
  if run "$fringe" track "$root/samples/experiment_small/experiment.json" --out "$work/track" \
         --no-confirm --quiet; then
    for f in tracks contacts steps; do
      head -n 40 "$work/track/$f.csv" >"$out/avalanche_table/$f.csv"
      head -n 40 "$work/track/$f.csv" >"$out/csv_table/$f.csv"
    done
    if run "$fringe" avalanches --tracks "$work/track/tracks.csv" \
           --contacts "$work/track/contacts.csv" --steps "$work/track/steps.csv" \
           --out "$work/aval" --config "$out/avalanche_config/hand.json"; then
      cp "$work/aval/config.json" "$out/avalanche_config/written.json"
    fi
  fi
  if run "$fringe" calibrate --pairs "$out/calibration_pairs/pairs.csv" --model auto \
         --bootstrap 0 --out "$work/calibration.json"; then
    cp "$work/calibration.json" "$out/calibration/calibration.json"
  fi
else
  warn "no fringe command (give it as the second argument): hand-written seeds only"
fi

# ---------------------------------------------------------------------------------------------
# Dictionaries: the quoted words of each reader's sources (JSON keys, choices, CSV columns), as
# JSON strings ("\"key\"") for the JSON targets and bare words for the CSV ones.
dict() {
  local mode=$1 target=$2
  shift 2
  local quote='s/"/\\"/g; s/^/"/; s/$/"/'
  [ "$mode" = csv ] && quote='s/^"//; s/"$//; s/^/"/; s/$/"/'
  (cd "$root" && grep -oh '"[A-Za-z_][A-Za-z0-9_./:]*"' "$@" | sort -u | sed "$quote") \
    >"$out/$target.dict"
}
dict json scene imaging/synthetic/scene.cc imaging/synthetic/effects.cc
dict json experiment tracking/experiment.cc
dict json calibration calibration/calibration.cc calibration/calibration_data.cc
dict json grains imaging/step_detector.cc imaging/grain_g2.cc
dict json step_options imaging/step_detector.cc imaging/disk_finder.cc imaging/grain_g2.cc \
  imaging/orientation.cc
dict json avalanche_config pipeline/avalanche_stage.cc avalanche/analysis.cc \
  avalanche/local_avalanche.cc
dict json forces_config pipeline/forces_stage.cc forces/contact_forces.cc
dict csv walls_csv tracking/experiment_pattern.cc
dict csv calibration_pairs calibration/calibration_data.cc
printf '"%s"\n' "ITEM: TIMESTEP" "ITEM: TIME" "ITEM: NUMBER OF ATOMS" "ITEM: NUMBER OF ENTRIES" \
  "ITEM: BOX BOUNDS" "ITEM: ATOMS " "ITEM: ENTRIES " "xy xz yz" "pp" "ff" >"$out/dem_dump.dict"
echo "make_seeds: $(find "$out" -type f ! -name '*.dict' | wc -l) seeds for ${#targets[@]} targets in $out"
