#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs the whole suite through ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
build_dir=${ISOSPLINE_BUILD_DIR:-build}
ctest --test-dir "$build_dir" --output-on-failure -j "${ISOSPLINE_JOBS:-2}" ${ISOSPLINE_CTEST_ARGS:-}
