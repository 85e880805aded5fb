#!/usr/bin/env bash
# Installs the Debian 12 packages Speculum needs to build and test. Idempotent: packages that are
# already present are skipped, and nothing is downloaded when everything is installed.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config
  libembree-dev libtbb-dev libopenexr-dev libpng-dev libstb-dev
  libpugixml-dev libtinyobjloader-dev libcli11-dev libfmt-dev zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # Distributed rendering (mpirun -n N speculum render; CMake option SPECULUM_MPI, tests/mpi).
  libopenmpi-dev openmpi-bin
  # OpenVDB density grids (CMake option SPECULUM_OPENVDB, medium/volume_vdb.cpp; ~61 MB). Debian
  # 12's libopenvdb-dev does not depend on the Boost headers its own headers include, nor on the
  # Boost iostreams CMake package its FindOpenVDB.cmake requires: those are listed too (~145 MB).
  libopenvdb-dev libboost-dev libboost-iostreams-dev
  # Headless browser for the `speculum compare` report test (tests/eval; large, ~100 MB).
  chromium
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
