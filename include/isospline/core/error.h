// One error type for everything a user can get wrong (files, options, scenes). The command line
// prints it as `isospline: error: <what>: <why>` and exits 1.
#pragma once

#include <stdexcept>
#include <string>

namespace isospline {

class Error : public std::runtime_error {
 public:
  // `what` names the thing at fault (a file, an option, a JSON pointer), `why` the problem.
  Error(const std::string& what, const std::string& why)
      : std::runtime_error(what.empty() ? why : what + ": " + why), what_(what), why_(why) {}

  const std::string& subject() const { return what_; }
  const std::string& reason() const { return why_; }

 private:
  std::string what_;
  std::string why_;
};

// Warnings go to stderr as `isospline: warning: ...`; tests may capture them.
void warn(const std::string& message);

}  // namespace isospline
