#!/usr/bin/env bash
# Does a scan's classification depend on where it lies? Classifies one scan as given, moved into
# UTM-like coordinates by whole metres, and repeated in one file (three copies 137 m apart, a fourth
# 250 km away), then counts the points whose label differs from the scan's own.
# Usage: scripts/shift_invariance.sh --model CKPT --input FILE [options] [-- dvs classify options]
#   --model CKPT   checkpoint to classify with (e.g. RUN/best.safetensors)
#   --input FILE   an Oakland 3-D .xyz_label_conf file (x y z label confidence; other text works if
#                  its first three columns are x y z and it keeps the same extension)
#   --far KM       how far the fourth copy lies, in km (default 250; 0: no fourth copy)
#   --decimals N   decimals written for moved coordinates (default 3: keeps millimetre data exact)
#   --dvs PATH     the dvs program (default build/cli/dvs)
#   --out DIR      work folder (default shift_invariance_out)
# Everything after -- goes to each dvs classify (e.g. --threads 2 --views 4).
# Prints one line per variant: points, points whose label differs, agreement in percent.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
model="" input="" far=250 decimals=3 dvs="$root/build/cli/dvs" out=shift_invariance_out
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "shift_invariance.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --model) model=${2:?--model needs a checkpoint}; shift 2 ;;
    --input) input=${2:?--input needs a file}; shift 2 ;;
    --far) far=${2:?--far needs kilometres}; shift 2 ;;
    --decimals) decimals=${2:?--decimals needs a number}; shift 2 ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --) shift; break ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -n "$model" ] || die "--model is required (see --help)"
[ -n "$input" ] || die "--input is required (see --help)"
[ -f "$input" ] || die "$input: no such file"
[ -x "$dvs" ] || die "$dvs: not found; build first or give --dvs"
mkdir -p "$out"
name=$(basename "$input")
ext=".${name#*.}"

# Data lines only, coordinates moved by (dx, dy, dz) metres and printed with $decimals decimals.
move() {
  awk -v dx="$1" -v dy="$2" -v dz="$3" -v d="$decimals" '
    /^[[:space:]]*#/ || NF < 3 { next }
    { $1 = sprintf("%.*f", d, $1 + dx); $2 = sprintf("%.*f", d, $2 + dy); $3 = sprintf("%.*f", d, $3 + dz); print }' "$input"
}
move 0 0 0 > "$out/local$ext"
move 512000 4100000 150 > "$out/utm$ext"
{ move 0 0 0; move 137 0 2; move 274 0 4; [ "$far" = 0 ] || move "$((far * 1000))" -31000 0; } > "$out/copies$ext"

for variant in local utm copies; do
  echo "classifying $variant" >&2
  "$dvs" classify "$out/$variant$ext" --model "$model" -o "$out/$variant.csv" "$@"
done

python3 - "$out" "$far" <<'EOF'
import csv, sys
out, far = sys.argv[1], int(sys.argv[2])
def classes(path):
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = next(rows)
        k = header.index("class")
        return [row[k] for row in rows]
want = classes(f"{out}/local.csv")
n = len(want)
def report(label, got):
    differ = sum(a != b for a, b in zip(got, want))
    print(f"{label}: {n} points, {differ} differ, agreement {100.0 * (n - differ) / n:.4f} %")
report("moved into UTM (+512000, +4100000, +150 m)", classes(f"{out}/utm.csv"))
copies = classes(f"{out}/copies.csv")
where = ["copy 1 (as given)", "copy 2 (+137 m)", "copy 3 (+274 m)"] + ([f"copy 4 (+{far} km)"] if far else [])
assert len(copies) == len(where) * n, f"copies.csv does not hold {len(where)} copies"
for c, where in enumerate(where):
    report(f"repeated, {where}", copies[c * n:(c + 1) * n])
EOF
