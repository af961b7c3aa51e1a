#!/usr/bin/env bash
# Runs the paper's DEM shear protocol (samples/dem/in.shear.{lammps,liggghts}), checks the
# dumps, then imports them into Fringe and runs the avalanche detector and the report.
#
#   samples/dem/run.sh [--engine lammps|liggghts] [--np N] [--grains N] [--nu V] [--phi F]
#                      [--cycles C] [--amplitude A] [--seed S] [--tiny] [--out DIR]
#                      [--build BUILD_DIR] [--no-fringe] [-- extra engine -var pairs]
#
# --tiny: 80 grains, 1 cycle of amplitude 0.02 (17 snapshots, < 30 s serial here).
# --np N: mpirun -np N (as root: --allow-run-as-root; --oversubscribe when N > cores).
# Exit: 0 success, 1 a step failed, 2 usage error.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
engine=lammps np=1 grains="" nu="" phi="" cycles="" amplitude="" seed="" tiny=0
out="" build="$repo/build" fringe_steps=1
extra=()

usage() { sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
need() { [[ $# -ge 2 && -n "$2" ]] || { echo "run.sh: $1 needs a value" >&2; exit 2; }; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --engine) need "$@"; engine="$2"; shift 2 ;;
    --np) need "$@"; np="$2"; shift 2 ;;
    --grains) need "$@"; grains="$2"; shift 2 ;;
    --nu) need "$@"; nu="$2"; shift 2 ;;
    --phi) need "$@"; phi="$2"; shift 2 ;;
    --cycles) need "$@"; cycles="$2"; shift 2 ;;
    --amplitude) need "$@"; amplitude="$2"; shift 2 ;;
    --seed) need "$@"; seed="$2"; shift 2 ;;
    --tiny) tiny=1; shift ;;
    --out) need "$@"; out="$2"; shift 2 ;;
    --build) need "$@"; build="$2"; shift 2 ;;
    --no-fringe) fringe_steps=0; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) usage ;;
    *) echo "run.sh: unknown option $1" >&2; usage ;;
  esac
done

case "$engine" in
  lammps) exe="$(command -v lmp || true)"; input="$here/in.shear.lammps" ;;
  liggghts) exe="$(command -v liggghts || true)"; input="$here/in.shear.liggghts" ;;
  *) echo "run.sh: --engine must be lammps or liggghts, not $engine" >&2; exit 2 ;;
esac
[[ -n "$exe" ]] || { echo "run.sh: $engine is not installed (Debian: apt-get install $engine)" >&2; exit 1; }
[[ "$np" =~ ^[1-9][0-9]*$ ]] || { echo "run.sh: --np must be a positive integer, not $np" >&2; exit 2; }

vars=()
if [[ $tiny == 1 ]]; then
  vars+=(-var grains 80 -var phi 0.80 -var cycles 1 -var amplitude 0.02)
  out="${out:-$repo/out/dem_tiny_$engine}"
fi
out="${out:-$repo/out/dem_$engine}"
[[ -n "$grains" ]] && vars+=(-var grains "$grains")
[[ -n "$nu" ]] && vars+=(-var nu "$nu")
[[ -n "$phi" ]] && vars+=(-var phi "$phi")
[[ -n "$cycles" ]] && vars+=(-var cycles "$cycles")
[[ -n "$amplitude" ]] && vars+=(-var amplitude "$amplitude")
[[ -n "$seed" ]] && vars+=(-var seed "$seed")
mkdir -p "$out"
out="$(cd "$out" && pwd)"
rm -f "$out"/atoms.dump* "$out"/contacts.dump* "$out"/virial.txt "$out"/ke.txt

launch=("$exe")
if [[ "$np" -gt 1 ]]; then
  command -v mpirun > /dev/null || { echo "run.sh: --np $np needs mpirun" >&2; exit 1; }
  mpi=(mpirun -np "$np")
  [[ $(id -u) == 0 ]] && mpi+=(--allow-run-as-root)
  [[ "$np" -gt "$(nproc)" ]] && mpi+=(--oversubscribe)
  launch=("${mpi[@]}" "$exe")
fi

screen_filter=(cat)
if [[ $engine == liggghts ]]; then
  # in.shear.liggghts applies its rotational drag between chunks of nrot timesteps (runs with
  # "every"); it pauses its log around them (-var logfile: the file to re-open) and the screen
  # lines of every chunk (thermo header and lines, loop time, the set and its echo) are dropped
  vars+=(-var logfile "$out/shear.log")
  screen_filter=(grep -v -E '^(Setting atom values \.\.\.| +[0-9]+ settings made for omegaz|set group all omegaz.*|Loop time of .* for [0-9]+ steps with .*| +Step +Atoms .*| +[0-9]+ +[0-9]+( +[-+0-9.eEnaif]+){5} *|)$')
fi

echo "run.sh: $engine on $np process(es) -> $out"
start=$(date +%s.%N)
if ! "${launch[@]}" -in "$input" -var out "$out" "${vars[@]}" "${extra[@]}" \
     -log "$out/shear.log" 2>&1 | "${screen_filter[@]}" > "$out/shear.screen"; then
  echo "run.sh: $engine failed; the end of $out/shear.screen:" >&2
  tail -5 "$out/shear.screen" >&2
  exit 1
fi
end=$(date +%s.%N)
snapshots=$(grep -c '^ITEM: TIMESTEP' "$out/atoms.dump")
printf 'run.sh: %s done in %.1f s wall, %d snapshots\n' "$engine" "$(echo "$end - $start" | bc)" "$snapshots"

if [[ $engine == liggghts ]]; then
  # LIGGGHTS writes the dumps' BOX BOUNDS with %g (6 significant digits: ~1e-6 m off here, too
  # coarse for the strain and the periodic unwrapping); in.shear.liggghts prints every
  # snapshot's box at %.15g to box.txt: put those bounds into the dumps
  for f in "$out"/atoms.dump* "$out"/contacts.dump*; do
    [[ -f $f ]] || continue
    reader=(cat); writer=(cat)
    [[ $f == *.gz ]] && { reader=(gzip -dc); writer=(gzip -c); }
    if ! "${reader[@]}" "$f" | awk -v boxfile="$out/box.txt" '
        BEGIN { while ((getline l < boxfile) > 0) if (l !~ /^#/) { split(l, b, " ")
                  box[b[1]] = b[2] " " b[3] "\n" b[4] " " b[5] "\n" b[6] " " b[7] } }
        want { step = $1; want = 0 }
        /^ITEM: TIMESTEP/ { want = 1 }
        /^ITEM: BOX BOUNDS/ { print
          if (!(step in box)) { print "no box in box.txt for timestep " step > "/dev/stderr"; exit 1 }
          print box[step]; skip = 3; next }
        skip > 0 { skip--; next }
        { print }' | "${writer[@]}" > "$f.tmp"; then
      echo "run.sh: could not put box.txt's bounds into $f" >&2; rm -f "$f.tmp"; exit 1
    fi
    mv "$f.tmp" "$f"
  done
fi

if [[ $engine == lammps ]] && command -v python3 > /dev/null; then
  python3 "$here/check_dumps.py" "$out" > "$out/check.txt" || {
    echo "run.sh: dump checks failed (see $out/check.txt):" >&2; tail -1 "$out/check.txt" >&2; exit 1; }
  tail -1 "$out/check.txt"
fi

[[ $fringe_steps == 1 ]] || exit 0
fringe="$build/apps/fringe"
[[ -x "$fringe" ]] || fringe="$build/fringe"
if [[ ! -x "$fringe" ]]; then
  echo "run.sh: no fringe binary in $build (cmake --build $build --target fringe); engine output kept in $out"
  exit 0
fi
if ! "$fringe" import --help > /dev/null 2>&1; then
  echo "run.sh: $fringe has no 'import dem' yet; engine output kept in $out"
  exit 0
fi

if [[ $engine == lammps ]]; then
  atom_cols="theta=v_theta,sxx=c_sa[1],syy=c_sa[2],sxy=c_sa[4]"
  contact_cols="a=c_pl[1],b=c_pl[2],dist=c_pf[1],fn=c_pf[2],ftx=c_pf[3],fty=c_pf[4]"
else
  # LIGGGHTS: c_cl = x1 y1 z1 x2 y2 z2 id1 id2 periodic fnx fny fnz ftx fty ftz delta
  atom_cols="theta=v_vtheta,sxx=c_sa[1],syy=c_sa[2],sxy=c_sa[4]"
  contact_cols="a=c_cl[7],b=c_cl[8],fnx=c_cl[10],fny=c_cl[11],ftx=c_cl[13],fty=c_cl[14]"
fi
set -x
"$fringe" import dem --atoms "$out/atoms.dump" --contacts "$out/contacts.dump" \
  --atom-columns "$atom_cols" --contact-columns "$contact_cols" \
  --length-scale 1000 --out "$out/run"
"$fringe" avalanches --tracks "$out/run/tracks.csv" --contacts "$out/run/contacts.csv" \
  --steps "$out/run/steps.csv" --preset paper_simulation --out "$out/run/avalanches"
"$fringe" report "$out/run" --preset paper_simulation
