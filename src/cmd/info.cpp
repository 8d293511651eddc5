#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addInfoCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("info", "print a volume's geometry and statistics");
  sub->allow_extras();
  sub->callback([] { throw Error("info", "not implemented yet"); });
}

}  // namespace isospline::cmd
