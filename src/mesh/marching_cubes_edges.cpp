// The samples path: the edge-based extractor (marching_cubes_edges.h, where the method is
// described) over the raw samples, with normals from central differences.
#include <cmath>

#include "isospline/core/error.h"
#include "isospline/mesh/marching_cubes.h"
#include "marching_cubes_edges.h"

namespace isospline::mc {
namespace {

class SampleGrid {
 public:
  SampleGrid(const Volume& volume, double iso)
      : volume_(volume), iso_(iso), isoFloat_(floatThreshold(iso)) {}
  Dims dims() const { return volume_.dims; }
  void classifyPlanes(int64_t z0, int64_t z1, Word* out) const {
    const int64_t nx = volume_.dims[0], ny = volume_.dims[1],
                  words = (nx + kWordBits - 1) / kWordBits;
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < ny; ++y)
        classifyRow(volume_.data() + volume_.linearIndex(0, y, z), nx, isoFloat_,
                    out + (y + ny * (z - z0)) * words);
  }
  double value(int64_t x, int64_t y, int64_t z) const { return volume_.at(x, y, z); }
  void cornerValues(int64_t x, int64_t y, int64_t z, unsigned,
                    double v[8]) const {  // all 8: they are loads
    const float* base = volume_.data() + volume_.linearIndex(x, y, z);
    const std::size_t sy = std::size_t(volume_.dims[0]), sz = sy * std::size_t(volume_.dims[1]);
    v[0] = base[0];
    v[1] = base[1];
    v[2] = base[sy];
    v[3] = base[sy + 1];
    v[4] = base[sz];
    v[5] = base[sz + 1];
    v[6] = base[sz + sy];
    v[7] = base[sz + sy + 1];
  }
  IndexVertex edgeVertex(int64_t x, int64_t y, int64_t z, int axis) const {
    const double v0 = volume_.at(x, y, z),
                 v1 = volume_.at(x + (axis == 0), y + (axis == 1), z + (axis == 2));
    return sampleEdgeVertex(volume_, x, y, z, axis, v0, v1, iso_);
  }
  Vec3 centreOutward(const Vec3&) const { return {}; }

 private:
  const Volume& volume_;
  double iso_;
  float isoFloat_;
};

}  // namespace
}  // namespace isospline::mc

namespace isospline {

TriangleMesh marchingCubesSamples(const Volume& volume, double iso) {
  volume.validate();
  if (!std::isfinite(iso)) throw Error("--iso", "isovalue must be finite");
  const Dims& n = volume.dims;
  if (n[0] < 2 || n[1] < 2 || n[2] < 2) return {};
  const mc::SampleGrid grid(volume, iso);
  const mc::WorldMap map(volume.worldFromIndex(), volume.worldGradientFromIndexGradient());
  return mc::EdgeExtractor<mc::SampleGrid>(grid, iso, map).run();
}

}  // namespace isospline
