#!/usr/bin/env bash
# Configures and builds isospline in build/ (Release, Ninja). Used by run.sh and test.sh.
# ISOSPLINE_WERROR=ON in the environment turns warnings into errors (CI sets it).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${ISOSPLINE_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=${ISOSPLINE_BUILD_TYPE:-Release} \
  -DISOSPLINE_WERROR=${ISOSPLINE_WERROR:-OFF} -DISOSPLINE_SANITIZE=${ISOSPLINE_SANITIZE:-OFF} \
  ${ISOSPLINE_CMAKE_ARGS:-} >/dev/null
cmake --build "$build_dir" -j "${ISOSPLINE_JOBS:-2}"
