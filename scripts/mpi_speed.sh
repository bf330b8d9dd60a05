#!/usr/bin/env bash
# Training and classification speed over MPI ranks against threads, measured by timing real runs
# of the dvs program side by side: 1 process x T threads, R ranks x 1 thread, and 1 process x 1
# thread (the one-core baseline), alternated REPEATS times; prints the median of each.
# Usage: scripts/mpi_speed.sh --train FILE --classify FILE [options]
#   --train FILE      labelled training file (e.g. ../shared/data/oakland3d/oakland_part2_ac.xyz_label_conf)
#   --classify FILE   file to classify (e.g. ../shared/data/oakland3d/oakland_part2_ai.xyz_label_conf)
#   --class-map MAP   class map of the files (default: classmap-5.csv beside --train)
#   --model NAME      ms3, ms1 or voxnet (default ms3)
#   --ranks R         ranks, and threads of the threaded run (default 2)
#   --batch B         training batch size (default 16)
#   --samples N       training centres per class (default 40: one epoch of 5 x 40 samples)
#   --repeats K       alternated repetitions (default 3)
#   --dvs PATH        the dvs program, built with MPI (default build/cli/dvs)
#   --out DIR         work folder (default mpi_speed_out)
# Everything after -- goes to each dvs classify (e.g. --no-refine). Training: samples/s of the
# epoch (metrics.csv; no validation, no prior tuning). Classification: wall seconds of the whole
# command (reading and writing included) and the points/s its profile reports.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
train="" classify="" map="" model=ms3 ranks=2 batch=16 samples=40 repeats=3 dvs="$root/build/cli/dvs" out=mpi_speed_out
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "mpi_speed.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --train) train=${2:?--train needs a file}; shift 2 ;;
    --classify) classify=${2:?--classify needs a file}; shift 2 ;;
    --class-map) map=${2:?--class-map needs a map}; shift 2 ;;
    --model) model=${2:?--model needs a name}; shift 2 ;;
    --ranks) ranks=${2:?--ranks needs a number}; shift 2 ;;
    --batch) batch=${2:?--batch needs a number}; shift 2 ;;
    --samples) samples=${2:?--samples needs a number}; shift 2 ;;
    --repeats) repeats=${2:?--repeats needs a number}; shift 2 ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --) shift; break ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -n "$train" ] && [ -f "$train" ] || die "--train FILE is required and must exist (see --help)"
[ -n "$classify" ] && [ -f "$classify" ] || die "--classify FILE is required and must exist (see --help)"
[ -n "$map" ] || map="$(dirname "$train")/classmap-5.csv"
[ -x "$dvs" ] || die "$dvs: not found; build first or give --dvs"
command -v mpirun > /dev/null || die "mpirun not found (Debian: openmpi-bin)"
mkdir -p "$out"
# Open MPI in a container: root, more ranks than cores, no single-copy shared memory.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none
unset DVS_THREADS

variants=("threads:1:$ranks" "ranks:$ranks:1" "alone:1:1")
launch() {  # launch KIND RANKS THREADS -- command...: DVS_THREADS (the pool) and --threads (the voxelizer) agree
  local kind=$1 r=$2 t=$3; shift 4
  if [ "$kind" = ranks ]; then DVS_THREADS=$t mpirun -np "$r" "$@"; else DVS_THREADS=$t "$@"; fi
}
median() { sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2}'; }

echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores; dvs $("$dvs" --version | sed 's/^dvs //')"
echo "training: $model, batch $batch, $samples centres per class, one epoch; $repeats alternated repetitions"
for k in $(seq 1 "$repeats"); do
  for v in "${variants[@]}"; do
    IFS=: read -r kind r t <<< "$v"
    run="$out/train_${kind}_$k"
    rm -rf "$run"
    launch "$kind" "$r" "$t" -- "$dvs" train --model "$model" --class-map "$map" --train "$train" --out "$run" --epochs 1 \
      --points-per-class "$samples" --batch-size "$batch" --prior-exponent 0 --threads "$t" > "$run.log" 2>&1 ||
      die "training failed, see $run.log"
    awk -F, 'NR == 2 {print $(NF-1)}' "$run/metrics.csv" > "$out/train_${kind}_$k.rate"
  done
done
for v in "${variants[@]}"; do
  IFS=: read -r kind r t <<< "$v"
  printf 'train    %-8s %d rank(s) x %d thread(s): %8.2f samples/s (median of %s)\n' "$kind" "$r" "$t" \
    "$(cat "$out"/train_"$kind"_*.rate | median)" "$(cat "$out"/train_"$kind"_*.rate | tr '\n' ' ')"
done

model_file="$out/train_alone_1/last.safetensors"
echo "classification of $(basename "$classify") with $model_file (one epoch's weights: the speed, not the labels), options: $*"
for k in $(seq 1 "$repeats"); do
  for v in "${variants[@]}"; do
    IFS=: read -r kind r t <<< "$v"
    base="$out/classify_${kind}_$k"
    start=$(date +%s.%N)
    launch "$kind" "$r" "$t" -- "$dvs" classify --model "$model_file" "$classify" -o "$base.ply" --threads "$t" \
      --class-map "$map" --profile "$base.json" "$@" > "$base.log" 2>&1 || die "classification failed, see $base.log"
    end=$(date +%s.%N)
    awk -v a="$start" -v b="$end" 'BEGIN {printf "%.3f\n", b - a}' > "$base.seconds"
  done
done
# Ranks of one thread must write the file of one process of one thread, byte for byte; another
# thread count rounds the pool's partial sums otherwise (the confidences' last bits), not the labels.
for v in "${variants[@]}"; do
  IFS=: read -r kind r t <<< "$v"
  reference="$out/classify_alone_1.ply"
  [ "$t" = 1 ] || reference="$out/classify_${kind}_1.ply"
  for f in "$out"/classify_"$kind"_*.ply; do cmp -s "$f" "$reference" || die "$f differs from $reference"; done
  printf 'classify %-8s %d rank(s) x %d thread(s): %8.2f s (median of %s)\n' "$kind" "$r" "$t" \
    "$(cat "$out"/classify_"$kind"_*.seconds | median)" "$(cat "$out"/classify_"$kind"_*.seconds | tr '\n' ' ')"
done
echo "each classification wrote the file of the same thread count, byte for byte (ranks x 1 thread: that of 1 process x 1 thread)"
