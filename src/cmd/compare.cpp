#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addCompareCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("compare", "measure a mesh against the implicit surface");
  sub->allow_extras();
  sub->callback([] { throw Error("compare", "not implemented yet"); });
}

}  // namespace isospline::cmd
