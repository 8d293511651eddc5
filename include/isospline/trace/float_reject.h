// The float first pass of the per-cell root finder: the degree-9 Bernstein coefficients of
// (patch - iso) along a segment, computed in float (8 lanes under AVX2, 4 under SSE2), with a
// rigorous forward error bound against the double pass. When every float coefficient clears the
// bound with one strict sign, the double pass's coefficients provably have that sign too, so
// firstCrossingInCell returns nullopt without running it (its result is unchanged, bit for bit);
// when they clear it with exactly one change of sign, the segment holds exactly one root, which
// root_find.cpp refines from them and certifies in double. The bound and the argument are in
// docs/root_finding.md ("Float first pass", "Roots from the float pass").
#pragma once

#include <array>

namespace isospline {

// The three axes' blossom matrices of a segment, m[axis][a][j] = B_a[u0^(3-j), u1^j]
// (docs/root_finding.md, step 2), computed in double. The float pass rounds them to float, so
// both passes evaluate the same segment.
struct SegmentBlossoms {
  double m[3][4][4];
};

// What the float pass proves about the degree-9 coefficients of (patch - iso) on the segment: its
// bound covers their distance from the double pass's coefficients and from the exact ones alike,
// so a float coefficient that clears the bound has the sign of both.
struct FloatPassProof {
  enum class Kind {
    Nothing,  // some coefficient within the bound of 0, or NaN; or input outside what the bound is
              // derived for (NaN, infinite or huge values, segments far outside the cell: blossom
              // column sums > 2)
    NoRoot,   // every coefficient of one strict sign: no root on the segment
    OneRoot,  // every coefficient clears the bound and the signs change exactly once: by
              // Descartes' rule exactly one root, a simple one, strictly inside (0, 1)
    SeveralChanges,  // every coefficient clears the bound, and the signs change more than once:
                     // the root finder subdivides the float coefficients (root_find.cpp)
  };
  Kind kind = Kind::Nothing;
  // OneRoot and SeveralChanges: an upper bound on max |P - iso| over the control points in exact
  // arithmetic, and the bound E on the distance of each float coefficient over C(9, m) from the
  // exact coefficient (and from the double pass's).
  double maxDifference = 0;
  double coefficientBound = 0;
};
// For OneRoot and SeveralChanges, `coefficients` receives the float coefficients over C(9, m),
// a polynomial whose coefficients lie within the bound of the exact ones (plus the rounding of the
// division, done as a product by the rounded reciprocal: 2^-52 of each); it is left alone
// otherwise. (An output rather than a member: the caller passes the pending interval's own array,
// so the ten doubles are written where they are used, not copied there.)
FloatPassProof floatPassProof(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                              double iso, std::array<double, 10>& coefficients);

// The instruction set the float pass (and the double contraction) run with: the best the CPU has,
// chosen once at start-up (__builtin_cpu_supports), or the one ISOSPLINE_ROOT_ISA names in the
// environment (scalar, sse2, avx2, avx512; for comparisons). Scalar is plain loops (any CPU; the
// reference order of operations), Sse2 the x86-64 baseline, Avx2 8 float / 4 double lanes, Avx512
// the float pass's kernel in 16 float lanes (AVX-512 F, DQ and VL) and every other path as Avx2.
// The double contraction has a baseline and an AVX2 build: Scalar and Sse2 both run the baseline
// one.
enum class SimdIsa { Scalar, Sse2, Avx2, Avx512 };
const char* simdIsaName(SimdIsa isa);
// Whether `isa` runs the AVX2 code of the paths that have no AVX-512 build of their own.
constexpr bool runsAvx2Paths(SimdIsa isa) { return isa == SimdIsa::Avx2 || isa == SimdIsa::Avx512; }
SimdIsa floatPassIsa();

namespace detail {
// Tests and benchmarks: run the float pass and the double contraction with `isa` from now on; false
// (and no change) when the CPU lacks it. Not thread-safe: call it before work starts.
bool setFloatPassIsa(SimdIsa isa);

// What the float pass computed, for tests: the coefficients scaled by C(9, m) (the pass never
// divides), the bound on their distance from the double pass's (scaled alike), and whether the
// bound is valid at all (finite, moderate input).
struct FloatPassResult {
  std::array<float, 10> scaledCoeffs{};
  std::array<double, 10> scaledBound{};
  bool boundValid = false;
};
FloatPassResult floatPass(const std::array<float, 64>& bezier, const SegmentBlossoms& blossoms,
                          double iso);
}  // namespace detail

}  // namespace isospline
