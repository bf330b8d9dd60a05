#!/usr/bin/env bash
# Peak resident memory and wall time of dvs classify on one large file, out of core against the
# in-memory path (GNU time's "Maximum resident set size"), and whether the two outputs are the
# same file byte for byte.
# Usage: scripts/out_of_core_memory.sh --model CKPT --input FILE [options] [-- classify options]
#   --model CKPT        checkpoint (e.g. RUN/best.safetensors)
#   --input FILE        LAS or binary PLY file (e.g. one made by scripts/make_big_las.py)
#   --out DIR           outputs and logs (default out_of_core_out; outside the project for big files)
#   --memory-limit M    dvs classify --memory-limit of the out-of-core run (default: dvs's)
#   --skip-in-memory    run the out-of-core path only
#   --dvs PATH          the dvs program (default build/cli/dvs)
# Everything after -- goes to both dvs classify runs (e.g. --cell 2 --no-refine).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
model="" input="" out=out_of_core_out limit="" skip=0 dvs="$root/build/cli/dvs"
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
die() { echo "out_of_core_memory.sh: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
  case "$1" in
    --model) model=${2:?--model needs a checkpoint}; shift 2 ;;
    --input) input=${2:?--input needs a file}; shift 2 ;;
    --out) out=${2:?--out needs a folder}; shift 2 ;;
    --memory-limit) limit=${2:?--memory-limit needs a size}; shift 2 ;;
    --skip-in-memory) skip=1; shift ;;
    --dvs) dvs=${2:?--dvs needs the program}; shift 2 ;;
    --) shift; break ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -n "$model" ] && [ -f "$model" ] || die "--model CKPT is required and must exist (see --help)"
[ -n "$input" ] && [ -f "$input" ] || die "--input FILE is required and must exist (see --help)"
[ -x "$dvs" ] || die "$dvs: not found; build first or give --dvs"
[ -x /usr/bin/time ] || die "/usr/bin/time not found (Debian: apt-get install time)"
mkdir -p "$out"
ext=${input##*.}

echo "machine: $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores, $(free -g | awk '/^Mem:/ {print $2}') GB; dvs $("$dvs" --version | sed 's/^dvs //')"
echo "input: $input ($(du -h "$input" | cut -f1)); options: $*"
run() {  # run NAME dvs-arguments...: one timed classification
  local name=$1; shift
  /usr/bin/time -v "$dvs" classify --model "$model" "$input" -o "$out/$name.$ext" "$@" > "$out/$name.stdout" 2> "$out/$name.log" ||
    { tail -5 "$out/$name.log" >&2; die "the $name run failed (log: $out/$name.log)"; }
  local rss wall
  rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$out/$name.log")
  wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$out/$name.log")
  printf '%-12s peak RSS %6.2f GB, wall %s\n' "$name" "$(echo "$rss / 1048576" | bc -l)" "$wall"
  grep -E '^(time:|classified|refined:|resumed)' "$out/$name.log" | sed 's/^/    /' || true
}
ooc_args=(--out-of-core --work-dir "$out/work")
[ -z "$limit" ] || ooc_args+=(--memory-limit "$limit")
run out_of_core "${ooc_args[@]}" "$@"
if [ "$skip" = 0 ]; then
  run in_memory --memory-limit 1TB "$@"
  if cmp -s "$out/out_of_core.$ext" "$out/in_memory.$ext"; then
    echo "the two outputs are the same file, byte for byte"
  else
    echo "the two outputs differ (cmp -l $out/out_of_core.$ext $out/in_memory.$ext | wc -l bytes)"
  fi
fi
