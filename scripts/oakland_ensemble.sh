#!/usr/bin/env bash
# An ensemble of finished held-out runs (scripts/oakland_heldout.sh) of one fold: each point gets
# the mean of the members' class probabilities (dvs average), each member classified as its own
# validation chose (checkpoint, candidate); the ensemble's prior correction is then chosen on the
# validation file as oakland_heldout.sh chooses one (dvs prior-shift, least regret), and the other
# half's five files are averaged, corrected and scored once. Nothing here trains or classifies: it
# reads the members' outputs (validation file and scoring files, with their prob_ fields).
# Usage: scripts/oakland_ensemble.sh --members DIR,DIR[,..] [options]   (docs/cli.md)
#   --members LIST        the held-out runs' output folders (their --out), of the same fold
#   --exponents LIST      as for oakland_heldout.sh (default "0 0.25 0.5 0.75 1")
#   --adapt-exponents LIST as for oakland_heldout.sh (default "0.5 1")
#   --shift-factors LIST  as for oakland_heldout.sh (default 8; none: by the validation file's mIoU)
#   --data, --dvs         as for oakland_heldout.sh
#   --out DIR             output folder (default oakland_ensemble_out)
#
# Writes OUT/choice.txt (each member's choice; its correction chosen again and its validation mIoU
# by this script's route, dvs reweight after the classification, and the ensemble's; which of
# them the validation file prefers, a tie keeping the ensemble), OUT/prior_shift.{txt,csv} (the
# ensemble's; prior_shift_memberK.* each member's), OUT/val/ (the averaged validation file) and OUT/score/
# (the averaged, corrected scoring files and eval.{txt,json,csv}: per-file lines and the five
# files together).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
source "$root/scripts/least_regret.sh"
members=""
exponents="0 0.25 0.5 0.75 1"
adapt_exponents="0.5 1"
shift_factors=8
data=""
dvs="$root/build/cli/dvs"
out=oakland_ensemble_out
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "oakland_ensemble.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --members) members=${2:?--members needs folders separated by ,}; shift 2 ;;
    --exponents) exponents=${2:?--exponents needs numbers}; shift 2 ;;
    --adapt-exponents) adapt_exponents=$2; shift 2 ;;
    --shift-factors) shift_factors=${2:?--shift-factors needs factors > 1 or none}; shift 2 ;;
    --data) data=${2:?--data needs a folder}; shift 2 ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
IFS=',' read -r -a folders <<< "$members"
[ ${#folders[@]} -ge 2 ] || die "--members: give at least two held-out runs' folders, separated by ,"
[ -x "$dvs" ] || die "$dvs: not found; build first (cmake --build build --target dvs_cli) or give --dvs"
if [ -z "$data" ]; then
  if [ -n "${DVS_DATA_DIR:-}" ]; then data="$DVS_DATA_DIR/oakland3d"; else data="$root/../shared/data/oakland3d"; fi
fi

# Each member's fold (the first line of its choice.txt) and its chosen checkpoint and candidate.
fold_line="" val_preds=() member_lines=()
for m in "${folders[@]}"; do
  [ -f "$m/choice.txt" ] || die "$m/choice.txt: not found (a finished scripts/oakland_heldout.sh --out folder?)"
  first=$(head -n 1 "$m/choice.txt")
  line1=${first%%;*}
  if [ -z "$fold_line" ]; then fold_line=$line1
  elif [ "$line1" != "$fold_line" ]; then die "$m: '$line1', where ${folders[0]} has '$fold_line': members must share a fold"; fi
  chosen=$(grep '^chosen: ' "$m/choice.txt" | tail -n 1) || die "$m/choice.txt: no 'chosen:' line (a finished run?)"
  ck=$(sed -n 's/^chosen: the \([a-z]*\) checkpoint, candidate \([0-9]*\) .*/\1/p' <<< "$chosen")
  k=$(sed -n 's/^chosen: the \([a-z]*\) checkpoint, candidate \([0-9]*\) .*/\2/p' <<< "$chosen")
  [ -n "$ck" ] && [ -n "$k" ] || die "$m/choice.txt: cannot read '$chosen'"
  sfx=""; [ "$ck" = best ] || sfx="_$ck"
  val_preds+=("$m/val_$k$sfx")
  member_lines+=("member $m: ${first#*; }; ${chosen#chosen: }")
done
# "fold F: train A,B,.., validate V, score C,D,.." ("fold F with X moved to training (...): ..." after
# oakland_heldout.sh --move-to-training)
fold_files='^fold [0-9].*: train \([a-z,]*\), validate \([a-z]*\), score \([a-z,]*\)$'
train=$(sed -n "s/$fold_files/\\1/p" <<< "$fold_line")
val=$(sed -n "s/$fold_files/\\2/p" <<< "$fold_line")
score=$(sed -n "s/$fold_files/\\3/p" <<< "$fold_line")
[ -n "$train" ] && [ -n "$val" ] && [ -n "$score" ] || die "${folders[0]}/choice.txt: cannot read the fold from '$fold_line'"
for i in "${!val_preds[@]}"; do
  val_preds[$i]="${val_preds[$i]}/classified/oakland_part2_$val.ply"
  [ -f "${val_preds[$i]}" ] || die "${val_preds[$i]}: not found"
done
train_files=()
for s in ${train//,/ }; do train_files+=("$data/oakland_part2_$s.xyz_label_conf"); done
val_file="$data/oakland_part2_$val.xyz_label_conf"
mkdir -p "$out/val" "$out/score/classified"
out=$(cd "$out" && pwd)
miou_of() { sed -n 's/.*  mIoU \([0-9.]*\).*/\1/p' "$1" | tail -n 1; }
better() { awk -v m="$1" -v b="$2" 'BEGIN { exit !(m > b) }'; }
choice=("$fold_line; an ensemble of ${#folders[@]} held-out runs" "${member_lines[@]}")

# correct IN OUT: IN relabelled with the correction prior_args. The notes on the labels that the
# class map ignores, repeated for every file read, are said once by the final dvs eval.
correct() { "$dvs" reweight "$1" -o "$2" --class-map oakland3d-5 "${prior_args[@]}" > /dev/null 2> >(unnoted); }
unnoted() { grep -v ' points with ignored labels (' >&2 || true; }

echo "== oakland_ensemble.sh: ${#folders[@]} members, validating on $val"
avg_val="$out/val/oakland_part2_$val.avg.ply"
"$dvs" average "${val_preds[@]}" -o "$avg_val" --class-map oakland3d-5 | sed 's/^/   /'
# set_correction KIND A: prior_args (for dvs reweight) and prior_text of the correction of KIND
# ("adapted": the file's own priors by EM; otherwise the training files' frequencies) ^ A.
set_correction() {
  if [ "$1" = adapted ]; then prior_args=(--adapt-priors --prior-exponent "$2") prior_text="adapted priors ^ $2"
  else prior_args=(--priors-from "${train_files[@]}" --prior-exponent "$2") prior_text="training-file frequencies ^ $2"; fi
}
# choose_correction NAME PLY TAG: the prior correction of the classified validation file PLY, chosen as
# oakland_heldout.sh chooses one (the validation mIoU of each, then by default dvs prior-shift's
# least regret); sets prior_args, prior_text and chosen_miou (PLY's mIoU with it, by dvs reweight).
# TAG names its prior_shift table (OUT/prior_shiftTAG.{txt,csv}).
choose_correction() {
  local name=$1 pred=$2 tag=$3 best_miou=-1 m spec best_args=() best_text=""
  local try="$out/val/try$tag"
  local -A miou_of_text=()
  for spec in $(printf 'f:%s ' $exponents) $(printf 'adapted:%s ' $adapt_exponents); do
    set_correction "${spec%%:*}" "${spec#*:}"
    correct "$pred" "$try.ply"
    "$dvs" eval --class-map oakland3d-5 --pred "$try.ply" --truth "$val_file" > "$try.txt" 2> >(unnoted)
    m=$(miou_of "$try.txt")
    miou_of_text[$prior_text]=$m
    choice+=("$name, $prior_text: $val mIoU $m")
    if better "$m" "$best_miou"; then best_miou=$m best_args=("${prior_args[@]}") best_text=$prior_text; fi
  done
  rm -f "$try.ply" "$try.txt"
  prior_args=("${best_args[@]}") prior_text=$best_text chosen_miou=$best_miou
  if [ "$shift_factors" != none ]; then
    least_regret "$pred" "$out/prior_shift$tag" 2> >(unnoted)
    set_correction "$regret_kind" "$regret_exponent"
    # One of the corrections tried above: its mIoU is known.
    chosen_miou=${miou_of_text[$prior_text]:?"dvs prior-shift chose $prior_text, which was not tried"}
    choice+=("$name, prior correction by the least regret over shifted scenes (dvs prior-shift, factors $shift_factors; prior_shift$tag.txt): $prior_text, regret $regret")
  fi
  choice+=("$name, chosen prior correction: $prior_text ($val mIoU $chosen_miou)")
}

# Each member alone by the same route (its classification of the validation file, corrected by
# dvs reweight), so that the ensemble is compared with its members like with like: on fold 2 a
# member's own figure, corrected inside dvs classify (whose refinement then follows the corrected
# classes), was 0.55 above the same member by this route.
preferred="" preferred_miou=-1
for i in "${!folders[@]}"; do
  own=$(grep '^chosen: ' "${folders[$i]}/choice.txt" | tail -n 1 | sed -n 's/.*(\([a-z]*\) mIoU \([0-9.]*\))$/\2/p')
  choose_correction "member $((i + 1))" "${val_preds[$i]}" "_member$((i + 1))"
  echo "   member $((i + 1)) (${folders[$i]}): $prior_text, $val mIoU $chosen_miou (${own:-?} as it chose, corrected in dvs classify)"
  if better "$chosen_miou" "$preferred_miou"; then preferred="member $((i + 1)) (${folders[$i]})" preferred_miou=$chosen_miou; fi
done
choose_correction ensemble "$avg_val" ""
ensemble_args=("${prior_args[@]}")
correct "$avg_val" "$out/val/oakland_part2_$val.ply"
echo "== ensemble on $val: $prior_text, mIoU $chosen_miou"
if better "$chosen_miou" "$preferred_miou" || [ "$chosen_miou" = "$preferred_miou" ]; then preferred="the ensemble" preferred_miou=$chosen_miou; fi
choice+=("$val prefers $preferred ($val mIoU $preferred_miou; a tie keeps the ensemble)")
printf '%s\n' "${choice[@]}" > "$out/choice.txt"
echo "== $val prefers $preferred ($preferred_miou)"
prior_args=("${ensemble_args[@]}")

# The other half's five files, averaged and corrected with everything frozen, scored once.
preds=() truths=()
for s in ${score//,/ }; do
  files=()
  for m in "${folders[@]}"; do
    f="$m/score/classified/oakland_part2_$s.ply"
    [ -f "$f" ] || die "$f: not found (the member's scoring run unfinished?)"
    files+=("$f")
  done
  avg="$out/score/classified/oakland_part2_$s.avg.ply"
  "$dvs" average "${files[@]}" -o "$avg" --class-map oakland3d-5 > /dev/null
  correct "$avg" "$out/score/classified/oakland_part2_$s.ply"
  rm -f "$avg"
  preds+=("$out/score/classified/oakland_part2_$s.ply")
  truths+=("$data/oakland_part2_$s.xyz_label_conf")
done
"$dvs" eval --class-map oakland3d-5 --pred "${preds[@]}" --truth "${truths[@]}" --json "$out/score/eval.json" \
  --csv "$out/score/eval.csv" > "$out/score/eval.txt"
cat "$out/score/eval.txt"
echo "== done: $out/choice.txt, $out/score/eval.txt"
