# Sourced by scripts/oakland_heldout.sh and scripts/oakland_ensemble.sh: the prior correction of
# least regret, chosen alike by both.
# least_regret PRED TABLE: dvs prior-shift of PRED (the validation file $val_file classified with
# --probabilities) with the training files' frequencies ($train_files) and the caller's
# $exponents, $adapt_exponents and $shift_factors; writes TABLE.txt and TABLE.csv and sets
# regret_kind ("adapted", or the training-file kind), regret_exponent and regret.
least_regret() {
  local pred=$1 table=$2
  local args=(--exponents "$(echo $exponents | tr ' ' ,)" --shift-factors "$(echo $shift_factors | tr ' ' ,)")
  if [ -n "$adapt_exponents" ]; then args+=(--adapt-exponents "$(echo $adapt_exponents | tr ' ' ,)"); else args+=(--no-adapt); fi
  "$dvs" prior-shift "$pred" --truth "$val_file" --class-map oakland3d-5 --priors-from "${train_files[@]}" \
    "${args[@]}" --csv "$table.csv" > "$table.txt"
  read -r regret_kind regret_exponent regret < <(awk -F, 'NR > 1 && $NF == 1 { print $2, $3, $(NF - 1) }' "$table.csv")
}
