#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addConvertCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("convert", "convert any readable volume to NRRD");
  sub->allow_extras();
  sub->callback([] { throw Error("convert", "not implemented yet"); });
}

}  // namespace isospline::cmd
