#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, and renders the built-in default
# scene (Marschner-Lobb 64^3) to out/default.png.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p out
build/isospline render -o out/default.png
echo "run: wrote $(pwd)/out/default.png"
