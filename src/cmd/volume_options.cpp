#include "volume_options.h"

namespace isospline::cmd {

void addVolumeOptions(CLI::App* app, VolumeCliOptions& o) {
  auto* raw = app->add_option("--raw", o.raw, "read headerless data of these dimensions: nx,ny,nz")
                  ->group("Volume input");
  app->add_option("--type", o.type, "raw voxel type: uint8 int8 uint16 int16 uint32 int32 float32 float64")
      ->needs(raw)->group("Volume input");
  app->add_option("--endian", o.endian, "raw byte order: little (default) or big")->needs(raw)->group("Volume input");
  app->add_option("--spacing", o.spacing, "raw voxel spacing: sx,sy,sz (default 1,1,1)")->needs(raw)->group("Volume input");
  app->add_option("--offset", o.offset, "raw header bytes to skip")->needs(raw)->group("Volume input");
  app->add_flag("--allow-nonfinite", o.allowNonfinite,
                "replace NaN/Inf samples by their nearest finite neighbour instead of refusing the file")
      ->group("Volume input");
}

LoadOptions toLoadOptions(const VolumeCliOptions& o) {
  LoadOptions load;
  load.allowNonfinite = o.allowNonfinite;
  if (!o.raw.empty()) load.raw = makeRawOptions(o.raw, o.type, o.endian, o.spacing, o.offset);
  return load;
}

}  // namespace isospline::cmd
