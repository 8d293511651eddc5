// The Google Benchmark entry point for isospline_bench (the target links benchmark::benchmark,
// not benchmark_main); the cases live in the other files of this directory.
#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
