// The render command's progress bar on stderr (tiles done, percentage, elapsed and remaining
// time) and its one-line summary. The bar is drawn only when enabled (the command enables it when
// stderr is a terminal and --quiet is not given); update() may be called from any worker thread
// and redraws at most every `interval` seconds, so it costs nothing measurable per tile.
#pragma once

#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <mutex>
#include <string>

namespace isospline {

// True when stderr is a terminal (isatty), where a carriage-return bar makes sense.
bool stderrIsTerminal();

// "0.4 s", "12.3 s", "2 min 05 s", "1 h 02 min".
std::string formatDuration(double seconds);

// One bar line without the leading '\r': `[#########.......] 12/40 tiles  30%  1.2 s, 2.8 s left`.
// Remaining time is extrapolated linearly from the tiles done (unknown while none is).
std::string progressLine(int done, int total, double elapsedSeconds, int barWidth = 30);

class ProgressBar {
 public:
  ProgressBar(bool enabled, std::ostream& out, double intervalSeconds = 0.1);
  ~ProgressBar();  // finish()
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // Shows that a stage without tiles has begun (`loading the volume ...`), replacing the line; the
  // next update() starts its elapsed time from here. Thread-safe.
  void stage(const std::string& name);
  // Thread-safe; draws when the interval has passed since the last draw, and always at the end.
  void update(int done, int total);
  // Clears the bar line (the summary replaces it). Idempotent.
  void finish();
  bool enabled() const { return enabled_; }
  int draws() const { return draws_; }  // for tests: how often the throttle let a redraw through

 private:
  using Clock = std::chrono::steady_clock;
  bool enabled_;
  std::ostream& out_;
  double interval_;
  std::mutex mutex_;
  Clock::time_point start_, lastDraw_;
  void draw(std::string line);  // with the mutex held
  bool drawn_ = false, finished_ = false;
  int draws_ = 0;
  std::size_t lastLength_ = 0;
};

// What the summary line reports after a render.
struct RenderSummary {
  int width = 0, height = 0;
  double seconds = 0;        // wall time of the render
  double buildSeconds = 0;   // field + BVH build
  double raysPerSecond = 0;
  uint64_t activeCells = 0;
  std::string output;
};

// `512x512 in 0.84 s (build 0.12 s), 3.10 Mrays/s, 123456 active cells -> out.png`
std::string summaryLine(const RenderSummary& summary);

}  // namespace isospline
