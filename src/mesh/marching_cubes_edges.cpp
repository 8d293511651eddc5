// The samples path: the edge-based extractor (marching_cubes_edges.h, where the method is
// described) over the raw samples, with normals from central differences.
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <cmath>

#include "isospline/core/error.h"
#include "isospline/mesh/marching_cubes.h"
#include "marching_cubes_edges.h"

namespace isospline::mc {
namespace {

// Sample values of grid row (y, z) classified into words: bit x % 64 of word x / 64 is set when
// sample x is inside. Bits past nx stay 0.
void classifyRow(const float* values, int64_t nx, float isoFloat, Word* out) {
  const int64_t words = (nx + kWordBits - 1) / kWordBits;
  for (int64_t w = 0; w < words; ++w) {
    const int64_t x0 = w * kWordBits;
    const float* v = values + x0;
    Word bits = 0;
#if defined(__SSE2__)
    if (x0 + kWordBits <= nx) {
      // 4 comparisons per instruction; NaN compares false, as `v > iso` does below.
      const __m128 threshold = _mm_set1_ps(isoFloat);
      for (int q = 0; q < kWordBits / 4; ++q)
        bits |= Word(unsigned(_mm_movemask_ps(_mm_cmpgt_ps(_mm_loadu_ps(v + 4 * q), threshold)))) << (4 * q);
      out[w] = bits;
      continue;
    }
#endif
    const int64_t count = std::min<int64_t>(kWordBits, nx - x0);
    for (int64_t i = 0; i < count; ++i) bits |= Word(v[i] > isoFloat) << i;
    out[w] = bits;
  }
}

class SampleGrid {
 public:
  SampleGrid(const Volume& volume, double iso) : volume_(volume), iso_(iso) {
    // For a float v, v > iso (in double) exactly when v > the largest float <= iso.
    isoFloat_ = float(iso);
    if (double(isoFloat_) > iso) isoFloat_ = std::nextafter(isoFloat_, -INFINITY);
  }
  Dims dims() const { return volume_.dims; }
  void classifyPlanes(int64_t z0, int64_t z1, Word* out) const {
    const int64_t nx = volume_.dims[0], ny = volume_.dims[1], words = (nx + kWordBits - 1) / kWordBits;
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < ny; ++y)
        classifyRow(volume_.data() + volume_.linearIndex(0, y, z), nx, isoFloat_, out + (y + ny * (z - z0)) * words);
  }
  double value(int64_t x, int64_t y, int64_t z) const { return volume_.at(x, y, z); }
  void cornerValues(int64_t x, int64_t y, int64_t z, double v[8]) const {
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
  IndexVertex edgeVertex(int64_t x, int64_t y, int64_t z, int axis, double v0, double v1) const {
    return sampleEdgeVertex(volume_, x, y, z, axis, v0, v1, iso_);
  }
  Vec3 centreOutward(const Vec3&) const { return {}; }

 private:
  const Volume& volume_;
  double iso_;
  float isoFloat_ = 0;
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
