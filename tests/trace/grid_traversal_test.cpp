// The reference traversals (dda, march) on fields whose crossings are known in closed form:
// separable quadratics f = k0 + sum_a lin_a (x_a - c_a) + quad_a (x_a - c_a)^2, which the tricubic
// cell patches represent exactly (a quadric sphere, planes, a thin slab).
#include "isospline/trace/grid_traversal.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "isospline/field/cell_bounds.h"
#include "isospline/volume/generators.h"
#include "isospline/field/spline_field.h"

namespace isospline::test {

namespace {

class QuadraticField final : public CellField {
 public:
  QuadraticField(Dims cells, double k0, Vec3 lin, Vec3 quad, Vec3 centre)
      : cells_(cells), k0_(k0), lin_(lin), quad_(quad), centre_(centre) {}
  Dims cellDims() const override { return cells_; }
  std::array<float, 64> cellBezier(int64_t i, int64_t j, int64_t k) const override {
    // Per axis, with x = cell + u and e = cell - c: quad u^2 + (lin + 2 quad e) u + lin e + quad
    // e^2, to Bezier by b = [m0, m0 + m1/3, m0 + 2 m1/3 + m2/3, m0 + m1 + m2]; the patch is k0 plus
    // the three axis cubics (the Bernstein basis sums to 1).
    std::array<std::array<double, 4>, 3> axis;
    const double cell[3] = {double(i), double(j), double(k)};
    for (int a = 0; a < 3; ++a) {
      const double e = cell[a] - centre_[a];
      const double m0 = lin_[a] * e + quad_[a] * e * e, m1 = lin_[a] + 2 * quad_[a] * e,
                   m2 = quad_[a];
      axis[a] = {m0, m0 + m1 / 3, m0 + 2 * m1 / 3 + m2 / 3, m0 + m1 + m2};
    }
    std::array<float, 64> p;
    for (int c = 0; c < 4; ++c)
      for (int b = 0; b < 4; ++b)
        for (int a = 0; a < 4; ++a)
          p[a + 4 * (b + 4 * c)] = float(k0_ + axis[0][a] + axis[1][b] + axis[2][c]);
    return p;
  }
  double value(const Vec3& p) const override {
    double f = k0_;
    for (int a = 0; a < 3; ++a) {
      const double e = p[a] - centre_[a];
      f += lin_[a] * e + quad_[a] * e * e;
    }
    return f;
  }

 private:
  Dims cells_;
  double k0_;
  Vec3 lin_, quad_, centre_;
};

// (R^2 - |p - c|^2) / (2R): positive inside, ~ the signed distance near the sphere.
QuadraticField sphereField(Dims cells, Vec3 centre, double radius) {
  const double s = 1 / (2 * radius);
  return QuadraticField(cells, radius * radius * s, {0, 0, 0}, {-s, -s, -s}, centre);
}

// Smallest t >= tmin with |o + t d - c| = R, by the quadratic formula.
std::optional<double> exactSphereHit(const Vec3& o, const Vec3& d, const Vec3& c, double radius,
                                     double tmin) {
  const Vec3 oc = o - c;
  const double a = dot(d, d), b = 2 * dot(oc, d), cc = dot(oc, oc) - radius * radius;
  const double disc = b * b - 4 * a * cc;
  if (disc < 0) return std::nullopt;
  const double root = std::sqrt(disc);
  for (double t : {(-b - root) / (2 * a), (-b + root) / (2 * a)})
    if (t >= tmin) return t;
  return std::nullopt;
}

// The Embree path's semantics without Embree: every active cell, clipped and root-found, min t.
std::optional<double> bruteForce(const CellField& field, const ActiveCellMask& mask, const Vec3& o,
                                 const Vec3& d, double tmin, double tmax) {
  std::optional<double> best;
  RootStats stats;
  const Dims n = field.cellDims();
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i) {
        if (!mask.active(i, j, k)) continue;
        auto t =
            firstCrossingInCellBox(field.cellBezier(i, j, k), {double(i), double(j), double(k)}, o,
                                   d, tmin, best ? *best : tmax, mask.iso(), stats);
        if (t && (!best || *t < *best)) best = t;
      }
  return best;
}

const double kTol = kRootToleranceVoxel;
// Control points are float: a patch value is off by up to ~1e-7 relative, i.e. ~1e-6 voxel here.
const double kFloatSlack = 2e-6;

}  // namespace

TEST_CASE("ActiveCellMask: the cells whose Bezier range contains the isovalue",
          "[grid_traversal]") {
  const QuadraticField ramp({6, 5, 4}, 0, {1, 0, 0}, {0, 0, 0}, {0, 0, 0});  // f = x
  const auto inside = ActiveCellMask::fromPatches(ramp, 3.5);
  CHECK(inside.activeCount() == 5 * 4);
  CHECK(inside.active(3, 2, 1));
  CHECK_FALSE(inside.active(2, 2, 1));
  // An isovalue on a face belongs to both cells sharing it (closed ranges).
  CHECK(ActiveCellMask::fromPatches(ramp, 4.0).activeCount() == 2 * 5 * 4);
  CHECK(ActiveCellMask::fromPatches(ramp, 7.0).activeCount() == 0);
  const ActiveCellMask fromIds({6, 5, 4}, {0, 7, 7, 119, 1000}, 0.0);
  CHECK(fromIds.activeCount() == 3);  // duplicates and out-of-range ids ignored
  CHECK(fromIds.active(1, 1, 0));
  CHECK(fromIds.active(5, 4, 3));
}

TEST_CASE("dda and march hit a quadric sphere at the exact ray-sphere t", "[grid_traversal]") {
  const Vec3 centre{8.3, 7.9, 8.1};
  const double radius = 5.2;
  const auto field = sphereField({16, 16, 16}, centre, radius);
  const auto mask = ActiveCellMask::fromPatches(field, 0.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1, 1);
  int hits = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 o = centre + 14.0 * normalize(Vec3{uni(rng), uni(rng), uni(rng)});
    const Vec3 target = centre + 6.0 * Vec3{uni(rng), uni(rng), uni(rng)};
    const Vec3 d = normalize(target - o);
    CAPTURE(trial, o.x, o.y, o.z, d.x, d.y, d.z);
    const auto exact = exactSphereHit(o, d, centre, radius, 0);
    TraversalStats stats;
    const auto dda = intersectDda(field, mask, o, d, 0, 100, stats);
    const auto march = intersectMarch(field, 0.0, o, d, 0, 100, stats);
    REQUIRE(dda.has_value() == exact.has_value());
    if (!exact) continue;
    ++hits;
    CHECK(dda->t == Approx(*exact).epsilon(0).margin(kTol + kFloatSlack));
    CHECK(length(dda->point - (o + dda->t * d)) == Approx(0).epsilon(0).margin(1e-12));
    for (int a = 0; a < 3; ++a) {
      CHECK(dda->point[a] >= double(dda->cell[a]) - 1e-9);
      CHECK(dda->point[a] <= double(dda->cell[a] + 1) + 1e-9);
    }
    // Glancing rays may dip inside for less than a step; march then misses, by design.
    if (march) CHECK(march->t == Approx(*exact).epsilon(0).margin(0.5 / 1024 + kFloatSlack));
    CHECK(occludedDda(field, mask, o, d, 0, *exact + 0.01, stats));
    CHECK_FALSE(occludedDda(field, mask, o, d, 0, *exact - 0.01, stats));
  }
  CHECK(hits > 100);
}

TEST_CASE("dda agrees with testing every active cell (the Embree path's semantics)",
          "[grid_traversal]") {
  // A surface crossing the grid many times: the sphere plus a tilted plane family.
  const QuadraticField field({12, 10, 9}, 0.3, {0.4, -0.3, 0.2}, {0.05, -0.08, 0.06},
                             {5.5, 4.2, 4.7});
  const auto mask = ActiveCellMask::fromPatches(field, 0.0);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(0, 1);
  for (int trial = 0; trial < 150; ++trial) {
    Vec3 o{uni(rng) * 12, uni(rng) * 10, uni(rng) * 9};
    Vec3 d = normalize(Vec3{uni(rng) - 0.5, uni(rng) - 0.5, uni(rng) - 0.5});
    if (trial % 3 == 0) {  // on a face plane: a zero component at an integer coordinate
      o.y = std::floor(o.y);
      d.y = 0;
    }
    if (trial % 5 == 0) {  // on an edge
      o.z = std::floor(o.z);
      d.z = 0;
      o.x = std::floor(o.x);
      d.x = 0;
      if (d == Vec3{0, 0, 0}) d.y = 1;
    }
    CAPTURE(trial, o.x, o.y, o.z, d.x, d.y, d.z);
    TraversalStats stats;
    const auto dda = intersectDda(field, mask, o, d, -30, 30, stats);
    const auto brute = bruteForce(field, mask, o, d, -30, 30);
    REQUIRE(dda.has_value() == brute.has_value());
    if (dda) CHECK(dda->t == Approx(*brute).epsilon(0).margin(2 * kTol));
  }
}

TEST_CASE("rays along cell faces, edges and through corners: no holes", "[grid_traversal]") {
  const Vec3 centre{8, 8, 8};  // the sphere's centre on a grid node
  const double radius = 4.5;
  const auto field = sphereField({16, 16, 16}, centre, radius);
  const auto mask = ActiveCellMask::fromPatches(field, 0.0);
  struct Case {
    const char* name;
    Vec3 o, d;
  };
  const Case cases[] = {
      {"along the face y = 8", {-1, 8, 9.3}, {1, 0, 0}},
      {"along the face z = 6, oblique in it", {-1, 6.7, 6}, normalize(Vec3{1, 0.2, 0})},
      {"along the edge y = 8, z = 8 (through the centre)", {-1, 8, 8}, {1, 0, 0}},
      {"along the edge x = 5, z = 9", {5, -1, 9}, {0, 1, 0}},
      {"through grid corners on the diagonal", {0, 0, 0}, normalize(Vec3{1, 1, 1})},
      {"through corners in a face plane", {0, 2, 8}, normalize(Vec3{1, 1, 0})},
      {"on the grid's boundary face x = 0, missing the sphere", {0, -1, 8}, {0, 1, 0}},
  };
  for (const Case& c : cases) {
    SECTION(c.name) {
      TraversalStats stats;
      const auto exact = exactSphereHit(c.o, c.d, centre, radius, 0);
      const auto hit = intersectDda(field, mask, c.o, c.d, 0, 100, stats);
      REQUIRE(hit.has_value() == exact.has_value());
      if (!exact) return;
      CHECK(hit->t == Approx(*exact).epsilon(0).margin(kTol + kFloatSlack));
      // Perturbed off the face / edge / corner line, to either side: the same surface.
      for (const Vec3 delta :
           {Vec3{1e-9, 1e-9, 1e-9}, Vec3{-1e-9, -1e-9, -1e-9}, Vec3{1e-9, -1e-9, 0}}) {
        const auto moved = intersectDda(field, mask, c.o + delta, c.d, 0, 100, stats);
        REQUIRE(moved);
        CHECK(moved->t == Approx(hit->t).epsilon(0).margin(2 * kTol));
      }
    }
  }
}

TEST_CASE("two crossings a tenth of a voxel apart in one cell: dda finds them, march misses",
          "[grid_traversal]") {
  // f = 12 (x - 5.3)^2, iso 0.03: crossings at x = 5.25 and 5.35, inside cell 5. Marching from
  // x = 0 samples x = 5.0 and 5.5, both above the isovalue.
  const QuadraticField slab({10, 6, 6}, 0, {0, 0, 0}, {12, 0, 0}, {5.3, 0, 0});
  const double iso = 0.03;
  const auto mask = ActiveCellMask::fromPatches(slab, iso);
  const Vec3 o{0, 2.5, 3.5}, d{1, 0, 0};
  TraversalStats stats;
  const auto first = intersectDda(slab, mask, o, d, 0, 100, stats);
  REQUIRE(first);
  CHECK(first->t == Approx(5.25).epsilon(0).margin(kTol + kFloatSlack));
  CHECK(first->cell == std::array<int64_t, 3>{5, 2, 3});
  const auto second = intersectDda(slab, mask, o, d, first->t + 2 * kTol, 100, stats);
  REQUIRE(second);
  CHECK(second->t == Approx(5.35).epsilon(0).margin(kTol + kFloatSlack));
  CHECK_FALSE(intersectMarch(slab, iso, o, d, 0, 100, stats));
  CHECK_FALSE(intersectMarch(slab, mask, o, d, 0, 100, stats));
  // An oblique ray, and a pair 1e-4 voxel apart (12 (5e-5)^2 = 3e-8): dda still separates them.
  const Vec3 dOblique = normalize(Vec3{1, 0.1, 0.05});
  const auto obliqueFirst = intersectDda(slab, mask, o, dOblique, 0, 100, stats);
  REQUIRE(obliqueFirst);
  CHECK(obliqueFirst->t == Approx(5.25 / dOblique.x).epsilon(0).margin(kTol + kFloatSlack));
  const auto closeMask = ActiveCellMask::fromPatches(slab, 3e-8);
  const auto a = intersectDda(slab, closeMask, o, d, 0, 100, stats);
  REQUIRE(a);
  CHECK(a->t == Approx(5.3 - 5e-5).epsilon(0).margin(kTol));
  const auto b = intersectDda(slab, closeMask, o, d, a->t + 2 * kTol, 100, stats);
  REQUIRE(b);
  CHECK(b->t == Approx(5.3 + 5e-5).epsilon(0).margin(kTol));
  CHECK_FALSE(intersectMarch(slab, 3e-8, o, d, 0, 100, stats));
}

TEST_CASE("march: a plane hit to within 10 bisections of half a voxel", "[grid_traversal]") {
  const QuadraticField ramp({8, 8, 8}, 0, {1, 0.5, 0}, {0, 0, 0}, {0, 0, 0});  // f = x + y / 2
  const Vec3 o{0.1, 1.3, 4.2}, d = normalize(Vec3{1, 0.2, 0.3});
  const double iso = 4.4;
  const double exact = (iso - o.x - 0.5 * o.y) / (d.x + 0.5 * d.y);
  TraversalStats stats;
  const auto hit = intersectMarch(ramp, iso, o, d, 0, 100, stats);
  REQUIRE(hit);
  CHECK(hit->t == Approx(exact).epsilon(0).margin(0.5 / 1024));
  CHECK(occludedMarch(ramp, iso, o, d, 0, exact + 0.6, stats));
  CHECK_FALSE(occludedMarch(ramp, iso, o, d, 0, exact - 0.6, stats));
}

TEST_CASE("degenerate rays: no hit, no hang", "[grid_traversal]") {
  const auto field = sphereField({8, 8, 8}, {4, 4, 4}, 2.5);
  const auto mask = ActiveCellMask::fromPatches(field, 0.0);
  const double nan = std::nan("");
  TraversalStats stats;
  CHECK_FALSE(intersectDda(field, mask, {-1, 4, 4}, {0, 0, 0}, 0, 100, stats));
  CHECK_FALSE(intersectDda(field, mask, {nan, 4, 4}, {1, 0, 0}, 0, 100, stats));
  CHECK_FALSE(intersectDda(field, mask, {-1, 4, 4}, {1, 0, 0}, 10, 0, stats));
  CHECK_FALSE(intersectDda(field, mask, {-1, 40, 4}, {1, 0, 0}, 0, 100, stats));
  CHECK_FALSE(intersectMarch(field, 0.0, {-1, 4, 4}, {0, 0, 0}, 0, 100, stats));
  CHECK_FALSE(intersectMarch(field, nan, {-1, 4, 4}, {1, 0, 0}, 0, 100, stats));
  // A mask built for other dims is refused rather than read out of bounds.
  const auto otherMask = ActiveCellMask::fromPatches(sphereField({4, 4, 4}, {2, 2, 2}, 1), 0.0);
  CHECK_FALSE(intersectDda(field, otherMask, {-1, 4, 4}, {1, 0, 0}, 0, 100, stats));
  // An infinite range is fine: the grid clip bounds the walk.
  CHECK(intersectDda(field, mask, {-1, 4, 4}, {1, 0, 0}, 0, HUGE_VAL, stats));
  CHECK(intersectMarch(field, 0.0, {-1, 4, 4}, {1, 0, 0}, 0, HUGE_VAL, stats));
}

namespace {

// The generated sphere R - r (R = 0.6 on [-1,1]^3) at N^3, interpolation spline, in index space.
struct SplineSphere {
  static constexpr int64_t kSize = 48;
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<SplineField> field;
  Vec3 centre{23.5, 23.5, 23.5};          // index of world (0,0,0): (N-1)/2
  double radius = 0.6 * (kSize - 1) / 2;  // 14.1 voxels

  SplineSphere() {
    GeneratorOptions options;
    options.kind = "sphere";
    options.size = kSize;
    options.radius = 0.6;
    volume = std::make_shared<const Volume>(generateVolume(options));
    field = std::make_unique<SplineField>(volume, Reconstruction::BSplineInterp);
  }
};

// The interpolation spline's error for a smooth f is about (5/384) h^4 max|f''''| per axis
// (de Boor); for R - r, |f''''| <~ 15 / r^3 = 5e-3 at r = 14.1 voxels, h = 1 voxel: about 7e-5 per
// axis, 2e-4 in all. The surface of value error e moves by e / |grad f| = e (|grad| = 1).
constexpr double kSplineSphereError = 5e-4;  // 2.5x the estimate

}  // namespace

TEST_CASE("dda on the interpolated sphere R - r: hits at the exact ray-sphere t",
          "[grid_traversal][spline]") {
  const SplineSphere sphere;
  const SplineCellField cells(*sphere.field);
  const CellBounds bounds(*sphere.field);
  const ActiveCellMask mask(bounds, 0.0);
  REQUIRE(mask.activeCount() > 0);
  // The quantised CellBounds ranges are wider, never narrower, than the exact Bezier ranges.
  const auto exactMask = ActiveCellMask::fromPatches(cells, 0.0);
  CHECK(mask.activeCount() >= exactMask.activeCount());
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> uni(-1, 1);
  int hits = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Vec3 o = sphere.centre + 40.0 * normalize(Vec3{uni(rng), uni(rng), uni(rng)});
    const Vec3 target = sphere.centre + 16.0 * Vec3{uni(rng), uni(rng), uni(rng)};
    const Vec3 d = normalize(target - o);
    CAPTURE(trial, o.x, o.y, o.z, d.x, d.y, d.z);
    const auto exact = exactSphereHit(o, d, sphere.centre, sphere.radius, 0);
    // Rays grazing within the spline error of the sphere may go either way.
    const Vec3 closest = o + dot(sphere.centre - o, d) * d;
    if (std::abs(length(closest - sphere.centre) - sphere.radius) < 0.05) continue;
    TraversalStats stats;
    const auto dda = intersectDda(cells, mask, o, d, 0, 200, stats);
    REQUIRE(dda.has_value() == exact.has_value());
    if (!exact) continue;
    ++hits;
    CHECK(dda->t == Approx(*exact).epsilon(0).margin(kSplineSphereError));
    CHECK(sphere.field->value(dda->point) == Approx(0).epsilon(0).margin(2 * kTol));
    // Same cells, same segments: the mask from the exact ranges gives the same hit.
    TraversalStats other;
    const auto exactHit = intersectDda(cells, exactMask, o, d, 0, 200, other);
    REQUIRE(exactHit);
    CHECK(exactHit->t == dda->t);
    const auto march = intersectMarch(cells, 0.0, o, d, 0, 200, stats);
    REQUIRE(march);
    CHECK(march->t == Approx(dda->t).epsilon(0).margin(0.5 / 1024 + kTol));
    // The mask's signs replace evaluations in inactive cells: the same samples, the same hit.
    TraversalStats masked;
    const auto marchMasked = intersectMarch(cells, mask, o, d, 0, 200, masked);
    REQUIRE(marchMasked);
    CHECK(marchMasked->t == march->t);
    CHECK(masked.samplesSkipped > masked.samples);
  }
  CHECK(hits > 20);
}

TEST_CASE("dda on the interpolated sphere: rays along grid edges and faces have no holes",
          "[grid_traversal][spline]") {
  const SplineSphere sphere;
  const SplineCellField cells(*sphere.field);
  const ActiveCellMask mask(CellBounds(*sphere.field), 0.0);
  // Along the grid line y = 23, z = 24 (an edge shared by four cells), in the face plane z = 20,
  // and along the diagonal through grid nodes.
  const std::pair<Vec3, Vec3> rays[] = {{{-5, 23, 24}, {1, 0, 0}},
                                        {{23, -5, 20}, normalize(Vec3{0.3, 1, 0})},
                                        {{0, 0, 0}, normalize(Vec3{1, 1, 1})}};
  for (const auto& [o, d] : rays) {
    CAPTURE(o.x, o.y, o.z);
    TraversalStats stats;
    const auto exact = exactSphereHit(o, d, sphere.centre, sphere.radius, 0);
    REQUIRE(exact);
    const auto hit = intersectDda(cells, mask, o, d, 0, 200, stats);
    REQUIRE(hit);
    CHECK(hit->t == Approx(*exact).epsilon(0).margin(kSplineSphereError));
    for (const Vec3 delta :
         {Vec3{1e-9, 1e-9, 1e-9}, Vec3{-1e-9, -1e-9, -1e-9}, Vec3{-1e-9, 1e-9, -1e-9}}) {
      const auto moved = intersectDda(cells, mask, o + delta, d, 0, 200, stats);
      REQUIRE(moved);
      CHECK(moved->t == Approx(hit->t).epsilon(0).margin(2 * kTol));
    }
  }
}

TEST_CASE("dda equals testing every active cell, on Marschner-Lobb 40^3",
          "[grid_traversal][spline]") {
  GeneratorOptions options;
  options.size = 40;
  const auto volume = std::make_shared<const Volume>(generateVolume(options));
  const SplineField field(volume, Reconstruction::BSplineInterp);
  const SplineCellField cells(field);
  const CellBounds bounds(field);
  const double iso = 0.5;
  const ActiveCellMask mask(bounds, iso);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-1, 1);
  const Vec3 centre{19.5, 19.5, 19.5};
  int hits = 0;
  for (int trial = 0; trial < 40; ++trial) {
    Vec3 o = centre + 50.0 * normalize(Vec3{uni(rng), uni(rng), uni(rng)});
    Vec3 d = normalize(centre + 15.0 * Vec3{uni(rng), uni(rng), uni(rng)} - o);
    if (trial % 4 == 0) {  // in a face plane
      o.z = std::round(centre.z + 10 * uni(rng));
      d.z = 0;
      d = normalize(d);
    }
    CAPTURE(trial);
    // The Embree path's semantics: every active cell, clipped and root-found, the smallest root.
    const std::optional<double> brute = bruteForce(cells, mask, o, d, 0, 500);
    TraversalStats stats;
    const auto dda = intersectDda(cells, mask, o, d, 0, 500, stats);
    REQUIRE(dda.has_value() == brute.has_value());
    if (!dda) continue;
    ++hits;
    CHECK(dda->t == Approx(*brute).epsilon(0).margin(2 * kTol));
    CHECK(stats.cellsTested < 200);  // the DDA tests the cells along the ray, not all of them
    // March with and without the mask's signs: identical (both may miss what dda finds).
    TraversalStats plain, masked;
    const auto marchPlain = intersectMarch(cells, iso, o, d, 0, 500, plain);
    const auto marchMasked = intersectMarch(cells, mask, o, d, 0, 500, masked);
    REQUIRE(marchPlain.has_value() == marchMasked.has_value());
    if (marchPlain) CHECK(marchPlain->t == marchMasked->t);
    CHECK(masked.samples <= plain.samples);
  }
  CHECK(hits > 20);
}

}  // namespace isospline::test
