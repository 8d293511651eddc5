#include "isospline/core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

namespace isospline {

bool stderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

std::string formatDuration(double seconds) {
  char buf[64];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 1) {
    std::snprintf(buf, sizeof buf, "%.2f s", seconds);
  } else if (seconds < 60) {
    std::snprintf(buf, sizeof buf, "%.1f s", seconds);
  } else if (seconds < 3600) {
    long s = std::lround(seconds);
    std::snprintf(buf, sizeof buf, "%ld min %02ld s", s / 60, s % 60);
  } else {
    long m = std::lround(seconds / 60);
    std::snprintf(buf, sizeof buf, "%ld h %02ld min", m / 60, m % 60);
  }
  return buf;
}

std::string progressLine(int done, int total, double elapsedSeconds, int barWidth) {
  total = std::max(total, 1);
  done = std::clamp(done, 0, total);
  double fraction = static_cast<double>(done) / total;
  int filled = static_cast<int>(fraction * barWidth);
  // Built by append: GCC 12 warns falsely (-Wrestrict) on chained operator+ of temporaries.
  std::string line;
  line.reserve(barWidth + 64);
  line.push_back('[');
  line.append(filled, '#');
  line.append(barWidth - filled, '.');
  line.append("] ");
  char buf[128];
  std::snprintf(buf, sizeof buf, "%d/%d tiles %3d%%  %s", done, total, static_cast<int>(fraction * 100),
                formatDuration(elapsedSeconds).c_str());
  line += buf;
  // Linear extrapolation: tiles cost about the same on average once a few are done.
  if (done > 0 && done < total) line += ", " + formatDuration(elapsedSeconds * (total - done) / done) + " left";
  return line;
}

ProgressBar::ProgressBar(bool enabled, std::ostream& out, double intervalSeconds)
    : enabled_(enabled), out_(out), interval_(intervalSeconds), start_(Clock::now()), lastDraw_(start_) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(int done, int total) {
  if (!enabled_) return;
  // try_lock: a worker never waits for another worker's redraw; a skipped update is harmless.
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  auto now = Clock::now();
  bool last = done >= total;
  if (drawn_ && !last && std::chrono::duration<double>(now - lastDraw_).count() < interval_) return;
  draw(progressLine(done, total, std::chrono::duration<double>(now - start_).count()));
  lastDraw_ = now;
}

void ProgressBar::stage(const std::string& name) {
  if (!enabled_) return;
  std::lock_guard lock(mutex_);
  if (finished_) return;
  start_ = lastDraw_ = Clock::now();
  draw(name + " ...");
  drawn_ = false;  // the first tile update of the next stage draws at once
}

void ProgressBar::draw(std::string line) {
  // Pad with blanks so a shorter line fully covers the previous one.
  const std::size_t length = line.size();
  if (length < lastLength_) line += std::string(lastLength_ - length, ' ');
  out_ << '\r' << line << std::flush;
  lastLength_ = std::max(length, lastLength_);
  drawn_ = true;
  ++draws_;
}

void ProgressBar::finish() {
  if (!enabled_) return;
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (lastLength_ > 0) out_ << '\r' << std::string(lastLength_, ' ') << '\r' << std::flush;
}

std::string summaryLine(const RenderSummary& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%dx%d in %s (build %s), %.2f Mrays/s, %llu active cells -> ", s.width, s.height,
                formatDuration(s.seconds).c_str(), formatDuration(s.buildSeconds).c_str(), s.raysPerSecond / 1e6,
                static_cast<unsigned long long>(s.activeCells));
  return buf + s.output;
}

}  // namespace isospline
