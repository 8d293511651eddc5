#!/usr/bin/env bash
# Installs every Debian package isospline needs. The single list of system dependencies:
# nothing else in the project installs packages. Idempotent and non-interactive; when every
# package is already present it neither updates the index nor installs, so a rerun takes seconds.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config clang-14 libclang-rt-14-dev clang-format
  # libraries the design names
  libembree-dev libtbb-dev libopenimageio-dev openimageio-tools libcgal-dev
  libinsighttoolkit5-dev libcli11-dev nlohmann-json3-dev libfmt-dev zlib1g-dev
  # PNG output without OpenImageIO (include/isospline/render/png_encoder.h)
  libpng-dev
  # tests and benchmarks
  catch2 libbenchmark-dev python3-scipy python3-numpy python3-matplotlib
  # the program on CPUs without AVX-512 or AVX (tests/trace/cpu_targets_test.py): QEMU's user mode
  qemu-user
  # OpenImageIO text rendering for labelled figures
  fonts-dejavu-core python3-openimageio
  # the Python module (python/) and its tests; nibabel for the example script
  pybind11-dev python3-dev python3-pytest python3-nibabel
  # the VTK peer of the benchmarks (scripts/vtk_peer.py): Flying Edges, then an OpenGL render on
  # Xvfb through Mesa llvmpipe
  python3-vtk9 xvfb xauth mesa-utils libgl1-mesa-dri
  # the browser viewer (isospline view): its HTTP server, and its server and browser tests
  libcpp-httplib-dev chromium chromium-driver python3-selenium
  # the MPI front end (isospline-mpi, docs/mpi.md) and its tests: Open MPI's library and mpirun
  libopenmpi-dev openmpi-bin
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${#missing[@]} missing packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
