// Each subcommand registers itself on the CLI11 app; its callback throws isospline::Error on
// failure, which main() prints as `isospline: error: ...` with exit 1.
#pragma once

#include <CLI/CLI.hpp>

namespace isospline::cmd {

void addInfoCommand(CLI::App& app);
void addGenerateCommand(CLI::App& app);
void addConvertCommand(CLI::App& app);
void addProbeCommand(CLI::App& app);
void addRenderCommand(CLI::App& app);
void addMeshCommand(CLI::App& app);
void addCompareCommand(CLI::App& app);

}  // namespace isospline::cmd
