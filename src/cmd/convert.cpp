// `isospline convert IN OUT.nrrd [raw options]`: any readable volume to NRRD.
#include <iostream>
#include <memory>

#include "commands.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "volume_options.h"

namespace isospline::cmd {

void addConvertCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("convert", "convert any readable volume to NRRD");
  struct Args {
    std::string input, output;
    bool rawEncoding = false;
    VolumeCliOptions volume;
  };
  auto args = std::make_shared<Args>();
  sub->add_option("IN", args->input, "volume file, DICOM directory, or raw data")->required();
  sub->add_option("OUT", args->output, "output .nrrd (attached) or .nhdr (detached)")->required();
  sub->add_flag("--raw-encoding", args->rawEncoding, "write uncompressed data (default gzip)");
  addVolumeOptions(sub, args->volume);
  sub->callback([args] {
    const std::string& out = args->output;
    const Volume v = loadVolume(args->input, toLoadOptions(args->volume));
    writeNrrd(v, out, !args->rawEncoding);
    std::cout << "wrote " << out << ": " << v.dims[0] << "x" << v.dims[1] << "x" << v.dims[2] << ' '
              << voxelTypeName(v.sourceType) << " from " << v.format << '\n';
  });
}

}  // namespace isospline::cmd
