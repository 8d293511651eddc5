// Certified first-root finding of the spline along a ray inside one cell: the patch
// restricted to the ray is a polynomial of degree <= 9 in t; in Bernstein form its coefficients
// bound it, so subdivide where they change sign, then finish with a bracketed Newton-bisection.
// The algorithm and its guarantees are written up in docs/root_finding.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "isospline/core/math.h"
#include "isospline/trace/float_reject.h"

namespace isospline {

// Root tolerance in index-space (voxel) units: |dt| * |d| <= this, or 2 ulp of t when larger.
// Why 1e-5: 100x below the 1e-3 voxel a shading normal can resolve, and 10x below the 1e-4 pair
// separation we promise to resolve, at ~17 bisection-equivalents per root.
inline constexpr double kRootToleranceVoxel = 1e-5;

// Clips o + t d to the closed box [lo, hi]; narrows [t0, t1]. False when the segment misses the
// box. A zero direction component (also -0) constrains nothing when o lies inside that slab,
// faces included, so a ray running exactly along a face clips to every box sharing the face.
// Neighbouring cells compute their shared face's t by the same expression (face - o) / d, so
// their segments meet exactly: no crack opens between them, and no widening is needed.
bool clipToBox(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi, double& t0,
               double& t1);

struct RootStats {
  uint64_t iterations = 0;    // intervals popped from the subdivision stack + refineSteps
  uint64_t calls = 0;         // firstCrossingInCell calls
  uint64_t earlyOuts = 0;     // calls whose degree-9 coefficients have one strict sign (no subdivision)
  uint64_t floatRejects = 0;  // the earlyOuts the float pass proved, skipping the double pass
  uint64_t floatRoots = 0;    // roots the float pass isolated and the point values certified
  uint64_t floatRootFallbacks = 0;  // float-pass roots whose certification failed (double pass ran)
  uint64_t floatSplitRejects = 0;   // calls the float coefficients' subdivision proved rootless
  uint64_t floatRootsByBound = 0;   // the floatRoots certified by the float coefficients' own values
  uint64_t subdivisions = 0;  // de Casteljau splits of a degree-9 interval
  uint64_t refineSteps = 0;   // Newton-bisection evaluations
  uint64_t roots = 0;         // calls that returned a root

  RootStats& operator+=(const RootStats& o) {
    iterations += o.iterations;
    calls += o.calls;
    earlyOuts += o.earlyOuts;
    floatRejects += o.floatRejects;
    floatRoots += o.floatRoots;
    floatRootFallbacks += o.floatRootFallbacks;
    floatSplitRejects += o.floatSplitRejects;
    floatRootsByBound += o.floatRootsByBound;
    subdivisions += o.subdivisions;
    refineSteps += o.refineSteps;
    roots += o.roots;
    return *this;
  }
};

// The smallest t in [t0, t1] where the cell's patch (64 Bezier control points, layout of
// SplineField::cellBezier) crosses `iso` along o + t d, in index space with the cell at
// [cellOrigin, cellOrigin + 1]^3. [t0, t1] should lie inside the cell (clipToBox); a few ulp of
// overhang only extrapolates the polynomial. Every sign change is found (two crossings 1e-4
// voxel apart both are); tangent touches may be missed. Tolerance
// |dt| <= max(kRootToleranceVoxel / |d|, 2 ulp of t). NaN input, t0 > t1: nullopt.
// The float first pass (float_reject.h) runs first: it settles most misses, and most hits, whose
// root it isolates and the double code certifies (docs/root_finding.md); the double pass runs on
// the rest. The root then differs from the double pass's by less than the tolerance (tested), and
// every caller (Embree callbacks, DDA, packets) takes the same steps, so they agree bit for bit.
std::optional<double> firstCrossingInCell(const std::array<float, 64>& bezier,
                                          const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                          double t0, double t1, double iso, RootStats& stats);

// --- The search split before its refinement, for callers that refine several rays at once ------
//
// When the segment has a root, firstCrossingInCell ends with a Newton-bisection on one interval
// whose coefficients change sign once: a chain of dependent operations per ray, most of the time
// of a hit. beginFirstCrossingInCell runs everything before it and returns the result or that
// interval; refinePendingRoots refines several (the lanes of a ray packet) side by side, in AVX2
// across the lanes where the float pass's ISA is AVX2, each lane with exactly the operations of
// the one-ray refinement: the roots are the same bits (tests/trace/root_find_test.cpp).
// A plain aggregate, without member initialisers: the packet callback keeps an array of searches
// holding them on the stack per call, each filled in place by its lane's search, not zeroed first.
//
// Where the float pass proved exactly one root on the segment (FloatPassProof::OneRoot), the
// coefficients to refine are the float pass's, and `patch` is set: the refined point is then
// certified in double on the patch itself (two point values of opposite signs within half the
// tolerance of it) and, should that fail, the double pass runs after all (docs/root_finding.md,
// "Roots from the float pass"). `patch` must outlive refinePendingRoots.
// The t of segment parameter s in [0, 1] on [t0, t1] (segment = t1 - t0): t1 itself at s = 1, so
// that a root at the segment's end is its exact end whatever t0 + segment rounds to. Every path
// that reports a root (the double pass, the float subdivision, a pending root) maps s this way.
inline double segmentPoint(double t0, double t1, double segment, double s) { return s >= 1 ? t1 : t0 + s * segment; }

struct PendingRoot {
  std::array<double, 10> coefficients;  // Bernstein, on the interval; one sign change
  double tolerance;                     // in the interval's local parameter
  double start, width;                  // the interval, in the segment's parameter s
  double t0, t1, segment;               // the segment, and t1 - t0
  // Set for a root from the float pass, else nullptr (and the rest unused): the patch, the
  // isovalue, the segment's ends in the cell's local coordinates, |d| and the certification's
  // half-width (in s) and bound on the rounding of a point value; and `coefficientMargin`, a
  // bound on the distance of `coefficients` from the exact polynomial's on the interval (the
  // float pass's E and the roundings since), which lets their own values certify the root first
  // (docs/root_finding.md, "Roots from the float pass"). Code that puts other coefficients in
  // (tests) must widen it: infinity trusts them with nothing.
  const std::array<float, 64>* patch;
  double iso;
  double u0[3], u1[3];
  double directionLength, halfWidth, valueBound, coefficientMargin;
  // The t of local parameter `local` of the interval, as firstCrossingInCell returns it.
  double rootAt(double local) const { return segmentPoint(t0, t1, segment, start + local * width); }
};
// An optional PendingRoot whose empty state writes only its flag (an empty std::optional's
// did too, but `return {}` of a search holding one zeroed all its bytes), filled in place.
class MaybePending {
 public:
  MaybePending() : engaged_(false) {}  // user-provided: value-initialisation does not zero root_
  explicit operator bool() const { return engaged_; }
  // Engages the value and returns it to be filled in place (its old contents stay until then).
  PendingRoot& emplace() {
    engaged_ = true;
    return root_;
  }
  // The value's storage, engaged or not: to fill parts of it before deciding to engage it.
  PendingRoot& slot() { return root_; }
  void reset() { engaged_ = false; }
  const PendingRoot& operator*() const { return root_; }
  const PendingRoot* operator->() const { return &root_; }

 private:
  PendingRoot root_;
  bool engaged_;
};
struct RootSearch {
  std::optional<double> root;  // the result, when nothing is pending
  MaybePending pending;        // else the interval to refine (the result is its root)
  // Declare it default-initialised (`RootSearch s;`), not `RootSearch s{}`: value-initialising
  // the aggregate zero-fills all 250 bytes first (a `rep stos` in every rejected cell visit).
  // Back to "no root" in place (the two flags).
  void clear() {
    root.reset();
    pending.reset();
  }
};
// A pending search may point at `bezier` (PendingRoot::patch): keep it alive until refined.
RootSearch beginFirstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin,
                                    const Vec3& o, const Vec3& d, double t0, double t1, double iso,
                                    RootStats& stats);
// The same, written into `out` (its previous contents replaced): the hot path's form, which fills
// the pending interval where the caller keeps it instead of copying its 250 bytes out.
void beginFirstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin, const Vec3& o,
                              const Vec3& d, double t0, double t1, double iso, RootStats& stats, RootSearch& out);
// roots[i] = the t that firstCrossingInCell returns for the search that left pending[i].
void refinePendingRoots(const PendingRoot* pending, std::size_t count, double* roots, RootStats& stats);
// The same for searches scattered in memory (a packet's lanes, each pending where it was found).
void refinePendingRoots(const PendingRoot* const* pending, std::size_t count, double* roots, RootStats& stats);
// A search's result: its root, or its pending interval refined alone (firstCrossingInCell is
// beginFirstCrossingInCell then this).
std::optional<double> finishFirstCrossing(const RootSearch& search, RootStats& stats);

// The segment of o + t d, t in [t0, t1], inside the cell box [cellOrigin, cellOrigin + 1]^3
// (clipToBox): the first step of firstCrossingInCellBox, for a caller that needs the entry t or
// fetches the patch only when the ray is still inside (the Embree callbacks).
inline bool clipToCell(const Vec3& o, const Vec3& d, const Vec3& cellOrigin, double& t0, double& t1) {
  return clipToBox(o, d, cellOrigin, cellOrigin + Vec3{1, 1, 1}, t0, t1);
}

// clipToCell for `count` <= 4 rays at once (a packet's lanes meeting one cell): lane l clips
// o[l] + t d[l], t in [t0[l], t1[l]]; bit l of the result says it meets the cell, and then
// t0[l], t1[l] are clipToCell's bits (the same IEEE operations per lane, in AVX2 where the float
// pass runs AVX2, else clipToCell itself; tested). Lanes outside the result keep unspecified t.
unsigned clipToCellLanes(const Vec3* o, const Vec3* d, int count, const Vec3& cellOrigin, double* t0, double* t1);

// clipToCell for the lanes of a 16-ray packet set in `lanes` (bit l: lane l), the rays stored by
// component (rays[c * 16 + l]: origin x, y, z, then direction x, y, z; TraceContext::laneRays),
// each clipped from [tnear[l], tfar[l]] (Embree's float packet fields). Bit l of the result: lane
// l meets the cell, and then t0[l], t1[l] are clipToCell's bits (the same IEEE operations, eight
// lanes a vector where the float pass runs AVX-512, else clipToCell itself; tested).
unsigned clipToCellLanes16(const double* rays, unsigned lanes, const Vec3& cellOrigin, const float* tnear,
                           const float* tfar, double* t0, double* t1);

// What an Embree callback and the DDA both do per cell, so their hits agree bit for bit: clip
// o + t d, t in [tmin, tmax], to the cell box (clipToCell), then firstCrossingInCell on the
// clipped segment.
std::optional<double> firstCrossingInCellBox(const std::array<float, 64>& bezier,
                                             const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                             double tmin, double tmax, double iso,
                                             RootStats& stats);

// --- Building blocks, exposed for tests and tools ---------------------------------------------

// The degree-9 Bernstein coefficients, on s in [0, 1] with t = t0 + s (t1 - t0), of
// patch(o + t d - cellOrigin) - iso.
std::array<double, 10> bernsteinAlongSegment(const std::array<float, 64>& bezier,
                                             const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                                             double t0, double t1, double iso);

// The per-axis blossom matrices of the segment t in [t0, t1] (local coordinates
// o + t d - cellOrigin), which both the float and the double pass contract.
SegmentBlossoms segmentBlossoms(const Vec3& cellOrigin, const Vec3& o, const Vec3& d, double t0,
                                double t1);

// The control net of (patch - iso) restricted to the sub-box [lo, hi] of the cell's local
// coordinates (each axis reparametrised to [0, 1] by blossoming), in the layout of the patch.
void subBoxControlNet(const std::array<float, 64>& bezier, double iso, const Vec3& lo,
                      const Vec3& hi, double out[64]);

namespace detail {
// firstCrossingInCell without the float first pass (float_reject.h): the double path alone, for
// tests that prove the float pass changes nothing, and benchmarks.
std::optional<double> firstCrossingInCellDoubleOnly(const std::array<float, 64>& bezier,
                                                    const Vec3& cellOrigin, const Vec3& o,
                                                    const Vec3& d, double t0, double t1,
                                                    double iso, RootStats& stats);
}  // namespace detail

}  // namespace isospline
