// Marching cubes on the spline field resampled `refine` times per voxel edge, slab by slab (one
// coarse z layer per slab) and only inside the coarse cells whose Bezier range (CellBounds, the
// renderer's active-cell test) holds the isovalue: a refined cell inside an inactive coarse cell
// cannot cross the surface, because the Bezier control points bound the patch on the closed
// cell. Separate from marching_cubes.cpp so that the samples path links without the spline field.
//
// At refine 1 (without --snap) the refined grid is the sample grid, and the spline goes through the
// edge-based extractor of the samples path (marching_cubes_edges.h) instead: SplineGrid evaluates
// the spline only at the grid points of the macrocells whose coefficient range (CellBounds, made
// once per field) holds the isovalue, and classifies every other point by its macrocell's range,
// which lies wholly on one side of the isovalue.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <span>

#include "isospline/field/cell_bounds.h"
#include "isospline/field/kernel.h"
#include "isospline/core/error.h"
#include "isospline/core/uninitialized_array.h"
#include "isospline/mesh/marching_cubes.h"
#include "marching_cubes_edges.h"
#include "marching_cubes_engine.h"

namespace isospline::mc {
namespace {

// Root-solve tolerances for --snap along an edge of the refined grid (t in [0, 1] of the edge).
constexpr double kSnapParameterTolerance = 1e-10;
constexpr int kSnapMaxIterations = 60;

class FieldSource {
 public:
  FieldSource(const SplineField& field, double iso, const MeshOptions& options)
      : field_(field), iso_(iso), refine_(options.refine), snap_(options.snap) {
    const Dims& n = field.dims();
    cells_ = {n[0] - 1, n[1] - 1, n[2] - 1};
    gx_ = cells_[0] * refine_ + 1;
    gy_ = cells_[1] * refine_ + 1;
  }

  int64_t gx() const { return gx_; }
  int64_t gy() const { return gy_; }

  // Takes the active coarse cells of layer k (`ids`: their CellBounds ids, ascending, all in that
  // layer) and prepares the value planes; false when none.
  bool beginLayer(int64_t k, std::span<const uint32_t> ids) {
    active_.clear();
    const int64_t first = k * cells_[0] * cells_[1];
    for (const uint32_t id : ids) {
      const int64_t inLayer = int64_t(id) - first;
      active_.push_back({inLayer % cells_[0], inLayer / cells_[0]});
    }
    if (active_.empty()) return false;
    const std::size_t planeSize = std::size_t(gx_ * gy_);
    for (int s = 0; s < 2; ++s) {
      if (values_[s].size() != planeSize) {
        values_[s].assign(planeSize, 0.0);
        stamps_[s].assign(planeSize, 0);
        generation_[s] = 0;
      }
    }
    return true;
  }

  // Values at the refined points of plane z inside the closed boxes of the active cells.
  const double* plane(int64_t z) {
    const int slot = int(z & 1);
    std::vector<double>& values = values_[slot];
    std::vector<uint32_t>& stamps = stamps_[slot];
    if (++generation_[slot] == 0) {  // wrapped: forget every stamp
      std::fill(stamps.begin(), stamps.end(), 0);
      generation_[slot] = 1;
    }
    const uint32_t generation = generation_[slot];
    const double pz = double(z) / refine_;
    for (const auto& [ci, cj] : active_)
      for (int64_t y = cj * refine_; y <= (cj + 1) * refine_; ++y)
        for (int64_t x = ci * refine_; x <= (ci + 1) * refine_; ++x) {
          const std::size_t at = std::size_t(x + gx_ * y);
          if (stamps[at] == generation) continue;
          stamps[at] = generation;
          values[at] = field_.value({double(x) / refine_, double(y) / refine_, pz});
        }
    return values.data();
  }

  template <class F>
  void forEachCell(int64_t, F&& f) const {
    for (const auto& [ci, cj] : active_)
      for (int64_t y = cj * refine_; y < (cj + 1) * refine_; ++y)
        for (int64_t x = ci * refine_; x < (ci + 1) * refine_; ++x) f(x, y);
  }

  IndexVertex vertex(int64_t x, int64_t y, int64_t z, int axis, double v0, double v1) const {
    const Vec3 p0 = Vec3{double(x), double(y), double(z)} / refine_;
    Vec3 step;
    step[axis] = 1.0 / refine_;
    double t = (iso_ - v0) / (v1 - v0);
    if (snap_) t = snapAlongEdge(p0, step, v0, v1, t);
    const Vec3 p = p0 + step * t;
    return {p, -field_.sample(p).gradient};
  }

  // Loop centroids (rare, see marching_cubes_engine.h) move onto the surface with --snap.
  IndexVertex refineCentre(const Vec3& centre) const {
    Vec3 p = centre;
    if (snap_) {
      // Newton projection along the gradient, a few steps, kept within a refined cell.
      const Vec3 start = p;
      for (int it = 0; it < 8; ++it) {
        const FieldSample s = field_.sample(p);
        const double g2 = dot(s.gradient, s.gradient);
        if (!(g2 > 0)) break;
        const Vec3 next = p - s.gradient * ((s.value - iso_) / g2);
        if (length(next - start) > 1.0 / refine_ || !field_.contains(next)) break;
        p = next;
      }
    }
    return {p, -field_.sample(p).gradient};
  }

 private:
  // Bracketed Newton-bisection on g(t) = f(p0 + t step) - iso over [0, 1], where g changes sign.
  double snapAlongEdge(const Vec3& p0, const Vec3& step, double v0, double v1, double t) const {
    double a = 0, b = 1;
    const bool risingInside = v1 > v0;  // g(b) > 0 side
    for (int it = 0; it < kSnapMaxIterations && b - a > kSnapParameterTolerance; ++it) {
      const FieldSample s = field_.sample(p0 + step * t);
      const double g = s.value - iso_;
      if (g == 0) return t;
      if ((g > 0) == risingInside) b = t; else a = t;
      const double dg = dot(s.gradient, step);
      double next = dg != 0 ? t - g / dg : 0.5 * (a + b);
      if (!(next > a && next < b)) next = 0.5 * (a + b);  // Newton left the bracket: bisect
      if (std::abs(next - t) < kSnapParameterTolerance) return next;
      t = next;
    }
    return t;
  }

  const SplineField& field_;
  double iso_;
  int64_t refine_;
  bool snap_;
  Dims cells_{};
  int64_t gx_ = 0, gy_ = 0;
  std::vector<std::array<int64_t, 2>> active_;
  std::vector<double> values_[2];
  std::vector<uint32_t> stamps_[2];
  uint32_t generation_[2] = {0, 0};
};

// The spline at the integer grid points, for the edge-based extractor. A grid point lies in the
// closed boxes of up to 8 macrocells; its value is evaluated (and kept, in its macrocells' blocks
// of 5^3 points) when one of them is a candidate (coefficient range holding iso), and otherwise
// its side is the side of any of them: each range holds the point's value and excludes iso.
class SplineGrid {
 public:
  SplineGrid(const SplineField& field, const CellBounds& bounds, double iso)
      : field_(field),
        iso_(iso),
        cubic_(field.reconstruction() != Reconstruction::Trilinear),
        n_(field.dims()),
        macro_(bounds.macrocellDims()) {
    const bool cubic = cubic_;
    // The kernel at integer offsets -1, 0, 1: b3(1), b3(0), b3(1) (docs/conventions.md, "Kernel"),
    // or the tent's 0, 1, 0.
    weights_[0] = weights_[2] = cubic ? 1.0 / 6.0 : 0.0;
    weights_[1] = cubic ? 4.0 / 6.0 : 1.0;
    const std::size_t macrocells = std::size_t(macro_[0] * macro_[1] * macro_[2]);
    state_.resize(macrocells);
    tbb::parallel_for(int64_t(0), macro_[2], [&](int64_t mk) {
      for (int64_t mj = 0; mj < macro_[1]; ++mj)
        for (int64_t mi = 0; mi < macro_[0]; ++mi) {
          const ValueRange r = bounds.macrocellRange(mi, mj, mk);
          state_[macrocell(mi, mj, mk)] = r.contains(iso) ? kCandidate : r.lo > iso ? kInside : kOutside;
        }
    });
    block_.assign(macrocells, -1);
    std::vector<uint32_t> candidates;
    for (std::size_t m = 0; m < macrocells; ++m)
      if (state_[m] == kCandidate) {
        block_[m] = int32_t(candidates.size());
        candidates.push_back(uint32_t(m));
      }
    values_ = UninitializedArray<float>(candidates.size() * kBlock, "marching cubes: spline values");
    // Runs of candidates along x (consecutive ids in one macrocell row) are evaluated together:
    // their shared points once, in long contiguous loops.
    std::vector<std::size_t> runStarts;
    for (std::size_t b = 0; b < candidates.size(); ++b)
      if (b == 0 || candidates[b] != candidates[b - 1] + 1 || candidates[b] % uint64_t(macro_[0]) == 0)
        runStarts.push_back(b);
    runStarts.push_back(candidates.size());
    tbb::parallel_for(std::size_t(0), runStarts.size() - 1, [&](std::size_t r) {
      fillRun(candidates[runStarts[r]], runStarts[r], runStarts[r + 1] - runStarts[r]);
    });
  }

  Dims dims() const { return n_; }

  void classifyPlane(int64_t z, Word* out) const {
    const int64_t nx = n_[0], words = (nx + kWordBits - 1) / kWordBits, columns = macro_[0];
    // Per macrocell column a of the rows of one macrocell row (which share their macrocells): a
    // candidate block among its (my, mz) macrocells with the offset of the first such row in it,
    // and whether it is inside; then per word the sides of the points no block holds (0 where one
    // does).
    std::vector<int64_t> blockOf(static_cast<std::size_t>(columns));
    std::vector<uint8_t> insideOf(static_cast<std::size_t>(columns));
    std::vector<Word> side(static_cast<std::size_t>(words));
    std::array<int64_t, 2> lastY{-1, -1};
    int64_t rowStart = 0;
    bool anyCandidate = false;
    const std::array<int64_t, 2> mz = macrocellsOf(z, 2);
    for (int64_t y = 0; y < n_[1]; ++y) {
      const std::array<int64_t, 2> my = macrocellsOf(y, 1);
      if (my != lastY) {
        lastY = my;
        rowStart = y;
        anyCandidate = false;
        for (int64_t a = 0; a < columns; ++a) {
          int64_t at = -1;
          for (int64_t c : mz)
            for (int64_t b : my) {
              const int32_t block = block_[macrocell(a, b, c)];
              if (at < 0 && block >= 0)
                at = int64_t(block) * int64_t(kBlock) + kB * ((y - kM * b) + kB * (z - kM * c)) - kM * a;
            }
          blockOf[std::size_t(a)] = at;
          anyCandidate = anyCandidate || at >= 0;
          insideOf[std::size_t(a)] = state_[macrocell(a, my[0], mz[0])] == kInside;
        }
        // Column a holds points 4a .. 4a + 3 alone (4a also lies in column a - 1, and the last
        // point of the axis in the last column): set them 4 at a time.
        std::fill(side.begin(), side.end(), 0);
        auto setPoints = [&](int64_t a, int64_t x0, int64_t count) {  // within one word
          if (blockOf[std::size_t(a)] >= 0 || !insideOf[std::size_t(a)]) return;
          Word span = (~Word(0) >> (kWordBits - count)) << (x0 % kWordBits);
          if (x0 == kM * a && a > 0 && blockOf[std::size_t(a - 1)] >= 0) span &= ~(Word(1) << (x0 % kWordBits));
          side[std::size_t(x0 / kWordBits)] |= span;
        };
        for (int64_t a = 0; a < columns; ++a) {
          const int64_t x0 = kM * a, last = a + 1 == columns ? nx - 1 : x0 + kM - 1;
          setPoints(a, x0, std::min(last, x0 + kM - 1) - x0 + 1);  // 4a .. 4a+3 share a word
          if (last == x0 + kM) setPoints(a, last, 1);               // the axis' last point, maybe the next word
        }
      }
      Word* row = out + y * words;
      std::copy(side.begin(), side.end(), row);
      if (!anyCandidate) continue;
      // The evaluated points, column by column from the values of its block: its points 4a ..
      // 4a + 3 (to the axis' end in the last column), and 4a + 4 where column a + 1 has none.
      const int64_t rowShift = kB * (y - rowStart);  // later rows of the macrocell row
      for (int64_t a = 0; a < columns; ++a) {
        const int64_t at = blockOf[std::size_t(a)];
        if (at < 0) continue;
        const int64_t x0 = kM * a;
        const bool lastColumn = a + 1 == columns;
        const int64_t count = lastColumn ? nx - x0 : kM + (blockOf[std::size_t(a + 1)] < 0);
        const float* v = values_.data() + at + rowShift + x0;
        Word bits = 0;
        for (int64_t i = 0; i < count; ++i) bits |= Word(v[i] > iso_) << i;
        const int shift = int(x0 % kWordBits);
        row[x0 / kWordBits] |= bits << shift;
        if (shift + count > kWordBits) row[x0 / kWordBits + 1] |= bits >> (kWordBits - shift);
      }
    }
  }

  double value(int64_t x, int64_t y, int64_t z) const {
    const std::array<int64_t, 2> mx = macrocellsOf(x, 0), my = macrocellsOf(y, 1), mz = macrocellsOf(z, 2);
    for (int64_t c : mz)
      for (int64_t b : my)
        for (int64_t a : mx) {
          const int32_t block = block_[macrocell(a, b, c)];
          if (block >= 0)
            return values_[std::size_t(block) * kBlock +
                           std::size_t((x - kM * a) + kB * ((y - kM * b) + kB * (z - kM * c)))];
        }
    // A point of no candidate macrocell: cells read it only when rounding put an evaluated
    // neighbour on the far side of iso from the macrocell's range.
    return float(pointValue(x, y, z));
  }

  void cornerValues(int64_t x, int64_t y, int64_t z, double v[8]) const {
    for (int c = 0; c < 8; ++c) v[c] = value(x + (c & 1), y + (c >> 1 & 1), z + (c >> 2));
  }

  // As FieldSource at refine 1 without --snap: linear along the edge, the analytic gradient.
  IndexVertex edgeVertex(int64_t x, int64_t y, int64_t z, int axis, double v0, double v1) const {
    const double t = (iso_ - v0) / (v1 - v0);
    Vec3 p{double(x), double(y), double(z)};
    p[axis] += t;
    if (!cubic_) return {p, -field_.sample(p).gradient};
    return {p, -edgeGradient({x, y, z}, axis, t)};
  }
  Vec3 centreOutward(const Vec3& p) const { return -field_.sample(p).gradient; }

 private:
  static constexpr int64_t kM = CellBounds::kMacrocellCells;
  static constexpr int64_t kB = kM + 1;  // grid points per axis of a macrocell's closed box
  static constexpr std::size_t kBlock = std::size_t(kB * kB * kB);
  enum : uint8_t { kOutside, kInside, kCandidate };

  // The cubic spline's gradient at fraction t along the edge from grid point q on `axis`: the
  // two other coordinates are integers, where the kernel's fourth tap weighs 0, so 4 x 3 x 3
  // coefficients instead of the 64 of SplineField::sample (the same polynomial; sums in another
  // order, so equal to rounding).
  Vec3 edgeGradient(const std::array<int64_t, 3>& q, int axis, double t) const {
    const CubicWeights along = bspline3Weights(t), across = bspline3Weights(0.0);
    const double* w[3];
    const double* d[3];
    int taps[3];
    for (int a = 0; a < 3; ++a) {
      const CubicWeights& k = a == axis ? along : across;
      w[a] = k.w.data();
      d[a] = k.d.data();
      taps[a] = a == axis ? 4 : 3;
    }
    double gx = 0, gy = 0, gz = 0;
    for (int k = 0; k < taps[2]; ++k) {
      double pw = 0, pdx = 0, pdy = 0;  // this slice's sums: value, d/dx, d/dy
      for (int j = 0; j < taps[1]; ++j) {
        const float* row = field_.coefficientRow(q[1] - 1 + j, q[2] - 1 + k) + q[0] - 1;
        double rw = 0, rd = 0;
        for (int i = 0; i < taps[0]; ++i) {
          rw += w[0][i] * row[i];
          rd += d[0][i] * row[i];
        }
        pw += w[1][j] * rw;
        pdx += w[1][j] * rd;
        pdy += d[1][j] * rw;
      }
      gx += w[2][k] * pdx;
      gy += w[2][k] * pdy;
      gz += d[2][k] * pw;
    }
    return {gx, gy, gz};
  }

  std::size_t macrocell(int64_t a, int64_t b, int64_t c) const {
    return std::size_t(a + macro_[0] * (b + macro_[1] * c));
  }
  // The macrocells whose closed boxes hold grid coordinate x on `axis`: those of cells x - 1 and x
  // (the same one twice inside a macrocell, and at the ends of the axis).
  std::array<int64_t, 2> macrocellsOf(int64_t x, int axis) const {
    const int64_t lastCell = n_[axis] - 2;
    return {std::min(std::max<int64_t>(x - 1, 0), lastCell) / kM, std::min(x, lastCell) / kM};
  }

  // The spline at grid point (i, j, k): the 3x3x3 coefficients around it with the kernel's weights
  // at integer offsets, which are symmetric (w0 = w2), summed along x, then y, then z. fillBlock
  // sums in exactly this order, so a point shared by macrocells gets one value whichever block it
  // is read from.
  double sum3(double lo, double mid, double hi) const { return weights_[0] * (lo + hi) + weights_[1] * mid; }
  double rowSum(int64_t i, int64_t j, int64_t k) const {
    const float* row = field_.coefficientRow(j, k) + i - 1;
    return sum3(row[0], row[1], row[2]);
  }
  double planeSum(int64_t i, int64_t j, int64_t k) const {
    return sum3(rowSum(i, j - 1, k), rowSum(i, j, k), rowSum(i, j + 1, k));
  }
  double pointValue(int64_t i, int64_t j, int64_t k) const {
    return sum3(planeSum(i, j, k - 1), planeSum(i, j, k), planeSum(i, j, k + 1));
  }

  // The values of the grid points of `count` macrocells consecutive along x from macrocell m
  // (blocks firstBlock ...), separably: the x sums once per (row, x), the y sums once per
  // (slice, y, x), then the z sums, each as pointValue computes it, then copied to the blocks.
  void fillRun(uint32_t m, std::size_t firstBlock, std::size_t count) const {
    const int64_t a = int64_t(m % uint64_t(macro_[0])), b = int64_t(m / uint64_t(macro_[0]) % uint64_t(macro_[1])),
                  c = int64_t(m / uint64_t(macro_[0] * macro_[1]));
    const int64_t x0 = kM * a, y0 = kM * b, z0 = kM * c;
    const int64_t px = std::min(kM * int64_t(count) + 1, n_[0] - x0), py = std::min(kB, n_[1] - y0),
                  pz = std::min(kB, n_[2] - z0);
    const std::size_t rowCount = std::size_t((pz + 2) * (py + 2)), planeCount = std::size_t((pz + 2) * py);
    std::vector<double> rows(rowCount * std::size_t(px)), planes(planeCount * std::size_t(px));
    for (int64_t k = -1; k <= pz; ++k)
      for (int64_t j = -1; j <= py; ++j) {
        const float* in = field_.coefficientRow(y0 + j, z0 + k) + x0 - 1;
        double* row = rows.data() + std::size_t((k + 1) * (py + 2) + (j + 1)) * std::size_t(px);
        for (int64_t i = 0; i < px; ++i) row[i] = sum3(in[i], in[i + 1], in[i + 2]);
      }
    for (int64_t k = 0; k < pz + 2; ++k)
      for (int64_t j = 0; j < py; ++j) {
        const double* r0 = rows.data() + std::size_t(k * (py + 2) + j) * std::size_t(px);
        const double* r1 = r0 + px;
        const double* r2 = r1 + px;
        double* plane = planes.data() + std::size_t(k * py + j) * std::size_t(px);
        for (int64_t i = 0; i < px; ++i) plane[i] = sum3(r0[i], r1[i], r2[i]);
      }
    for (int64_t k = 0; k < pz; ++k)
      for (int64_t j = 0; j < py; ++j) {
        const double* p0 = planes.data() + std::size_t(k * py + j) * std::size_t(px);
        const double* p1 = p0 + py * px;
        const double* p2 = p1 + py * px;
        for (std::size_t q = 0; q < count; ++q) {
          float* out = const_cast<float*>(values_.data()) + (firstBlock + q) * kBlock + std::size_t(kB * (j + kB * k));
          const int64_t first = kM * int64_t(q), last = std::min(first + kB, px);
          for (int64_t i = first; i < last; ++i) out[i - first] = float(sum3(p0[i], p1[i], p2[i]));
        }
      }
  }

  const SplineField& field_;
  double iso_;
  bool cubic_;
  Dims n_, macro_;
  double weights_[3];
  std::vector<uint8_t> state_;   // per macrocell: kOutside, kInside or kCandidate
  std::vector<int32_t> block_;   // per macrocell: its block of values_, or -1
  UninitializedArray<float> values_;  // kBlock per candidate macrocell
};

}  // namespace
}  // namespace isospline::mc

namespace isospline {

namespace {

void checkOptions(double iso, const MeshOptions& options) {
  if (!std::isfinite(iso)) throw Error("--iso", "isovalue must be finite");
  if (options.refine < 1 || options.refine > kMaxMeshRefine)
    throw Error("--refine", "must be between 1 and " + std::to_string(kMaxMeshRefine) + ", got " +
                                std::to_string(options.refine));
}

}  // namespace

TriangleMesh marchingCubesField(const SplineField& field, const CellBounds& bounds, double iso,
                                const MeshOptions& options) {
  checkOptions(iso, options);
  const Dims& n = field.dims();
  if (n[0] < 2 || n[1] < 2 || n[2] < 2) return {};
  const Dims& cells = bounds.cellDims();
  if (cells[0] != n[0] - 1 || cells[1] != n[1] - 1 || cells[2] != n[2] - 1)
    throw Error("marchingCubesField", "the cell bounds belong to a field of other dimensions");
  if (options.refine == 1 && !options.snap) {
    const mc::SplineGrid grid(field, bounds, iso);
    const mc::WorldMap map(field.worldFromIndex(), field.worldGradientFromIndexGradient());
    return mc::EdgeExtractor<mc::SplineGrid>(grid, iso, map).run();
  }
  const int64_t layers = n[2] - 1;
  // Ids i + cx (j + cy k), ascending: layer k's active cells are the run of ids in
  // [k cx cy, (k + 1) cx cy), ordered by j, then i.
  const std::vector<uint32_t> active = bounds.activeCells(iso);
  const int64_t layerCells = cells[0] * cells[1];
  std::vector<mc::SlabOutput> slabs(static_cast<std::size_t>(layers));
  tbb::enumerable_thread_specific<mc::SweepScratch> scratch;
  tbb::enumerable_thread_specific<std::unique_ptr<mc::FieldSource>> sources;
  const mc::WorldMap map(field.worldFromIndex(), field.worldGradientFromIndexGradient());
  tbb::parallel_for(int64_t(0), layers, [&](int64_t k) {
    const auto begin = std::lower_bound(active.begin(), active.end(), uint64_t(k * layerCells),
                                        [](uint32_t id, uint64_t v) { return id < v; });
    const auto end = std::lower_bound(begin, active.end(), uint64_t((k + 1) * layerCells),
                                      [](uint32_t id, uint64_t v) { return id < v; });
    auto& source = sources.local();
    if (!source) source = std::make_unique<mc::FieldSource>(field, iso, options);
    if (!source->beginLayer(k, std::span<const uint32_t>(begin, end))) return;
    mc::sweepSlab(*source, source->gx(), source->gy(), k * options.refine, (k + 1) * options.refine, iso,
                  k == 0, k + 1 == layers, map, scratch.local(), slabs[std::size_t(k)]);
  });
  return mc::assembleSlabs(slabs);
}

TriangleMesh marchingCubesField(const SplineField& field, double iso, const MeshOptions& options) {
  checkOptions(iso, options);  // before the bounds' cost
  return marchingCubesField(field, CellBounds(field), iso, options);
}

}  // namespace isospline
