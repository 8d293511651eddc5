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
#include "isospline/core/check.h"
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

// The kernel's weights at integer offsets -1, 0, 1 (symmetric) and the sum of three values with
// them, in the one order every evaluation of SplineGrid uses.
struct IntegerTaps {
  double side = 0, centre = 0;
  double operator()(double lo, double mid, double hi) const {
    return side * (lo + hi) + centre * mid;
  }
};

// The three passes of SplineGrid's streaming sums over one span of points, out of line so that
// they are also compiled for AVX2 and chosen at load time (GCC function multiversioning, as the
// prefilter does): the lanes are independent points, so 4 doubles per instruction instead of
// SSE2's 2 change no sum's order, and "avx2" does not enable FMA, so no multiply-add is fused:
// the same bits on any x86-64.
[[gnu::target_clones("avx2", "default")]] void rowSpanSums(const float* in, double* out,
                                                           int64_t first, int64_t last,
                                                           IntegerTaps taps) {
  for (int64_t x = first; x <= last; ++x) out[x] = taps(in[x - 1], in[x], in[x + 1]);
}
[[gnu::target_clones("avx2", "default")]] void columnSpanSums(const double* r0, const double* r1,
                                                              const double* r2, double* out,
                                                              int64_t first, int64_t last,
                                                              IntegerTaps taps) {
  for (int64_t x = first; x <= last; ++x) out[x] = taps(r0[x], r1[x], r2[x]);
}
[[gnu::target_clones("avx2", "default")]] void valueSpan(const double* below, const double* here,
                                                         const double* above, float* out,
                                                         int64_t first, int64_t last,
                                                         IntegerTaps taps) {
  for (int64_t x = first; x <= last; ++x) out[x] = float(taps(below[x], here[x], above[x]));
}

// The spline at the integer grid points, for the edge-based extractor. A grid point lies in the
// closed boxes of up to 8 macrocells; its value is evaluated when one of them is a candidate
// (coefficient range holding iso), and otherwise its side is the side of any of them: each range
// holds the point's value and excludes iso.
//
// The evaluation streams through the planes (classifyPlanes): the kernel's x sums of each
// coefficient row, their y sums per coefficient plane (kept for the three planes a value plane
// needs), then the z sums, each computed once per point and only over the spans of candidate
// macrocell columns. Nothing is kept: the few values the later passes read (edge ends, corners of
// ambiguous cells) are evaluated again by pointValue, in the same order of sums, so to the same
// float. (Blocks of 5^3 values per candidate macrocell, kept for those reads, cost more than the
// rest of the extraction on CTs, where most macrocells near bone are candidates.)
class SplineGrid {
 public:
  SplineGrid(const SplineField& field, const CellBounds& bounds, double iso)
      : field_(field),
        iso_(iso),
        cubic_(field.reconstruction() != Reconstruction::Trilinear),
        n_(field.dims()),
        macro_(bounds.macrocellDims()),
        columnWords_((macro_[0] + kWordBits - 1) / kWordBits),
        isoFloat_(floatThreshold(iso)) {
    // The kernel at integer offsets -1, 0, 1: b3(1), b3(0), b3(1) (docs/conventions.md, "Kernel"),
    // or the tent's 0, 1, 0.
    taps_ = cubic_ ? IntegerTaps{1.0 / 6.0, 4.0 / 6.0} : IntegerTaps{0.0, 1.0};
    state_.resize(std::size_t(macro_[0] * macro_[1] * macro_[2]));
    candidateColumns_.assign(std::size_t(macro_[1] * macro_[2] * columnWords_), 0);
    tbb::parallel_for(int64_t(0), macro_[2], [&](int64_t mk) {
      for (int64_t mj = 0; mj < macro_[1]; ++mj) {
        Word* columns = candidateColumnsOf(mj, mk);
        for (int64_t mi = 0; mi < macro_[0]; ++mi) {
          const ValueRange r = bounds.macrocellRange(mi, mj, mk);
          const uint8_t state = r.contains(iso) ? kCandidate : r.lo > iso ? kInside : kOutside;
          state_[macrocell(mi, mj, mk)] = state;
          if (state == kCandidate) columns[mi / kWordBits] |= Word(1) << (mi % kWordBits);
        }
      }
    });
  }

  Dims dims() const { return n_; }

  void classifyPlanes(int64_t z0, int64_t z1, Word* out) const {
    const int64_t nx = n_[0], ny = n_[1], words = (nx + kWordBits - 1) / kWordBits,
                  cw = columnWords_;
    const IntegerTaps taps = taps_;  // a local: the stores to the sums could alias the member
    PlaneScratch& scratch = scratch_.local();
    scratch.prepare(std::size_t(nx), std::size_t(ny), std::size_t(cw), std::size_t(z1 - z0));
    // The candidate columns of each row of each value plane of the chunk.
    for (int64_t z = z0; z < z1; ++z) {
      const std::array<int64_t, 2> mz = macrocellsOf(z, 2);
      for (int64_t y = 0; y < ny; ++y) {
        const std::array<int64_t, 2> my = macrocellsOf(y, 1);
        const Word* sources[4] = {
            candidateColumnsOf(my[0], mz[0]), candidateColumnsOf(my[1], mz[0]),
            candidateColumnsOf(my[0], mz[1]), candidateColumnsOf(my[1], mz[1])};
        unionOf(sources, 4, scratch.valueNeed(z - z0, y));
      }
    }
    // Coefficient planes z0 - 1 .. z1: y sums (from x sums) where a value plane of the chunk
    // reads them; value plane z once its three planes are done.
    for (int64_t k = z0 - 1; k <= z1; ++k) {
      for (int64_t y = 0; y < ny; ++y) {
        const Word* sources[3];
        int count = 0;
        for (int64_t z = std::max(k - 1, z0); z <= std::min(k + 1, z1 - 1); ++z)
          sources[count++] = scratch.valueNeed(z - z0, y);
        unionOf(sources, count, scratch.sumNeed(y));
      }
      // The x sums of coefficient rows -1 .. ny of plane k, in a ring of three rows (they stay in
      // L1), and row y of the y sums as soon as rows y - 1 .. y + 1 are there.
      double* plane = scratch.planeSums(k);
      for (int64_t j = -1; j <= ny; ++j) {
        Word* need = scratch.rowNeed.data();
        const Word* sources[3];
        int count = 0;
        for (int64_t y = std::max<int64_t>(j - 1, 0); y <= std::min(j + 1, ny - 1); ++y)
          sources[count++] = scratch.sumNeed(y);
        unionOf(sources, count, need);
        const float* in = field_.coefficientRow(j, k);
        double* row = scratch.rowSumsOf(j);
        forEachSpan(need,
                    [&](int64_t first, int64_t last) { rowSpanSums(in, row, first, last, taps); });
        const int64_t y = j - 1;
        if (y < 0) continue;
        const double *r0 = scratch.rowSumsOf(y - 1), *r1 = scratch.rowSumsOf(y), *r2 = row;
        double* sum = plane + std::size_t(y) * std::size_t(nx);
        forEachSpan(scratch.sumNeed(y), [&](int64_t first, int64_t last) {
          columnSpanSums(r0, r1, r2, sum, first, last, taps);
        });
      }
      if (k - 1 >= z0) classifyValuePlane(k - 1, z0, scratch, out + (k - 1 - z0) * ny * words);
    }
  }

  double value(int64_t x, int64_t y, int64_t z) const { return float(pointValue(x, y, z)); }

  void cornerValues(int64_t x, int64_t y, int64_t z, unsigned corners, double v[8]) const {
    for (unsigned m = corners; m; m &= m - 1) {
      const int c = __builtin_ctz(m);
      v[c] = value(x + (c & 1), y + (c >> 1 & 1), z + (c >> 2));
    }
  }

  // As FieldSource at refine 1 without --snap: linear along the edge, the analytic gradient.
  IndexVertex edgeVertex(int64_t x, int64_t y, int64_t z, int axis) const {
    if (cubic_) {
      if (axis == 0) return cubicEdgeVertex<0>({x, y, z});
      if (axis == 1) return cubicEdgeVertex<1>({x, y, z});
      return cubicEdgeVertex<2>({x, y, z});
    }
    const double v0 = value(x, y, z), v1 = value(x + (axis == 0), y + (axis == 1), z + (axis == 2));
    // The ends straddle iso as the classification saw them (the same values), so t is in [0, 1].
    ISOSPLINE_DCHECK((v0 > iso_) != (v1 > iso_));
    const double t = (iso_ - v0) / (v1 - v0);
    Vec3 p{double(x), double(y), double(z)};
    p[axis] += t;
    return {p, -field_.sample(p).gradient};
  }
  Vec3 centreOutward(const Vec3& p) const { return -field_.sample(p).gradient; }

 private:
  static constexpr int64_t kM = CellBounds::kMacrocellCells;
  enum : uint8_t { kOutside, kInside, kCandidate };

  // Per thread, reused by its chunks of planes: bit masks of macrocell columns (which spans need
  // sums) and the sums themselves (written only in the spans that are read).
  struct PlaneScratch {
    std::size_t nx = 0, ny = 0, columnWords = 0;
    std::vector<Word> valueNeeds, sumNeeds, rowNeed, sideBits, evaluated, insideBits;
    std::vector<double> rowSums, planes[3];
    std::vector<float> values;  // one row of values (stale outside the spans being classified)
    void prepare(std::size_t x, std::size_t y, std::size_t cw, std::size_t chunkPlanes) {
      nx = x;
      ny = y;
      columnWords = cw;
      if (valueNeeds.size() < chunkPlanes * ny * cw) valueNeeds.resize(chunkPlanes * ny * cw);
      sumNeeds.resize(ny * cw);
      rowNeed.resize(cw);
      sideBits.resize((nx + kWordBits - 1) / kWordBits);
      evaluated.resize(sideBits.size());
      insideBits.resize(sideBits.size());
      values.resize(nx);
      rowSums.resize(3 * nx);
      for (auto& p : planes) p.resize(ny * nx);
    }
    Word* valueNeed(int64_t plane, int64_t y) {
      return valueNeeds.data() + (std::size_t(plane) * ny + std::size_t(y)) * columnWords;
    }
    Word* sumNeed(int64_t y) { return sumNeeds.data() + std::size_t(y) * columnWords; }
    // Coefficient row j's x sums (of the plane being summed); rows j - 1, j, j + 1 are distinct.
    double* rowSumsOf(int64_t j) { return rowSums.data() + std::size_t((j + 1) % 3) * nx; }
    // Coefficient plane k's y sums; planes k - 1, k, k + 1 are distinct.
    double* planeSums(int64_t k) { return planes[std::size_t((k % 3 + 3) % 3)].data(); }
  };

  // Calls f(first, last) for the grid points of each run of set columns (macrocell a: points
  // kM a .. kM a + kM, its closed box, clipped to the axis). A run across two words comes as two
  // runs that share one point.
  template <class F>
  void forEachSpan(const Word* columns, F&& f) const {
    const int64_t lastPoint = n_[0] - 1;
    for (int64_t w = 0; w < columnWords_; ++w)
      for (Word m = columns[w]; m;) {
        const int first = __builtin_ctzll(m);
        const Word fromFirst = m >> first;
        const int run = fromFirst == ~Word(0) ? kWordBits : __builtin_ctzll(~fromFirst);
        m = run == kWordBits ? 0 : m & ~(((Word(1) << run) - 1) << first);
        const int64_t a0 = w * kWordBits + first, a1 = a0 + run - 1;
        f(kM * a0, std::min(kM * a1 + kM, lastPoint));
      }
  }

  // The union of `count` column masks, word by word in a register (or-ing each mask into `out`
  // in turn chained the words through stores and loads).
  void unionOf(const Word* const* masks, int count, Word* out) const {
    for (int64_t w = 0; w < columnWords_; ++w) {
      Word any = 0;
      for (int m = 0; m < count; ++m) any |= masks[m][w];
      out[w] = any;
    }
  }

  // Sets bits first .. last (inclusive) of a row of words.
  static void setBits(Word* row, int64_t first, int64_t last) {
    for (int64_t w = first / kWordBits; w <= last / kWordBits; ++w) {
      const int64_t lo = std::max(first, w * kWordBits) - w * kWordBits;
      const int64_t hi = std::min(last, w * kWordBits + kWordBits - 1) - w * kWordBits;
      row[w] |= (~Word(0) >> (kWordBits - 1 - (hi - lo))) << lo;
    }
  }

  // The inside bits of value plane z: evaluated points from the three y-sum planes, every other
  // point from its macrocell's side.
  void classifyValuePlane(int64_t z, int64_t z0, PlaneScratch& scratch, Word* out) const {
    const int64_t nx = n_[0], ny = n_[1], words = (nx + kWordBits - 1) / kWordBits,
                  columns = macro_[0];
    const double* below = scratch.planeSums(z - 1);
    const double* here = scratch.planeSums(z);
    const double* above = scratch.planeSums(z + 1);
    const std::array<int64_t, 2> mz = macrocellsOf(z, 2);
    const IntegerTaps taps = taps_;
    std::vector<Word>& sideBits = scratch.sideBits;
    std::vector<Word>& evaluated = scratch.evaluated;
    std::array<int64_t, 2> lastY{-1, -1};
    bool anyEvaluated = false;
    for (int64_t y = 0; y < ny; ++y) {
      const std::array<int64_t, 2> my = macrocellsOf(y, 1);
      const Word* need = scratch.valueNeed(z - z0, y);
      if (my != lastY) {
        // Rows of one macrocell row share their macrocells: the side bits once per such run.
        // Column a holds points kM a .. kM a + kM - 1 alone (the last column to the axis' end);
        // its side is that of macrocell (a, my[0], mz[0]); evaluated points are cleared.
        lastY = my;
        std::fill(sideBits.begin(), sideBits.end(), 0);
        std::fill(evaluated.begin(), evaluated.end(), 0);
        for (int64_t a = 0; a < columns; ++a)
          if (state_[macrocell(a, my[0], mz[0])] == kInside)
            setBits(sideBits.data(), kM * a, a + 1 == columns ? nx - 1 : kM * a + kM - 1);
        forEachSpan(need,
                    [&](int64_t first, int64_t last) { setBits(evaluated.data(), first, last); });
        anyEvaluated = false;
        for (int64_t w = 0; w < words; ++w) {
          sideBits[std::size_t(w)] &= ~evaluated[std::size_t(w)];
          anyEvaluated = anyEvaluated || evaluated[std::size_t(w)] != 0;
        }
      }
      Word* row = out + y * words;
      std::copy(sideBits.begin(), sideBits.end(), row);
      if (!anyEvaluated) continue;
      // The row's values in the spans, then the whole row classified 4 floats at a time as the
      // samples are, and the points outside the spans masked off (compared one at a time into
      // the bits, the values were a third of the classification).
      const std::size_t at = std::size_t(y) * std::size_t(nx);
      float* values = scratch.values.data();
      forEachSpan(need, [&](int64_t first, int64_t last) {
        valueSpan(below + at, here + at, above + at, values, first, last, taps);
      });
      Word* inside = scratch.insideBits.data();
      classifyRow(values, nx, isoFloat_, inside);
      for (int64_t w = 0; w < words; ++w) row[w] |= inside[w] & evaluated[std::size_t(w)];
    }
  }

  // The vertex on the edge from grid point q along Axis, for the cubic spline, from the 4 x 3 x 3
  // coefficients around the edge, read once: the values at both ends (the 3 x 3 x 3 around each,
  // summed as pointValue sums them, so the same floats as the classification's) and the gradient
  // at the vertex (the two other coordinates are integers, where the kernel's fourth tap weighs 0:
  // 36 coefficients instead of the 64 of SplineField::sample; the same polynomial, summed in
  // another order, so equal to rounding). One instantiation per axis: the tap counts are
  // constants and the loops unroll (the same sums in the same order).
  template <int Axis>
  IndexVertex cubicEdgeVertex(const std::array<int64_t, 3>& q) const {
    constexpr int tapsX = Axis == 0 ? 4 : 3, tapsY = Axis == 1 ? 4 : 3, tapsZ = Axis == 2 ? 4 : 3;
    float c[tapsZ][tapsY][tapsX];  // coefficient (q - 1) + (i, j, k) at c[k][j][i]
    for (int k = 0; k < tapsZ; ++k)
      for (int j = 0; j < tapsY; ++j) {
        const float* row = field_.coefficientRow(q[1] - 1 + j, q[2] - 1 + k) + q[0] - 1;
        for (int i = 0; i < tapsX; ++i) c[k][j][i] = row[i];
      }
    const IntegerTaps taps = taps_;
    auto valueAt = [&](int o) {  // grid point q + o along Axis
      const int ox = Axis == 0 ? o : 0, oy = Axis == 1 ? o : 0, oz = Axis == 2 ? o : 0;
      double planes[3];
      for (int k = 0; k < 3; ++k) {
        double rows[3];
        for (int j = 0; j < 3; ++j) {
          const float* r = c[k + oz][j + oy] + ox;
          rows[j] = taps(r[0], r[1], r[2]);
        }
        planes[k] = taps(rows[0], rows[1], rows[2]);
      }
      return double(float(taps(planes[0], planes[1], planes[2])));
    };
    const double v0 = valueAt(0), v1 = valueAt(1);
    // valueAt repeats the streaming passes' sums in their order: the classified values, which
    // straddle iso on a crossed edge.
    ISOSPLINE_DCHECK((v0 > iso_) != (v1 > iso_));
    const double t = (iso_ - v0) / (v1 - v0);
    Vec3 p{double(q[0]), double(q[1]), double(q[2])};
    p[Axis] += t;

    static constexpr CubicWeights kAcross = bspline3Weights(0.0);
    const CubicWeights along = bspline3Weights(t);
    const CubicWeights& kx = Axis == 0 ? along : kAcross;
    const CubicWeights& ky = Axis == 1 ? along : kAcross;
    const CubicWeights& kz = Axis == 2 ? along : kAcross;
    double gx = 0, gy = 0, gz = 0;
    for (int k = 0; k < tapsZ; ++k) {
      double pw = 0, pdx = 0, pdy = 0;  // this slice's sums: value, d/dx, d/dy
      for (int j = 0; j < tapsY; ++j) {
        const float* row = c[k][j];
        double rw = 0, rd = 0;
        for (int i = 0; i < tapsX; ++i) {
          rw += kx.w[std::size_t(i)] * row[i];
          rd += kx.d[std::size_t(i)] * row[i];
        }
        pw += ky.w[std::size_t(j)] * rw;
        pdx += ky.w[std::size_t(j)] * rd;
        pdy += ky.d[std::size_t(j)] * rw;
      }
      gx += kz.w[std::size_t(k)] * pdx;
      gy += kz.w[std::size_t(k)] * pdy;
      gz += kz.d[std::size_t(k)] * pw;
    }
    return {p, -Vec3{gx, gy, gz}};
  }

  Word* candidateColumnsOf(int64_t b, int64_t c) {
    return candidateColumns_.data() + std::size_t(b + macro_[1] * c) * std::size_t(columnWords_);
  }
  const Word* candidateColumnsOf(int64_t b, int64_t c) const {
    return candidateColumns_.data() + std::size_t(b + macro_[1] * c) * std::size_t(columnWords_);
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
  // at integer offsets, which are symmetric (w0 = w2), summed along x, then y, then z.
  // classifyPlanes sums in exactly this order, so the later passes read the value that classified
  // the point.
  double sum3(double lo, double mid, double hi) const { return taps_(lo, mid, hi); }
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

  const SplineField& field_;
  double iso_;
  bool cubic_;
  Dims n_, macro_;
  int64_t columnWords_;
  float isoFloat_;  // floatThreshold(iso_)
  IntegerTaps taps_;
  std::vector<uint8_t> state_;          // per macrocell: kOutside, kInside or kCandidate
  std::vector<Word> candidateColumns_;  // per macrocell row (b, c): its candidate columns, bit a
  mutable tbb::enumerable_thread_specific<PlaneScratch> scratch_;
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
