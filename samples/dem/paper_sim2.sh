#!/usr/bin/env bash
# The paper's simulation 2 (Table tabNum: nu 0.7, phi 0.784) at the paper's size.
# The paper gives no grain count for its simulations, only that they use the experiment's
# load cell (44 x 40 cm^2) and change phi through the number of disks: 0.784 x 0.44 x 0.40 m^2
# over the mean disk area (3.3:1 of 12.7 / 15.875 mm) = 963 disks. Shear as the experiments:
# 0.25 % steps to a 20 % amplitude (80 steps a leg, 160 a cycle); the paper states no cycle
# count for its simulations, the experiments ran 50 (default here, --cycles to change).
#
#   samples/dem/paper_sim2.sh [--np N] [--cycles C] [--out DIR] [--engine lammps|liggghts]
#                             [--sbatch [FILE]] [--build DIR]
# --sbatch prints (or writes to FILE) a SLURM batch script running the same with srun.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
np=1 cycles=50 out="$here/../../out/paper_sim2" engine=lammps sbatch=0 sbfile="" build=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --np) np="$2"; shift 2 ;;
    --cycles) cycles="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --engine) engine="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --sbatch) sbatch=1; if [[ $# -ge 2 && "$2" != --* ]]; then sbfile="$2"; shift; fi; shift ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "paper_sim2.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
args=(--engine "$engine" --grains 963 --phi 0.784 --nu 0.7 --cycles "$cycles" --amplitude 0.20 --out "$out")
[[ -n "$build" ]] && args+=(--build "$build")
if [[ $sbatch == 0 ]]; then
  exec "$here/run.sh" --np "$np" "${args[@]}"
fi
exe=lmp; [[ $engine == liggghts ]] && exe=liggghts
input="$here/in.shear.$engine"
script=$(cat <<EOS
#!/usr/bin/env bash
#SBATCH --job-name=fringe-sim2
#SBATCH --ntasks=$np
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --output=$out/slurm-%j.out
set -euo pipefail
mkdir -p "$out"
# the engine under srun (one MPI rank a task), then the Fringe steps serially
srun --ntasks=$np $exe -in "$input" -var out "$out" -var grains 963 -var phi 0.784 -var nu 0.7 \\
  -var cycles $cycles -var amplitude 0.20 -log "$out/shear.log" > "$out/shear.screen"
# import, avalanches, report (run.sh with the engine step skipped is not available: call
# the Fringe commands of run.sh directly)
$(sed -n '/^if \[\[ \$engine == lammps \]\]; then$/,$p' "$here/run.sh" | grep -v '^set -x' | sed "s|\\\$engine|$engine|g; s|\\\$out|$out|g; s|\\\$fringe|${build:-$here/../../build}/apps/fringe|g")
EOS
)
if [[ -n "$sbfile" ]]; then printf '%s\n' "$script" > "$sbfile"; echo "wrote $sbfile (sbatch $sbfile)"; else printf '%s\n' "$script"; fi
