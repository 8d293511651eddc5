// `isospline probe VOLUME [--kernel K] [--boundary B] [--normals N] [--hessian] [--world]
//  --points FILE|-` (docs/conventions.md, "Command-line contract"): evaluates the reconstructed
// field, its gradient (by the chosen estimator) and optionally its Hessian at points read one
// `x y z` per line; prints `value gx gy gz [hxx hxy hxz hyy hyz hzz]` per point with %.9g, `nan`
// for every number of a point outside [0, n-1]^3. Derivatives are in the space of the points:
// index space, or world space with --world (gradient by the inverse transpose, Hessian
// M^-T H M^-1).
#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "commands.h"
#include "volume_options.h"
#include "isospline/core/error.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/volume_io.h"

namespace isospline::cmd {
namespace {

struct ProbeOptions {
  std::string volume;
  std::string points;
  std::string kernel = "bspline-interp";
  std::string boundary = "mirror";
  std::string normals = "analytic";
  bool hessian = false;
  bool world = false;
  VolumeCliOptions volumeOptions;  // raw options, --allow-nonfinite (shared with the other commands)
};

// Appends one number in the contract's format.
void appendNumber(std::string& out, double v) {
  char buf[32];
  const int len = std::isnan(v) ? std::snprintf(buf, sizeof buf, "nan") : std::snprintf(buf, sizeof buf, "%.9g", v);
  out.append(buf, static_cast<std::size_t>(len));
}

void runProbe(const ProbeOptions& o) {
  const auto reconstruction = parseReconstruction(o.kernel);
  const auto boundary = parseBoundary(o.boundary);
  const auto normals = parseNormalMode(o.normals);
  // (CLI11 already restricts the choices; these are the library's own names.)
  if (!reconstruction) throw Error("--kernel", "unknown reconstruction '" + o.kernel + "'");
  if (!boundary) throw Error("--boundary", "unknown boundary '" + o.boundary + "'");
  if (!normals) throw Error("--normals", "unknown normal estimator '" + o.normals + "'");

  std::istream* in = &std::cin;
  std::ifstream file;
  const std::string pointsName = o.points == "-" ? std::string("stdin") : o.points;
  if (o.points != "-") {
    file.open(o.points);
    if (!file) throw Error(o.points, "cannot open the points file");
    in = &file;
  }

  auto volume = std::make_shared<Volume>(loadVolume(o.volume, toLoadOptions(o.volumeOptions)));
  const SplineField field(volume, *reconstruction, *boundary);
  const Affine indexFromWorld = volume->indexFromWorld();
  // M^-T, M = D diag(spacing): world gradient from index gradient.
  const Mat3 gradientToWorld = field.worldGradientFromIndexGradient();
  const Dims& n = field.dims();
  // Affine round-off must not turn a point on the grid's face into "outside".
  const double snap = o.world ? 1e-9 : 0.0;

  std::string out;
  std::string line;
  int64_t lineNumber = 0;
  while (std::getline(*in, line)) {
    ++lineNumber;
    const char* s = line.c_str();
    double c[3];
    char* end = nullptr;
    bool ok = true;
    for (int a = 0; a < 3 && ok; ++a) {
      errno = 0;
      c[a] = std::strtod(s, &end);
      ok = end != s;
      s = end;
    }
    while (ok && (*s == ' ' || *s == '\t' || *s == '\r')) ++s;
    if (!ok || *s != '\0') {
      // Blank lines carry no point; anything else must be exactly three numbers.
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      throw Error(fmt::format("{}:{}", pointsName, lineNumber), fmt::format("expected three numbers 'x y z', got '{}'", line));
    }
    Vec3 p{c[0], c[1], c[2]};
    if (o.world) p = indexFromWorld.point(p);
    for (int a = 0; a < 3; ++a) {
      const double hi = double(n[a] - 1);
      if (p[a] < 0 && p[a] >= -snap) p[a] = 0;
      if (p[a] > hi && p[a] <= hi + snap) p[a] = hi;
    }
    const int count = o.hessian ? 10 : 4;
    double values[10];
    if (!field.contains(p)) {
      for (double& v : values) v = NAN;
    } else {
      const FieldSample sample = field.sample(p, o.hessian);
      Vec3 g = *normals == NormalMode::Analytic ? sample.gradient : field.gradient(p, *normals);
      std::array<double, 6> h = sample.hessian;
      if (o.world) {
        g = gradientToWorld * g;
        if (o.hessian) {
          // H_world = M^-T H_index M^-1 with M^-T = gradientToWorld.
          const Mat3 hi = Mat3::fromRows({h[0], h[1], h[2]}, {h[1], h[3], h[4]}, {h[2], h[4], h[5]});
          const Mat3 hw = gradientToWorld * hi * gradientToWorld.transposed();
          h = {hw.m[0][0], hw.m[0][1], hw.m[0][2], hw.m[1][1], hw.m[1][2], hw.m[2][2]};
        }
      }
      values[0] = sample.value;
      values[1] = g.x;
      values[2] = g.y;
      values[3] = g.z;
      for (int q = 0; q < 6; ++q) values[4 + q] = h[q];
    }
    for (int q = 0; q < count; ++q) {
      if (q) out.push_back(' ');
      appendNumber(out, values[q]);
    }
    out.push_back('\n');
    if (out.size() > (1u << 16)) {
      std::fwrite(out.data(), 1, out.size(), stdout);
      out.clear();
    }
  }
  if (in->bad()) throw Error(pointsName, "read error");
  std::fwrite(out.data(), 1, out.size(), stdout);
  std::fflush(stdout);
  if (std::ferror(stdout)) throw Error("stdout", "write error");
}

}  // namespace

void addProbeCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("probe", "evaluate the reconstructed field and its derivatives at points");
  auto o = std::make_shared<ProbeOptions>();
  sub->add_option("volume", o->volume, "volume file (NRRD, NIfTI, MetaImage, DICOM directory, raw)")->required();
  sub->add_option("--points", o->points, "points, one 'x y z' per line; '-' reads stdin")->required();
  sub->add_option("--kernel", o->kernel, "reconstruction")
      ->check(CLI::IsMember({"bspline-interp", "bspline-approx", "trilinear"}))
      ->capture_default_str();
  sub->add_option("--boundary", o->boundary, "boundary extension")
      ->check(CLI::IsMember({"mirror", "periodic"}))
      ->capture_default_str();
  sub->add_option("--normals", o->normals, "gradient estimator")
      ->check(CLI::IsMember({"analytic", "icd", "cd"}))
      ->capture_default_str();
  sub->add_flag("--hessian", o->hessian, "also print hxx hxy hxz hyy hyz hzz (analytic)");
  sub->add_flag("--world", o->world, "points and derivatives in world coordinates (default: index space)");
  addVolumeOptions(sub, o->volumeOptions);
  sub->callback([o] { runProbe(*o); });
}

}  // namespace isospline::cmd
