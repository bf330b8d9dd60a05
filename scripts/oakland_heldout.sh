#!/usr/bin/env bash
# The Oakland 3-D protocol with every setting chosen on a held-out file: train on four of the five
# files of one half of part2, validate on the fifth (never trained on, never scored), choose there
# the epoch (the best checkpoint on it), the prior exponent and the classification settings, then
# classify and score the other half's five files once, with those settings frozen.
# Usage: scripts/oakland_heldout.sh [options]   (docs/cli.md, "scripts/oakland_heldout.sh")
#   --fold F              1 (default): train ac ad ae ag, validate ah, score ai aj ak al ao (the
#                         benchmark's scoring files); 2: train ai aj ak ao, validate al, score ac ad
#                         ae ag ah (the roles of the halves swapped). The validation file of each
#                         half is the one whose rarest class has the most labelled points (ah: 413
#                         wire points; al: 49 wire, where ai and aj have no facade, ak no wire, ao 9
#                         wire), so that every class weighs in the choices; only the training
#                         half's labels decide it
#   --candidates LIST     the classification settings compared on the validation file, separated by
#                         ';', each a list of scripts/oakland.sh options (default "--refine 0.5,0.25;
#                         --refine 0.5,0.25 --views 4;--refine 0.5,0.25 --smooth 10;--refine 0.5,0.25
#                         --smooth 10 --smooth-keep 3,4": the headline figure's protocol, with and
#                         without test-time views, and a 10-nearest-neighbour vote after it, plain or
#                         leaving the points of pole and wire as they are)
#   --exponents LIST      the prior exponents compared on the validation file (default
#                         "0 0.25 0.5 0.75 1"; 0: no correction)
#   --adapt-exponents LIST the exponents A compared on the validation file for the other kind of
#                         correction, weights pi^A from each file's own class priors pi (EM on the
#                         network's probabilities: dvs classify --adapt-priors), which assumes no
#                         training-file class mix (default "0.5 1"; "": none). The best of both
#                         kinds on the validation file is used (with --shift-factors none; a tie
#                         keeps the training-file kind)
#   --shift-factors LIST  how the corrections are compared (default 8): by dvs prior-shift, on the
#                         validation file and on scenes made from it with each class's odds times
#                         and divided by each factor F; the correction used is the one that falls
#                         least short of the best correction of any scene (a validation file with
#                         its half's class mix cannot tell a correction tuned to that mix from one
#                         that follows the scene's). "none": by the validation file's mIoU alone
#   --checkpoints LIST    the checkpoints compared on the validation file (default "best last"): dvs
#                         train's best epoch on it (its validation mIoU without prior correction;
#                         runs trained before dvs train refined its validation: at --val-cell alone)
#                         and the last epoch, each with its own prior correction and candidate; the
#                         one whose chosen candidate scores highest there is used (a tie keeps the
#                         earlier). Why: on fold 1 (MS3_DVS) the best epoch by the 1 m measure was
#                         the first, 0.4 above the last, while refined and corrected the last scored
#                         4.6 points above it on ah
#   --val-cell S          the epochs' validation classifies one centre per cell of S metres
#                         (default 1, as dvs classify's cells: at the finest voxel size each epoch of
#                         MS1 took 14 minutes of this 2-core machine for ah alone)
#   --move-to-training LIST  scoring files (comma-separated) moved into the training files, scored no
#                         more: a diagnostic, not the protocol (does a file with what the training
#                         half lacks, e.g. fold 2's tall facades in ad, change the other files'
#                         errors?); its figures are not held out
#   --refit               after scoring the held-out network, train it again on the training half
#                         and the validation file together, with every choice kept (the chosen
#                         checkpoint's number of epochs: all of --epochs for "last", the best
#                         epoch's for "best"; the chosen correction, f^A then of the five files'
#                         frequencies; the chosen candidate) and no validation, and score the other
#                         half once with it: OUT/refit/. Why: the choices need a file the network
#                         never saw, the final network does not; on fold 1 the validation file
#                         holds 411 of the half's 588 wire points. At a constant rate the refitted
#                         network's epoch is a draw and every one measured scored lower
#                         (docs/results.md); with --lr-decay the epochs agree
#   --model, --seed, --epochs, --points-per-class, --sparsify, --mix, --lr-decay, --threads, --data,
#   --dvs                 as for scripts/oakland.sh (defaults ms3, 1, 9, 1000)
#   --out DIR             output folder (default oakland_heldout_out)
#
# Writes OUT/run/ (the training run), OUT/choice.txt (every setting tried on the validation file,
# its mIoU there, and what was chosen), OUT/prior_shift.{txt,csv} (the corrections under shifted
# class mixes), OUT/val_K/ (scripts/oakland.sh's outputs for candidate K on
# the validation file) and OUT/score/ (the one scoring run: eval.{txt,json,csv}, per-file lines
# and the metrics of the five files together; with --refit also OUT/refit/, the refitted run's).
# Run again with the same --out to continue: training resumes, files classified already with the
# same checkpoint and settings are not classified again.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
source "$root/scripts/least_regret.sh"
fold=1
candidates="--refine 0.5,0.25;--refine 0.5,0.25 --views 4;--refine 0.5,0.25 --smooth 10;--refine 0.5,0.25 --smooth 10 --smooth-keep 3,4"
exponents="0 0.25 0.5 0.75 1"
adapt_exponents="0.5 1"
shift_factors=8
checkpoints="best last"
model=ms3
seed=1
epochs=9
points=1000
val_cell=1
threads=""
sparsify=""
mix=""
lr_decay=""
refit=0
moved=""
data=""
dvs="$root/build/cli/dvs"
out=oakland_heldout_out
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "oakland_heldout.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --fold) fold=${2:?--fold needs 1 or 2}; shift 2 ;;
    --candidates) candidates=${2:?--candidates needs settings separated by ;}; shift 2 ;;
    --exponents) exponents=${2:?--exponents needs numbers}; shift 2 ;;
    --adapt-exponents) adapt_exponents=$2; shift 2 ;;
    --shift-factors) shift_factors=${2:?--shift-factors needs factors > 1 or none}; shift 2 ;;
    --model) model=${2:?--model needs ms3, ms1 or voxnet}; shift 2 ;;
    --seed) seed=${2:?--seed needs a number}; shift 2 ;;
    --epochs) epochs=${2:?--epochs needs a number}; shift 2 ;;
    --points-per-class) points=${2:?--points-per-class needs a number}; shift 2 ;;
    --checkpoints) checkpoints=${2:?--checkpoints needs best, last or both}; shift 2 ;;
    --val-cell) val_cell=${2:?--val-cell needs metres}; shift 2 ;;
    --threads) threads=${2:?--threads needs a number}; shift 2 ;;
    --sparsify) sparsify=${2:?--sparsify needs the least share kept, in (0, 1]}; shift 2 ;;
    --mix) mix=${2:?--mix needs a probability, in (0, 1]}; shift 2 ;;
    --lr-decay) lr_decay=${2:?--lr-decay needs a factor, in (0, 1]}; shift 2 ;;
    --refit) refit=1; shift ;;
    --move-to-training) moved=${2:?--move-to-training needs scoring files, e.g. ad}; shift 2 ;;
    --data) data=${2:?--data needs a folder}; shift 2 ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
case "$fold" in
  1) train=ac,ad,ae,ag val=ah score=ai,aj,ak,al,ao ;;
  2) train=ai,aj,ak,ao val=al score=ac,ad,ae,ag,ah ;;
  *) die "--fold: expected 1 or 2, got '$fold'" ;;
esac
for f in ${moved//,/ }; do
  case ",$score," in *",$f,"*) ;; *) die "--move-to-training: '$f' is not a scoring file of fold $fold ($score)" ;; esac
  train="$train,$f"
  score=$(echo ",$score," | sed "s/,$f,/,/; s/^,//; s/,\$//")
done
[ -n "$score" ] || die "--move-to-training: no scoring file left"
[ -n "$checkpoints" ] || die "--checkpoints: give best, last or both"
for ck in $checkpoints; do
  case "$ck" in best|last) ;; *) die "--checkpoints: expected best and/or last, got '$ck'" ;; esac
done
for a in $exponents $adapt_exponents; do
  awk -v a="$a" 'BEGIN { exit !(a + 0 == a && a >= 0) }' || die "--exponents, --adapt-exponents: expected numbers >= 0, got '$a'"
done
if [ "$shift_factors" != none ]; then
  for f in $shift_factors; do
    awk -v f="$f" 'BEGIN { exit !(f + 0 == f && f > 1) }' || die "--shift-factors: expected numbers > 1 or none, got '$f'"
  done
fi
[ -x "$dvs" ] || die "$dvs: not found; build first (cmake --build build --target dvs_cli) or give --dvs"
if [ -z "$data" ]; then
  if [ -n "${DVS_DATA_DIR:-}" ]; then data="$DVS_DATA_DIR/oakland3d"; else data="$root/../shared/data/oakland3d"; fi
fi
mkdir -p "$out/run"
out=$(cd "$out" && pwd)
# The training options of the held-out run and of the refit alike; each adds its files and epochs.
training=(--data "$data" --dvs "$dvs" --model "$model" --seed "$seed" --points-per-class "$points")
[ -n "$threads" ] && training+=(--threads "$threads")
[ -n "$sparsify" ] && training+=(--sparsify "$sparsify")
[ -n "$mix" ] && training+=(--mix "$mix")
[ -n "$lr_decay" ] && training+=(--lr-decay "$lr_decay")
common=("${training[@]}" --epochs "$epochs" --train "$train" --val "$val" --val-cell "$val_cell")
val_file="$data/oakland_part2_$val.xyz_label_conf"
train_files=()
for s in ${train//,/ }; do train_files+=("$data/oakland_part2_$s.xyz_label_conf"); done
miou_of() { sed -n 's/.*  mIoU \([0-9.]*\).*/\1/p' "$1" | tail -n 1; }
better() { awk -v m="$1" -v b="$2" 'BEGIN { exit !(m > b) }'; }
# Every candidate's folder, and the scoring one, share the one training run.
run_folder() {
  mkdir -p "$out/$1"
  [ -L "$out/$1/run" ] || ln -s ../run "$out/$1/run"
  echo "$out/$1"
}
IFS=';' read -r -a settings <<< "$candidates"
[ ${#settings[@]} -gt 0 ] || die "--candidates: no setting"
choice=("fold $fold${moved:+ with $moved moved to training (a diagnostic: not held out)}: train $train, validate $val, score $score; $model seed $seed, $epochs epochs x $points points/class${sparsify:+, --sparsify $sparsify}${mix:+, --mix $mix}${lr_decay:+, --lr-decay $lr_decay}")

# validate CK: for checkpoint CK (best or last), steps 1 and 2 on the validation file; sets
# ck_prior_args, ck_prior_text, ck_k (the chosen candidate) and ck_miou (its mIoU there). The
# best checkpoint's folders are val_K and prior_shift.*, the last one's val_K_last and
# prior_shift_last.*.
validate() {
  local ck=$1 sfx=""
  [ "$ck" = best ] || sfx="_$ck"
  # 1. Train (with the first candidate; once, for the first checkpoint), and choose the prior
  #    correction on the validation file from that candidate's probabilities (dvs reweight
  #    recomputes the classes from them; the correction dvs train recorded is not used).
  read -r -a first <<< "${settings[0]}"
  local folder
  folder=$(run_folder "val_1$sfx")
  "$root/scripts/oakland.sh" "${common[@]}" --checkpoint "$ck" --score "$val" --out "$folder" "${first[@]}"
  local val_pred="$folder/classified/oakland_part2_$val.ply"
  # try_correction TEXT OPTION A REWEIGHT_ARGS...: the validation mIoU of the first candidate's
  # probabilities relabelled by dvs reweight; the best so far becomes ck_prior_args (OPTION A for
  # scripts/oakland.sh) and ck_prior_text. Strict: a tie keeps the earlier correction.
  local best_miou=-1 m
  try_correction() {
    local text=$1 option=$2 a=$3; shift 3
    "$dvs" reweight "$val_pred" -o "$folder/val.prior.ply" --class-map oakland3d-5 "$@" --prior-exponent "$a" > /dev/null
    "$dvs" eval --class-map oakland3d-5 --pred "$folder/val.prior.ply" --truth "$val_file" > "$folder/val.prior.txt"
    m=$(miou_of "$folder/val.prior.txt")
    echo "   $ck checkpoint, $text: $val mIoU $m"
    choice+=("$ck checkpoint, $text (candidate 1: ${settings[0]}): $val mIoU $m")
    if better "$m" "$best_miou"; then best_miou=$m ck_prior_args=("$option" "$a") ck_prior_text=$text; fi
  }
  for a in $exponents; do try_correction "training-file frequencies ^ $a" --prior-exponent "$a" --priors-from "${train_files[@]}"; done
  for a in $adapt_exponents; do try_correction "adapted priors ^ $a" --adapt-priors "$a" --adapt-priors; done
  rm -f "$folder/val.prior.ply" "$folder/val.prior.txt"
  if [ "$shift_factors" != none ]; then
    # The same corrections on the validation file's labelled points and on its shifted class mixes.
    least_regret "$val_pred" "$out/prior_shift$sfx"
    sed -n '/^mIoU of each/,$p' "$out/prior_shift$sfx.txt" | sed 's/^/   /'
    local a=$regret_exponent
    if [ "$regret_kind" = adapted ]; then ck_prior_args=(--adapt-priors "$a") ck_prior_text="adapted priors ^ $a"
    else ck_prior_args=(--prior-exponent "$a") ck_prior_text="training-file frequencies ^ $a"; fi
    choice+=("$ck checkpoint, prior correction by the least regret over shifted scenes (dvs prior-shift, factors $shift_factors; prior_shift$sfx.txt): $ck_prior_text, regret $regret")
  fi
  choice+=("$ck checkpoint, chosen prior correction: $ck_prior_text")
  echo "== $ck checkpoint, prior correction: $ck_prior_text"

  # 2. Each candidate with that correction on the validation file.
  ck_k="" ck_miou=-1
  local k setting
  for k in "${!settings[@]}"; do
    read -r -a setting <<< "${settings[$k]}"
    folder=$(run_folder "val_$((k + 1))$sfx")
    # Always explicit: without it dvs classify applies the correction that training chose and
    # recorded in the checkpoint.
    "$root/scripts/oakland.sh" "${common[@]}" --checkpoint "$ck" --score "$val" --out "$folder" "${setting[@]}" \
      "${ck_prior_args[@]}" > "$folder/log.txt"
    m=$(miou_of "$folder/eval.txt")
    echo "   $ck checkpoint, candidate $((k + 1)) (${settings[$k]}): $val mIoU $m"
    choice+=("$ck checkpoint, candidate $((k + 1)) (${settings[$k]}), $ck_prior_text: $val mIoU $m")
    if better "$m" "$ck_miou"; then ck_k=$k ck_miou=$m; fi
  done
}

echo "== oakland_heldout.sh: fold $fold, training on $train, validating on $val"
# The checkpoint whose best candidate scores highest on the validation file (strict: a tie keeps
# the earlier one in --checkpoints), with that candidate and its correction.
best_ck="" best_miou=-1
for ck in $checkpoints; do
  validate "$ck"
  if better "$ck_miou" "$best_miou"; then
    best_ck=$ck best_miou=$ck_miou best_k=$ck_k prior_args=("${ck_prior_args[@]}") prior_text=$ck_prior_text
  fi
done
choice+=("chosen: the $best_ck checkpoint, candidate $((best_k + 1)) (${settings[$best_k]}), $prior_text ($val mIoU $best_miou)")
if [ "$refit" = 1 ]; then
  refit_epochs=$epochs
  if [ "$best_ck" = best ]; then
    refit_epochs=$(sed -n 's/^ *"best_epoch": *\([0-9]*\).*/\1/p' "$out/run/state.json")
    [ -n "$refit_epochs" ] && [ "$refit_epochs" -gt 0 ] || die "$out/run/state.json: no best_epoch"
  fi
  choice+=("refit: trained again on $train,$val for $refit_epochs epochs, no validation, then the same candidate and correction (refit/)")
fi
printf '%s\n' "${choice[@]}" > "$out/choice.txt"
echo "== chosen: the $best_ck checkpoint, ${settings[$best_k]}, $prior_text ($val mIoU $best_miou)"

# 3. Score the other half once, with everything frozen.
read -r -a setting <<< "${settings[$best_k]}"
"$root/scripts/oakland.sh" "${common[@]}" --checkpoint "$best_ck" --score "$score" --out "$(run_folder score)" "${setting[@]}" \
  "${prior_args[@]}"
if [ "$refit" = 1 ]; then
  # The prior correction's training-file frequencies are then the five files'.
  echo "== refit on $train,$val, $refit_epochs epochs"
  "$root/scripts/oakland.sh" "${training[@]}" --epochs "$refit_epochs" --train "$train,$val" --val none --checkpoint last --score "$score" --out "$out/refit" "${setting[@]}" \
    "${prior_args[@]}"
  echo "== done: $out/choice.txt, $out/score/eval.txt, $out/refit/eval.txt"
else
  echo "== done: $out/choice.txt, $out/score/eval.txt"
fi
