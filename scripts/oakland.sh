#!/usr/bin/env bash
# The Oakland 3-D benchmark protocol in one go: train on ac ad ae ag ah, validate on ai,
# classify the five scoring files ai aj ak al ao with the last checkpoint, optionally smooth the
# labels, and score every labelled point of the five files together (one summed confusion matrix).
# Other splits of the ten part2 files with --train, --val and --score (scripts/oakland_heldout.sh
# validates on a training file that the network is not trained on).
# Usage: scripts/oakland.sh [options]          (docs/cli.md, "scripts/oakland.sh")
#   --data DIR            the oakland_part2_*.xyz_label_conf files (default $DVS_DATA_DIR/oakland3d,
#                         else ../shared/data/oakland3d beside the repository)
#   --train A,B,..        the training files, by their part2 name (default ac,ad,ae,ag,ah)
#   --val A               the validation file of the training run (default ai, a scoring file;
#                         none: no validation, as when a held-out choice is refitted on the whole
#                         training half; the best checkpoint is then the epoch of least loss)
#   --score A,B,..        the files classified and scored (default ai,aj,ak,al,ao)
#   --model M             ms3, ms1 or voxnet (default ms3)
#   --seed S              training seed (default 1)
#   --epochs E            training epochs (default 20)
#   --points-per-class N  training centres per class and epoch (default 1000, the paper's)
#   --out DIR             output folder (default oakland_out)
#   --cell S              classify: one network call per cell of S metres (default: dvs classify's,
#                         the finest voxel size, so every point is labelled from its own cell as in
#                         the paper; a coarser cell is much cheaper but blurs thin poles and wires)
#   --input-cell S        classify: subsampling of the network's input (default: dvs classify's,
#                         0.02 m, which is training's --subsample: the network sees the density it
#                         was trained on)
#   --views V             classify: test-time augmentation, the mean probabilities over V = 1, 2, 4
#                         or 8 symmetric views of each grid (dvs classify --views; default 1, none);
#                         V times the classification time
#   --refine R1[,R2..]    classify: after the pass at --cell, classify the points near a class
#                         boundary again from one centre per finer cell R1, then R2 (dvs classify
#                         --refine; default none). With --prior-exponent the scoring files' boundaries
#                         are those of the corrected classes (dvs classify --priors-from); the
#                         training files classified for "tune" follow the network's own classes
#   --checkpoint C        last (default) or best: which checkpoint classifies the scoring files.
#                         With the default split validation runs on ai, itself a scoring file, so
#                         "best" picks the epoch on test data (an optimistic score); it is there to
#                         compare, not to report, unless --val names a file outside --score.
#   --sparsify K          train: the augmentation dvs train --sparsify K (not the paper's): half
#                         of the training neighbourhoods thinned to a share of their points drawn
#                         log-uniformly in [K, 1], as a farther scan sees them (default: off)
#   --mix P               train: the augmentation dvs train --mix P (not the paper's): with
#                         probability P a training neighbourhood gets the surroundings of another
#                         training point added, beyond 0.25 m of its centre (default: off)
#   --lr-decay F          train: the learning rate times F after each epoch (dvs train --lr-decay;
#                         default: none, a constant rate)
#   --val-cell S          train: validation classifies one centre per cell of S metres (default:
#                         dvs train's, the finest voxel size; each epoch then classifies all of ai)
#   --prior-exponent A    correct the class-balanced network's probabilities for the class
#                         frequencies f of the training files: class = argmax p_c f_c^A (dvs
#                         reweight; 0: none, 1: Bayes' full prior). "tune" picks A from 0, 0.1 .. 1,
#                         1.25, 1.5 by the mean IoU on the training files, classified for this
#                         (never on the scoring files): OUT/prior_tuning.txt. The network's own scores are kept as
#                         OUT/eval_unweighted.*. Default: none.
#   --adapt-priors A      instead: weights pi^A from each scoring file's own class priors pi,
#                         estimated by dvs classify --adapt-priors (EM on the network's probabilities
#                         after the coarse pass; Saerens et al. 2002), so no training-file mix is assumed
#   --smooth K            smooth the labels by a K-nearest-neighbour vote before scoring (default:
#                         none; after the prior correction); the unsmoothed scores are kept as
#                         OUT/eval_raw.*
#   --smooth-keep C1[,C2..] with --smooth: points of these class indices keep their class (they
#                         still vote; dvs smooth --keep-classes), e.g. 3,4: pole and wire
#   --threads T           threads of the network (DVS_THREADS) and of the voxelizer (dvs --threads);
#                         default: all cores. A run is reproducible for a given seed and thread count.
#   --dvs PATH            the dvs program (default build/cli/dvs)
#
# Writes OUT/run/ (the training run), OUT/classified/*.ply (with the network's probability of
# every class, prob_<class>, so that a prior correction can be applied later), OUT/eval.{txt,json,csv} (per-file
# lines, then the metrics of all five files), OUT/learning_curve.png (validation mIoU per epoch),
# OUT/timings.txt (seconds per stage), OUT/checkpoint.txt (sha256sum and dvs info of
# the checkpoint used) and OUT/settings.txt. Run again with the same --out to continue: an
# interrupted training resumes from its last finished epoch (OUT/run/state.json), files already
# classified with the same checkpoint and cells are not classified again, the rest is redone.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
data=""
model=ms3
seed=1
epochs=20
points=1000
out=oakland_out
cell=""
input_cell=""
val_cell=""
checkpoint=last
smooth=""
smooth_keep=""
views=""
refine=""
prior=""
adapt=""
threads=""
sparsify=""
mix=""
lr_decay=""
train_names=ac,ad,ae,ag,ah
val_name=ai
score_names=ai,aj,ak,al,ao
dvs="$root/build/cli/dvs"
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "oakland.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --data) data=${2:?--data needs a folder}; shift 2 ;;
    --model) model=${2:?--model needs ms3, ms1 or voxnet}; shift 2 ;;
    --seed) seed=${2:?--seed needs a number}; shift 2 ;;
    --epochs) epochs=${2:?--epochs needs a number}; shift 2 ;;
    --points-per-class) points=${2:?--points-per-class needs a number}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --cell) cell=${2:?--cell needs metres}; shift 2 ;;
    --input-cell) input_cell=${2:?--input-cell needs metres}; shift 2 ;;
    --val-cell) val_cell=${2:?--val-cell needs metres}; shift 2 ;;
    --views) views=${2:?--views needs 1, 2, 4 or 8}; shift 2 ;;
    --refine) refine=${2:?--refine needs cells in metres, comma-separated}; shift 2 ;;
    --checkpoint) checkpoint=${2:?--checkpoint needs last or best}; shift 2 ;;
    --smooth) smooth=${2:?--smooth needs a neighbour count}; shift 2 ;;
    --smooth-keep) smooth_keep=${2:?--smooth-keep needs class indices, comma-separated}; shift 2 ;;
    --prior-exponent) prior=${2:?--prior-exponent needs a number or tune}; shift 2 ;;
    --adapt-priors) adapt=${2:?--adapt-priors needs an exponent}; shift 2 ;;
    --threads) threads=${2:?--threads needs a number}; shift 2 ;;
    --sparsify) sparsify=${2:?--sparsify needs the least share kept, in (0, 1]}; shift 2 ;;
    --mix) mix=${2:?--mix needs a probability, in (0, 1]}; shift 2 ;;
    --lr-decay) lr_decay=${2:?--lr-decay needs a factor, in (0, 1]}; shift 2 ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --train) train_names=${2:?--train needs part2 names, comma-separated}; shift 2 ;;
    --val) val_name=${2:?--val needs a part2 name}; shift 2 ;;
    --score) score_names=${2:?--score needs part2 names, comma-separated}; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
case "$checkpoint" in last|best) ;; *) die "--checkpoint: expected last or best, got '$checkpoint'" ;; esac
case "${views:-1}" in 1|2|4|8) ;; *) die "--views: expected 1, 2, 4 or 8, got '$views'" ;; esac
if [ -n "$prior" ] && [ "$prior" != tune ]; then
  awk -v a="$prior" 'BEGIN { exit !(a + 0 == a && a >= 0) }' || die "--prior-exponent: expected a number >= 0 or tune, got '$prior'"
fi
if [ -n "$adapt" ]; then
  [ -z "$prior" ] || die "--adapt-priors: give it or --prior-exponent, not both"
  awk -v a="$adapt" 'BEGIN { exit !(a + 0 == a && a >= 0) }' || die "--adapt-priors: expected a number >= 0, got '$adapt'"
fi
# unit_fraction OPTION WHAT VALUE: VALUE in (0, 1] in one spelling (%g), compared below with the run's.
unit_fraction() {
  awk -v v="$3" 'BEGIN { exit !(v + 0 == v && v > 0 && v <= 1) }' || die "$1: expected $2 in (0, 1], got '$3'"
  awk -v v="$3" 'BEGIN { printf "%g", v }'
}
[ -z "$sparsify" ] || sparsify=$(unit_fraction --sparsify "a share" "$sparsify")
[ -z "$mix" ] || mix=$(unit_fraction --mix "a probability" "$mix")
[ -z "$lr_decay" ] || lr_decay=$(unit_fraction --lr-decay "a factor" "$lr_decay")
case "$model" in
  ms3) model_type=MS3_DVS ;; ms1) model_type=MS1_DVS ;; voxnet) model_type=VoxNet ;;
  *) die "--model: unknown model '$model' (expected ms3, ms1 or voxnet)" ;;
esac
if [ -z "$data" ]; then
  if [ -n "${DVS_DATA_DIR:-}" ]; then data="$DVS_DATA_DIR/oakland3d"; else data="$root/../shared/data/oakland3d"; fi
fi
[ -x "$dvs" ] || die "$dvs: not found; build first (cmake --build build --target dvs_cli) or give --dvs"
[ -d "$data" ] || die "$data: no such folder; give --data or set DVS_DATA_DIR"
# Absolute paths: the run's config.json records the training files, and a resume may start elsewhere.
data=$(cd "$data" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
thread_args=()
if [ -n "$threads" ]; then
  export DVS_THREADS=$threads
  thread_args=(--threads "$threads")
fi
file_of() { echo "$data/oakland_part2_$1.xyz_label_conf"; }
train_files=() score_files=()
IFS=, read -r -a names <<< "$train_names"
for s in "${names[@]}"; do train_files+=("$(file_of "$s")"); done
IFS=, read -r -a names <<< "$score_names"
for s in "${names[@]}"; do score_files+=("$(file_of "$s")"); done
[ ${#train_files[@]} -gt 0 ] && [ ${#score_files[@]} -gt 0 ] || die "--train and --score each need at least one file"
for s in ${train_names//,/ }; do
  case ",$val_name," in ",$s,") die "--val $val_name is also a training file" ;; esac
done
val_files=()
[ "$val_name" = none ] || val_files=("$(file_of "$val_name")")
for f in "${train_files[@]}" "${score_files[@]}" "${val_files[@]}"; do [ -f "$f" ] || die "$f: missing"; done

# Stage timings, in seconds; the file is written once all stages are done.
timings=()
now() { date +%s.%N; }
stage_done() { timings+=("$1 $(awk -v a="$2" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')"); }
# Runs "$2 ..." into the file $1, which appears under its name only once the command succeeded.
write_output() {
  local file=$1; shift
  if "$@" > "$file.tmp.$$"; then mv -f "$file.tmp.$$" "$file"; else rm -f "$file.tmp.$$"; return 1; fi
}
started=$(now)

echo "== oakland.sh: $model, seed $seed, $epochs epoch(s) x $points points/class, out $out"
t=$(now)
if [ -f "$out/run/state.json" ]; then
  # A resumed run takes its settings from its config.json: refuse one made with another model or seed.
  have_model=$(sed -n 's/^  "model": "\(.*\)",*$/\1/p' "$out/run/config.json")
  have_seed=$(sed -n 's/^  "seed": \([0-9]*\),*$/\1/p' "$out/run/config.json")
  if [ "$have_model" != "$model_type" ] || [ "$have_seed" != "$seed" ]; then
    die "$out/run holds a run of $have_model with seed $have_seed, not $model_type with seed $seed; choose another --out"
  fi
  # ... or one trained on other files (config.json lists them one per line, in order).
  have_files=$(sed -n '/^  "train_files": \[/,/^  \]/{s/^    "\(.*\)",*$/\1/p}' "$out/run/config.json")
  if [ "$have_files" != "$(printf '%s\n' "${train_files[@]}")" ]; then
    die "$out/run was trained on other files ($(echo $have_files)); choose another --out"
  fi
  # ... or with another augmentation (a run from before the key has none).
  have_sparsify=none
  if grep -q '^    "sparsify": true' "$out/run/config.json"; then
    have_sparsify=$(sed -n 's/^    "sparsify_min_keep": \([0-9.e+-]*\),*$/\1/p' "$out/run/config.json" | awk '{ printf "%g", $1 }')
  fi
  [ "$have_sparsify" = "${sparsify:-none}" ] || \
    die "$out/run was trained with --sparsify $have_sparsify, not ${sparsify:-none}; choose another --out"
  # same_as_run OPTION KEY OFF WANTED: config.json's "KEY": value (%g; absent or OFF: none) must be
  # WANTED (empty or OFF: none).
  same_as_run() {
    local have want=${4:-none}
    have=$(sed -n "s/^ *\"$2\": \([0-9.e+-]*\),*\$/\1/p" "$out/run/config.json" | awk '{ printf "%g", $1 }')
    [ -n "$have" ] && [ "$have" != "$3" ] || have=none
    [ "$want" != "$3" ] || want=none
    [ "$have" = "$want" ] || die "$out/run was trained with $1 $have, not $want; choose another --out"
  }
  same_as_run --mix mix_probability 0 "$mix"
  same_as_run --lr-decay lr_decay 1 "$lr_decay"

  echo "== resuming $out/run"
  "$dvs" train --resume "$out/run" --epochs "$epochs"  # the run keeps its own --threads
else
  # No state.json: no epoch finished (a fresh folder, or one killed in its first epoch): start over.
  val_args=()
  [ -n "$val_cell" ] && val_args=(--val-cell "$val_cell")
  [ -n "$sparsify" ] && val_args+=(--sparsify "$sparsify")
  [ -n "$mix" ] && val_args+=(--mix "$mix")
  [ -n "$lr_decay" ] && val_args+=(--lr-decay "$lr_decay")
  [ ${#val_files[@]} -gt 0 ] && val_args+=(--val "${val_files[@]}")
  "$dvs" train --model "$model" --class-map oakland3d-5 --train "${train_files[@]}" \
    --epochs "$epochs" --points-per-class "$points" --seed "$seed" "${val_args[@]}" "${thread_args[@]}" --out "$out/run"
fi
stage_done train "$t"
best="$out/run/$checkpoint.safetensors"
[ -f "$best" ] || die "$best: missing after training"
best_sha=$(sha256sum "$best" | cut -d' ' -f1)

classify_args=(--probabilities)
[ -n "$cell" ] && classify_args+=(--cell "$cell")
[ -n "$input_cell" ] && classify_args+=(--input-cell "$input_cell")
[ -n "$views" ] && classify_args+=(--views "$views")
[ -n "$refine" ] && classify_args+=(--refine "$refine")
# classify_files FOLDER FILE...: classifies each FILE into FOLDER/NAME.ply (with classify_args and
# extra_args); the outputs are listed in the array `classified`.
extra_args=()
classify_files() {
  local folder=$1; shift
  mkdir -p "$folder"
  classified=()
  local f name pred key t
  for f in "$@"; do
    name=$(basename "$f" .xyz_label_conf)
    pred="$folder/$name.ply"
    # A .key beside each output records what made it, so a rerun skips only what would not change.
    key="$best_sha ${classify_args[*]}${extra_args[*]:+ ${extra_args[*]}}"
    t=$(now)
    if [ -f "$pred" ] && [ "$(cat "$pred.key" 2>/dev/null)" = "$key" ]; then
      echo "== $name: already classified with this checkpoint"
    else
      echo "== classifying $name"
      rm -f "$pred.key"
      "$dvs" classify --model "$best" "$f" -o "$pred" "${classify_args[@]}" "${extra_args[@]}" "${thread_args[@]}"
      write_output "$pred.key" echo "$key"
    fi
    stage_done "classify_$name" "$t"
    classified+=("$pred")
  done
}

# Scores all pairs together into OUT/$1.{txt,json,csv}.
evaluate() {
  local prefix=$1; shift
  local t
  t=$(now)
  write_output "$out/$prefix.txt" "$dvs" eval --class-map oakland3d-5 --pred "$@" --truth "${score_files[@]}" \
    --json "$out/$prefix.json" --csv "$out/$prefix.csv"
  stage_done "$prefix" "$t"
}
# reweight_files A SUFFIX PRED...: the prior-corrected copies PRED%.ply.SUFFIX.ply, listed in `reweighted`.
reweight_files() {
  local a=$1 suffix=$2; shift 2
  reweighted=()
  local pred
  for pred in "$@"; do
    "$dvs" reweight "$pred" -o "${pred%.ply}.$suffix.ply" --class-map oakland3d-5 \
      --priors-from "${train_files[@]}" --prior-exponent "$a" > /dev/null
    reweighted+=("${pred%.ply}.$suffix.ply")
  done
}
# The mean IoU of the last line of a dvs eval table.
miou_of() { sed -n 's/.*  mIoU \([0-9.]*\).*/\1/p' "$1" | tail -n 1; }
# The exponent is chosen first, so that the scoring files can be refined at the corrected classes'
# boundaries.
if [ "$prior" = tune ]; then
  t=$(now)
  classify_files "$out/classified_train" "${train_files[@]}"
  train_preds=("${classified[@]}")
  echo "== tuning the prior exponent on the training files"
  tuning="exponent training_mIoU"
  best_a="" best_miou=-1
  for a in 0 0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9 1 1.25 1.5; do
    reweight_files "$a" tuning "${train_preds[@]}"
    "$dvs" eval --class-map oakland3d-5 --pred "${reweighted[@]}" --truth "${train_files[@]}" > "$out/tuning.tmp.$$"
    m=$(miou_of "$out/tuning.tmp.$$")
    echo "   exponent $a: training mIoU $m"
    tuning+=$'\n'"$a $m"
    if awk -v m="$m" -v b="$best_miou" 'BEGIN { exit !(m > b) }'; then best_a=$a best_miou=$m; fi
  done
  rm -f "$out/tuning.tmp.$$" "$out"/classified_train/*.tuning.ply
  write_output "$out/prior_tuning.txt" printf '%s\nchosen %s\n' "$tuning" "$best_a"
  echo "== prior exponent $best_a (training mIoU $best_miou)"
  prior=$best_a
  stage_done tune_prior "$t"
fi
# With --refine the boundaries to refine are those of the corrected classes: classify applies the
# correction itself (the probabilities it keeps are still the network's own).
if [ -n "$refine" ] && [ -n "$prior" ]; then
  extra_args=(--class-map oakland3d-5 --priors-from "${train_files[@]}" --prior-exponent "$prior")
fi
# Adapted priors: dvs classify corrects the classes it writes (the probabilities stay the network's).
[ -n "$adapt" ] && extra_args=(--adapt-priors --prior-exponent "$adapt")
classify_files "$out/classified" "${score_files[@]}"
preds=("${classified[@]}")
extra_args=()
if [ -n "$adapt" ]; then
  reweight_files 0 unweighted "${preds[@]}"
  evaluate eval_unweighted "${reweighted[@]}"
  rm -f "${reweighted[@]}" "$out"/prior_tuning.txt "$out"/classified/*.prior*.ply
elif [ -n "$prior" ]; then
  # The network's own classes (exponent 0: the argmax of the kept probabilities).
  reweight_files 0 unweighted "${preds[@]}"
  evaluate eval_unweighted "${reweighted[@]}"
  rm -f "${reweighted[@]}"
  t=$(now)
  reweight_files "$prior" prior "${preds[@]}"
  stage_done reweight "$t"
  preds=("${reweighted[@]}")
else  # no prior correction this time: results of an earlier run with it would mislead
  rm -f "$out"/eval_unweighted.{txt,json,csv} "$out"/prior_tuning.txt "$out"/classified/*.prior*.ply
fi
keep_args=()
[ -n "$smooth_keep" ] && keep_args=(--keep-classes ${smooth_keep//,/ })
if [ -n "$smooth" ]; then
  evaluate eval_raw "${preds[@]}"
  smoothed=()
  for pred in "${preds[@]}"; do
    t=$(now)
    "$dvs" smooth "$pred" -o "${pred%.ply}.smoothed.ply" --k "$smooth" "${keep_args[@]}"
    stage_done "smooth_$(basename "$pred" .ply)" "$t"
    smoothed+=("${pred%.ply}.smoothed.ply")
  done
  preds=("${smoothed[@]}")
else  # no smoothing this time: results of an earlier run with it would mislead
  rm -f "$out"/eval_raw.{txt,json,csv} "$out"/classified/*.smoothed.ply
fi
evaluate eval "${preds[@]}"
cat "$out/eval.txt"

t=$(now)
"$dvs" plot "$out/run/metrics.csv" -o "$out/learning_curve.png"
stage_done plot "$t"

t=$(now)
checkpoint_text() { sha256sum "$best" && echo && "$dvs" info "$best"; }
write_output "$out/checkpoint.txt" checkpoint_text
stage_done checkpoint "$t"

settings_text() {
  echo "model $model ($model_type)"
  echo "seed $seed"
  echo "train $train_names"
  echo "val $val_name"
  echo "score $score_names"
  echo "epochs $epochs"
  echo "points_per_class $points"
  echo "sparsify ${sparsify:-none}"
  echo "mix ${mix:-none}"
  echo "lr_decay ${lr_decay:-none}"
  echo "val_cell ${val_cell:-default}"
  echo "cell ${cell:-default}"
  echo "input_cell ${input_cell:-default}"
  echo "views ${views:-1}"
  echo "refine ${refine:-none}"
  echo "prior_exponent ${prior:-none}"
  echo "adapt_priors ${adapt:-none}"
  echo "smooth_k ${smooth:-none}"
  echo "smooth_keep ${smooth_keep:-none}"
  echo "checkpoint $checkpoint"
  echo "threads ${DVS_THREADS:-all}"
  echo "data $data"
  "$dvs" --version
}
write_output "$out/settings.txt" settings_text
stage_done total "$started"
write_output "$out/timings.txt" printf '%s\n' "${timings[@]}"
echo "== done: $out/eval.json, $out/eval.csv, $out/learning_curve.png, $out/timings.txt, $out/checkpoint.txt"
