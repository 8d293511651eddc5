// The volume options every command that reads a volume shares (info, convert, probe, render,
// mesh): `--raw nx,ny,nz --type T --endian little|big --spacing sx,sy,sz --offset BYTES
// --allow-nonfinite`. List values are one comma-separated argument (docs/conventions.md,
// "Command-line contract").
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "isospline/volume/volume_io.h"

namespace isospline::cmd {

struct VolumeCliOptions {
  std::string raw;             // "nx,ny,nz"; empty: not raw
  std::string type = "uint8";
  std::string endian = "little";
  std::string spacing;         // "sx,sy,sz"; empty: 1,1,1
  uint64_t offset = 0;
  bool allowNonfinite = false;
};

// Registers the options on `app`; `options` must outlive parsing (keep it in a shared_ptr or a
// static). --type, --endian, --spacing and --offset need --raw.
void addVolumeOptions(CLI::App* app, VolumeCliOptions& options);

// Throws Error("--raw"/"--type"/..., ...) for malformed values.
LoadOptions toLoadOptions(const VolumeCliOptions& options);

}  // namespace isospline::cmd
