// `isospline info VOLUME [raw options] [--json]`: geometry and value statistics of a volume.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "isospline/core/error.h"
#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_region.h"
#include "isospline/volume/volume_stats.h"
#include "volume_options.h"

namespace isospline::cmd {

namespace {

std::string number(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

std::string triple(const Vec3& v) { return number(v.x) + " " + number(v.y) + " " + number(v.z); }

}  // namespace

void addInfoCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("info", "print a volume's geometry and statistics");
  struct Args {
    std::string path;
    bool json = false;
    VolumeCliOptions volume;
  };
  auto args = std::make_shared<Args>();
  sub->add_option("VOLUME", args->path, "volume file (.nrrd .nhdr .nii .nii.gz .mhd .mha), DICOM directory, or raw data")
      ->required();
  sub->add_flag("--json", args->json, "print one JSON object");
  addVolumeOptions(sub, args->volume);
  sub->callback([args] {
    const LoadOptions options = toLoadOptions(args->volume);
    // Files read by offset (raw, NRRD with raw encoding) are read slice by slice, twice, and never
    // whole: on a CT of gigabytes info costs about the time of reading it, in a few MiB. The
    // others, and --allow-nonfinite (which needs the neighbours of a bad sample), load whole.
    Volume v;
    VolumeStatistics s;
    if (const std::optional<VolumeSlices> opened = openVolumeSlices(args->path, options)) {
      v = *opened->header;
      s = computeStatistics(*opened->reader);  // refuses NaN and Inf
    } else {
      v = loadVolume(args->path, options);
      s = computeStatistics(v);
    }
    const auto [lo, hi] = v.worldBounds();
    const uint64_t memory = uint64_t(v.voxelCount()) * sizeof(float);
    const bool hu = s.hounsfield;
    if (args->json) {
      nlohmann::json j;
      j["file"] = args->path;
      j["format"] = v.format;
      j["dims"] = {v.dims[0], v.dims[1], v.dims[2]};
      j["type"] = std::string(voxelTypeName(v.sourceType));
      j["spacing"] = {v.spacing.x, v.spacing.y, v.spacing.z};
      j["origin"] = {v.origin.x, v.origin.y, v.origin.z};
      j["direction"] = nlohmann::json::array();
      for (int r = 0; r < 3; ++r) j["direction"].push_back({v.direction.m[r][0], v.direction.m[r][1], v.direction.m[r][2]});
      j["min"] = s.min;
      j["max"] = s.max;
      j["percentiles"] = {{"1", s.p1}, {"50", s.p50}, {"99", s.p99}};
      j["world_bounds"] = {{"min", {lo.x, lo.y, lo.z}}, {"max", {hi.x, hi.y, hi.z}}};
      j["voxels"] = v.voxelCount();
      j["memory_bytes"] = memory;
      j["units"] = v.units;
      j["hounsfield"] = hu;
      if (hu) j["suggested_isovalues"] = {{"skin", kHounsfieldSkin}, {"bone", kHounsfieldBone}};
      std::cout << j.dump(2) << '\n';
      return;
    }
    std::cout << "file:        " << args->path << '\n'
              << "format:      " << v.format << '\n'
              << "dims:        " << v.dims[0] << " x " << v.dims[1] << " x " << v.dims[2] << " (" << v.voxelCount()
              << " voxels)\n"
              << "type:        " << voxelTypeName(v.sourceType) << (v.units.empty() ? "" : " (" + v.units + ")") << '\n'
              << "spacing:     " << triple(v.spacing) << '\n'
              << "origin:      " << triple(v.origin) << '\n'
              << "direction:   [" << triple(v.direction.row(0)) << "] [" << triple(v.direction.row(1)) << "] ["
              << triple(v.direction.row(2)) << "] (rows; world = origin + D diag(spacing) index)\n"
              << "world box:   (" << triple(lo) << ") .. (" << triple(hi) << ")\n"
              << "values:      " << number(s.min) << " .. " << number(s.max) << '\n'
              << "percentiles: 1%: " << number(s.p1) << "  50%: " << number(s.p50) << "  99%: " << number(s.p99)
              << '\n'
              << "memory:      " << number(double(memory) / (1 << 20)) << " MiB as float32\n";
    if (hu) std::cout << "isovalues:   looks like Hounsfield units: skin " << number(kHounsfieldSkin) << ", bone " << number(kHounsfieldBone) << "\n";
  });
}

}  // namespace isospline::cmd
