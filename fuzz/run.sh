#!/usr/bin/env bash
# Builds the libFuzzer targets of the file readers with clang and runs each for SECONDS.
# Usage: fuzz/run.sh SECONDS [reader...]
#   (readers: ply las csv npy safetensors kitti semantic3d classmap config; default all)
# Exits non-zero when a target finds a crash, a leak, a timeout or an out-of-memory; the input
# that caused it is left in $FUZZ_OUT (default build-fuzz/) as crash-* / timeout-* / oom-*.
# The targets build in parallel ($FUZZ_JOBS, default the core count), then run one after another.
set -euo pipefail
seconds=${1:?usage: fuzz/run.sh SECONDS [reader...]}
shift
readers=("$@")
[ ${#readers[@]} -gt 0 ] || readers=(ply las csv npy safetensors kitti semantic3d classmap config)
root=$(cd "$(dirname "$0")/.." && pwd)
out=${FUZZ_OUT:-$root/build-fuzz}
cxx=${CLANGXX:-clang++-14}
command -v "$cxx" > /dev/null || cxx=clang++
mkdir -p "$out"
out=$(cd "$out" && pwd)  # absolute: the fuzzers run from inside it
export root out cxx
echo "== building ${readers[*]} into $out" >&2
printf '%s\n' "${readers[@]}" | xargs -P "${FUZZ_JOBS:-$(nproc)}" -I{} sh -c '
  upper=$(echo {} | tr "[:lower:]" "[:upper:]")
  "$cxx" -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
    -DDVS_FUZZ_"$upper" -I"$root/include" "$root/fuzz/fuzz_readers.cpp" -o "$out/fuzz_{}" ||
    { echo "fuzz/run.sh: building the {} target failed" >&2; exit 255; }'
status=0
for reader in "${readers[@]}"; do
  exe="$out/fuzz_$reader"
  # New inputs go to a scratch corpus; the committed seeds stay as they are.
  work="$out/corpus_$reader"
  mkdir -p "$work"
  echo "== fuzzing $reader for ${seconds}s" >&2
  if ! (cd "$out" && "$exe" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
        -print_final_stats=1 "$work" "$root/fuzz/corpus/$reader"); then
    echo "fuzz/run.sh: $reader found a failure; see $out" >&2
    status=1
  fi
done
exit $status
