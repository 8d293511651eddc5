#!/usr/bin/env bash
# Runs every benchmark: Google Benchmark micro-benchmarks, renders of generated and real volumes for
# each accel / geometry / thread count, the headline ratios, and the scaling sweeps. Writes
# results/bench/*.csv, results/bench/summary.md and plots (PNG).
# usage: scripts/bench.sh [--quick]    (--quick: under 2 minutes; full: under 20)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
exec /usr/bin/python3 scripts/bench.py "$@"
