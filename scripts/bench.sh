#!/usr/bin/env bash
# Runs every benchmark: Google Benchmark micro-benchmarks, renders of generated and real volumes for
# each accel / geometry / thread count, the headline ratios, the scaling sweeps, the large CT of
# issue 13 (results/data/large_ct.nrrd, made by scripts/make_large_ct.py) and the VTK peers
# (scripts/vtk_peer.py: Flying Edges + an llvmpipe render on Xvfb, and Flying Edges alone), and in
# full runs Marschner-Lobb 1024^3. Writes results/bench/*.csv, results/bench/summary.md and plots (PNG).
# usage: scripts/bench.sh [--quick]    (--quick: about 5 minutes on 2 cores; full: about 30)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
exec /usr/bin/python3 scripts/bench.py "$@"
