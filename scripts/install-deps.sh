#!/usr/bin/env bash
# Installs the Debian packages dvs needs that are missing (Debian 12). Safe to run again.
# Usage: scripts/install-deps.sh [--with-torch] [--with-fuzz] [--with-viewers] [--with-mpi]
# --with-viewers: CloudCompare (run under xvfb-run) and Open3D, whose readers tests/io/test_viewers.cpp
# runs on our PLY files (those tests report themselves skipped without them).
# --with-mpi: Open MPI, for the data-parallel training tests (tests/mpi; built where MPI is found).
set -euo pipefail
packages=(build-essential cmake ninja-build pkg-config libeigen3-dev libxsimd-dev doctest-dev
          libbenchmark-dev nlohmann-json3-dev libcli11-dev libnanoflann-dev libpng-dev python3)
for arg in "$@"; do
  case "$arg" in
    --with-torch) packages+=(python3-torch python3-numpy) ;;
    --with-fuzz) packages+=(clang libclang-rt-14-dev) ;;
    --with-viewers) packages+=(cloudcompare xvfb xauth python3-open3d) ;;
    --with-mpi) packages+=(libopenmpi-dev openmpi-bin) ;;
    *) echo "install-deps.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "install-deps.sh: installing ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
"${sudo_cmd[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
