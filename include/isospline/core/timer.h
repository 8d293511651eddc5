// Wall time of a stage (volume load, extraction, a render) for summaries and statistics: a
// steady clock, so a system clock adjustment cannot make a duration negative.
#pragma once

#include <chrono>

namespace isospline {

class Stopwatch {
 public:
  Stopwatch() : start_(Clock::now()) {}

  // Seconds since construction or the last restart().
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  void restart() { start_ = Clock::now(); }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

}  // namespace isospline
