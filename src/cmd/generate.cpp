// `isospline generate marschner-lobb|sphere|torus --size N [...] -o OUT.nrrd`.
#include <iostream>
#include <memory>

#include "commands.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"

namespace isospline::cmd {

void addGenerateCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("generate", "write a generated test volume (marschner-lobb, sphere, torus)");
  struct Args {
    GeneratorOptions gen;
    std::string output;
    bool rawEncoding = false;
  };
  auto args = std::make_shared<Args>();
  sub->add_option("KIND", args->gen.kind, "marschner-lobb, sphere or torus")
      ->required()
      ->check(CLI::IsMember({"marschner-lobb", "sphere", "torus"}));
  sub->add_option("--size", args->gen.size, "samples per axis (default 64)");
  sub->add_option("--alpha", args->gen.alpha, "Marschner-Lobb alpha (default 0.25)");
  sub->add_option("--fm", args->gen.fM, "Marschner-Lobb f_M (default 6)");
  sub->add_option("--radius", args->gen.radius, "sphere radius (default 0.6)");
  sub->add_option("--ring", args->gen.ring, "torus ring radius (default 0.55)");
  sub->add_option("--tube", args->gen.tube, "torus tube radius (default 0.25)");
  sub->add_option("--noise", args->gen.noise, "add Gaussian noise of this sigma to every sample");
  sub->add_option("--seed", args->gen.seed, "noise seed (default 1)");
  sub->add_option("-o,--output", args->output, "output .nrrd (attached) or .nhdr (detached)")->required();
  sub->add_flag("--raw-encoding", args->rawEncoding, "write uncompressed data (default gzip)");
  sub->callback([args] {
    const std::string& out = args->output;
    const Volume v = generateVolume(args->gen);
    writeNrrd(v, out, !args->rawEncoding);
    std::cout << "wrote " << out << ": " << args->gen.kind << ' ' << v.dims[0] << "^3 on [-1,1]^3\n";
  });
}

}  // namespace isospline::cmd
