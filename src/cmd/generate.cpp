#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addGenerateCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("generate", "write a generated test volume (marschner-lobb, sphere, torus)");
  sub->allow_extras();
  sub->callback([] { throw Error("generate", "not implemented yet"); });
}

}  // namespace isospline::cmd
