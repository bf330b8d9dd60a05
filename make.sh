#!/usr/bin/env bash
# The README's entry point: installs `make` when it is missing (a fresh Debian 12 has only git),
# then runs `make` with the given targets, which install the rest (scripts/install-deps.sh).
# Usage: ./make.sh demo | test | asan | bench | build
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v make > /dev/null; then
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  echo "make.sh: installing make" >&2
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends make
fi
exec make "$@"
