#!/usr/bin/env bash
# The README's demo: two different synthetic streets; train a network on one, classify the other,
# print the per-class IoU, the mIoU and the time taken; writes out/classified.ply and out/top.png.
# Usage: scripts/demo.sh BUILD_DIR        (run by `make demo`)
#
# The budget comes from the environment (defaults chosen so that a fresh `make demo`, build
# included, ends within 6 minutes on 2 cores; README.md gives the measured times and scores):
#   DVS_DEMO_MODEL=voxnet       model (ms3, ms1, voxnet); VoxNet trains ~10x as many samples per
#                               second as MS3, which this budget needs to learn the street
#   DVS_DEMO_LENGTH=30          street length in metres (the small scanner: ~4.5k points per metre)
#   DVS_DEMO_EPOCHS=8           training epochs
#   DVS_DEMO_POINTS=300         training centres per class and epoch (the paper: 1000)
#   DVS_DEMO_CELL=1             classification: one network call per cell of this size (metres),
#                               refined near class boundaries at 0.5 and 0.25 m (dvs classify's
#                               default); every point still gets a label (from its cell's centre)
#   DVS_DEMO_TRAIN_SEED=1, DVS_DEMO_TEST_SEED=2   the two streets
#   DVS_DEMO_OUT=out            output folder (replaced)
set -euo pipefail
build=${1:?usage: scripts/demo.sh BUILD_DIR}
dvs="$build/cli/dvs"
[ -x "$dvs" ] || { echo "demo.sh: $dvs not found; build first (make build)" >&2; exit 1; }
model=${DVS_DEMO_MODEL:-voxnet}
length=${DVS_DEMO_LENGTH:-30}
epochs=${DVS_DEMO_EPOCHS:-8}
points=${DVS_DEMO_POINTS:-300}
cell=${DVS_DEMO_CELL:-1}
train_seed=${DVS_DEMO_TRAIN_SEED:-1}
test_seed=${DVS_DEMO_TEST_SEED:-2}
out=${DVS_DEMO_OUT:-out}

start=$(date +%s)
rm -rf "$out/run"
mkdir -p "$out"
echo "== demo: $model, street $length m, $epochs epoch(s) x $points points/class, classification cell $cell m"
"$dvs" synth --small --length "$length" --seed "$train_seed" -o "$out/train_street.ply"
"$dvs" synth --small --length "$length" --seed "$test_seed" -o "$out/test_street.ply"
"$dvs" train --model "$model" --class-map synthetic_street --train "$out/train_street.ply" --out "$out/run" \
  --epochs "$epochs" --points-per-class "$points" --seed "$train_seed"
trained=$(date +%s)
"$dvs" classify --model "$out/run/last.safetensors" "$out/test_street.ply" -o "$out/classified.ply" \
  --colour --png "$out/top.png" --cell "$cell"
classified=$(date +%s)
"$dvs" eval --pred "$out/classified.ply" --truth "$out/test_street.ply" --class-map synthetic_street \
  --csv "$out/metrics.csv" --json "$out/metrics.json" | tee "$out/eval.txt"
end=$(date +%s)
miou=$(sed -n "s/^,mean_iou,*//p" "$out/metrics.csv")
echo "== demo done in $((end - start)) s (training $((trained - start)) s, classification $((classified - trained)) s);" \
  "mIoU $miou; wrote $out/classified.ply and $out/top.png"
