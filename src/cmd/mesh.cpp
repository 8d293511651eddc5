#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addMeshCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("mesh", "extract a marching-cubes mesh");
  sub->allow_extras();
  sub->callback([] { throw Error("mesh", "not implemented yet"); });
}

}  // namespace isospline::cmd
