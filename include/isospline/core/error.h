// One error type for everything a user can get wrong (files, options, scenes). The command line
// prints it as `isospline: error: <what>: <why>` and exits 1.
#pragma once

#include <functional>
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

// Sends warnings to `sink` instead of stderr (an empty sink restores stderr) and returns the
// previous one. The MPI front end collects each rank's warnings to report them once from rank 0.
// Calls to the sink are serialised.
using WarningSink = std::function<void(const std::string& message)>;
WarningSink setWarningSink(WarningSink sink);

}  // namespace isospline
