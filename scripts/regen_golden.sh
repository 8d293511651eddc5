#!/usr/bin/env bash
# Re-renders the golden-image references (tests/golden/*.exr) from tests/golden/scenes/*.json.
# Run it only after a reviewed change of the renderer's output, look at the new images, and
# commit them together with that change. tests/golden_test.cpp compares against them.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
build_dir=${ISOSPLINE_BUILD_DIR:-build}
for scene in tests/golden/scenes/*.json; do
  name=$(basename "$scene" .json)
  "$build_dir/isospline" render "$scene" -o "tests/golden/$name.exr" --quiet
  echo "regen_golden: wrote tests/golden/$name.exr"
done
