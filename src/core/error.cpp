#include "isospline/core/error.h"

#include <iostream>
#include <mutex>
#include <utility>

namespace isospline {

namespace {

std::mutex& sinkMutex() {
  static std::mutex m;
  return m;
}
WarningSink& sink() {
  static WarningSink s;
  return s;
}

}  // namespace

void warn(const std::string& message) {
  std::lock_guard lock(sinkMutex());
  if (sink()) {
    sink()(message);
    return;
  }
  std::cerr << "isospline: warning: " << message << '\n';
}

WarningSink setWarningSink(WarningSink next) {
  std::lock_guard lock(sinkMutex());
  return std::exchange(sink(), std::move(next));
}

}  // namespace isospline
