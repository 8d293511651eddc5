// The render command's progress bar and summary line.
#include <catch2/catch.hpp>

#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "isospline/core/progress.h"

using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

namespace isospline::test {

TEST_CASE("progress line and summary", "[progress]") {
  CHECK(formatDuration(0.84) == "0.84 s");
  CHECK(formatDuration(12.34) == "12.3 s");
  CHECK(formatDuration(125) == "2 min 05 s");
  CHECK(formatDuration(3720) == "1 h 02 min");

  std::string line = progressLine(10, 40, 2.0, 20);
  CHECK_THAT(line, StartsWith("[#####...............] 10/40 tiles  25%  2.0 s, 6.0 s left"));
  CHECK_THAT(progressLine(0, 40, 0.5, 4), StartsWith("[....] 0/40 tiles   0%"));
  CHECK_THAT(progressLine(40, 40, 3.0, 4), StartsWith("[####] 40/40 tiles 100%  3.0 s"));
  CHECK_THAT(progressLine(40, 40, 3.0, 4), !Contains("left"));

  RenderSummary s{512, 256, 0.84, 0.12, 3.1e6, 123456, "out.png"};
  CHECK(summaryLine(s) == "512x256 in 0.84 s (build 0.12 s), 3.10 Mrays/s, 123456 active cells -> out.png");
}

TEST_CASE("the progress bar throttles redraws and is safe from many threads", "[progress]") {
  std::ostringstream out;
  {
    ProgressBar bar(true, out, 60.0);
    bar.update(1, 10);   // first update draws
    bar.update(2, 10);   // within the interval: skipped
    bar.update(10, 10);  // the last always draws
    CHECK(bar.draws() == 2);
  }
  CHECK_THAT(out.str(), Contains("10/10 tiles"));

  std::ostringstream quiet;
  {
    ProgressBar off(false, quiet);
    off.update(1, 2);
  }
  CHECK(quiet.str().empty());

  std::ostringstream many;
  ProgressBar bar(true, many, 0.0);
  std::vector<std::thread> workers;
  for (int t = 0; t < 4; ++t)
    workers.emplace_back([&bar, t] {
      for (int i = 0; i < 200; ++i) bar.update(t * 200 + i, 1000);
    });
  for (auto& w : workers) w.join();
  bar.finish();
  CHECK(bar.draws() >= 1);
}

}  // namespace isospline::test
