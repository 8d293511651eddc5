#include "commands.h"
#include "isospline/error.h"

namespace isospline::cmd {

// Placeholder until its issue lands: says so and exits non-zero.
void addRenderCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("render", "ray-trace isosurfaces to an image");
  sub->allow_extras();
  sub->callback([] { throw Error("render", "not implemented yet"); });
}

}  // namespace isospline::cmd
