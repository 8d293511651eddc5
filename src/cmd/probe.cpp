#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addProbeCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("probe", "evaluate the reconstructed field and its derivatives at points");
  sub->allow_extras();
  sub->callback([] { throw Error("probe", "not implemented yet"); });
}

}  // namespace isospline::cmd
