// `isospline view`: the browser viewer as a subcommand of the `isospline` executable. The one
// header of this front end that src/cmd/main.cpp includes (tests/layout_test.py allows exactly
// that edge), so the viewer's server code stays out of the command-line front end.
#pragma once

#include <CLI/CLI.hpp>

namespace isospline::view {

void addViewCommand(CLI::App& app);

}  // namespace isospline::view
