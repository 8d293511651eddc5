#include "isospline/core/error.h"

#include <iostream>

namespace isospline {

void warn(const std::string& message) { std::cerr << "isospline: warning: " << message << '\n'; }

}  // namespace isospline
