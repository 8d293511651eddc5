// IsoGeometry through Embree itself: the clipped cell boxes must not lose a hit (Embree's closest
// hit equals a brute-force loop over every Bezier-active cell), and the callbacks, written for any
// packet width, must give the single-ray answers in 4-, 8- and 16-wide packets, with inactive lanes
// left untouched, for intersect and occluded alike.
#include <catch2/catch.hpp>

#include <bit>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "isospline/field/cell_bounds.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/volume/generators.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/root_find.h"
#include "isospline/field/spline_field.h"

namespace isospline::test {

namespace {

constexpr float kInfF = std::numeric_limits<float>::infinity();

struct TestRay {
  Vec3 o, d;
};

// Rays from a sphere around the index box towards random points inside it (index space), with
// the direction's components rounded to float so Embree and the reference see the same ray.
std::vector<TestRay> randomRays(const Dims& n, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Vec3 centre{0.5 * (n[0] - 1), 0.5 * (n[1] - 1), 0.5 * (n[2] - 1)};
  const double radius = 1.2 * length(centre);
  std::vector<TestRay> rays;
  for (int r = 0; r < count; ++r) {
    const double z = 2 * unit(rng) - 1, phi = 2 * M_PI * unit(rng), s = std::sqrt(1 - z * z);
    const Vec3 o = centre + Vec3{s * std::cos(phi), s * std::sin(phi), z} * radius;
    const Vec3 target{unit(rng) * (n[0] - 1), unit(rng) * (n[1] - 1), unit(rng) * (n[2] - 1)};
    const Vec3 d = target - o;
    rays.push_back({Vec3{float(o.x), float(o.y), float(o.z)}, Vec3{float(d.x), float(d.y), float(d.z)}});
  }
  return rays;
}

struct Fixture {
  EmbreeDevice device;
  std::unique_ptr<SplineField> field;
  std::unique_ptr<CellBounds> bounds;
  std::vector<uint32_t> candidates;
  std::unique_ptr<IsoGeometry> geometry;
  EmbreeScene scene;
  mutable uint64_t shellRejects = 0;  // over every single() call

  explicit Fixture(double iso, bool grouped = true, int clipRounds = 1) {
    GeneratorOptions g;
    g.kind = "marschner-lobb";
    g.size = 24;
    field = std::make_unique<SplineField>(std::make_shared<Volume>(generateVolume(g)),
                                          Reconstruction::BSplineInterp);
    bounds = std::make_unique<CellBounds>(*field);
    std::vector<uint32_t> starts;
    candidates = bounds->activeCellsByMacrocell(iso, starts);
    geometry = std::make_unique<IsoGeometry>(device.get(), *field, *bounds, iso, candidates, starts, grouped, clipRounds);
    scene = EmbreeScene(device, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_COMPACT));
    geometry->attachTo(scene.get());
    rtcCommitScene(scene.get());
    device.check("test scene");
  }

  // The closest root over every candidate cell, by the DDA's per-cell code: no BVH, no boxes.
  double bruteForce(const TestRay& ray) const {
    double best = std::numeric_limits<double>::infinity();
    RootStats stats;
    for (uint32_t id : candidates) {
      const auto c = bounds->cellIndex(id);
      const Vec3 lo{double(c[0]), double(c[1]), double(c[2])};
      const auto root = firstCrossingInCellBox(field->cellBezier(c[0], c[1], c[2]), lo, ray.o, ray.d, 0.0,
                                               best, geometry->iso(), stats);
      if (root && *root < best) best = *root;
    }
    return best;
  }

  float single(const TestRay& ray, unsigned* primId = nullptr) const {
    TraceCounters counters;
    TraceContext context;
    initTraceContext(context, counters);
    RTCRayHit rh{};
    rh.ray.org_x = float(ray.o.x), rh.ray.org_y = float(ray.o.y), rh.ray.org_z = float(ray.o.z);
    rh.ray.dir_x = float(ray.d.x), rh.ray.dir_y = float(ray.d.y), rh.ray.dir_z = float(ray.d.z);
    rh.ray.tnear = 0, rh.ray.tfar = kInfF, rh.ray.mask = ~0u;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene.get(), &context.embree, &rh);
    shellRejects += counters.shellRejects;
    if (primId) *primId = rh.hit.primID;
    return rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? kInfF : rh.ray.tfar;
  }
};

// Two roots of the same ray agree within the root finder's tolerance (cells visited in another
// order may clip the segment at another tfar: the same root, maybe not the same last bits).
bool sameRoot(double a, double b, const TestRay& ray) {
  return std::abs(a - b) <= 2 * kRootToleranceVoxel / length(ray.d) + 1e-6 * std::abs(b);
}

// One packet of width N over rays [first, first + N): lanes with (lane % 3 == 2) are inactive.
template <int N, typename RayHitN, typename RayN>
void checkPacket(const Fixture& f, const std::vector<TestRay>& rays, const std::vector<float>& singleT,
                 std::size_t first, void (*intersect)(const int*, RTCScene, RTCIntersectContext*, RayHitN*),
                 void (*occluded)(const int*, RTCScene, RTCIntersectContext*, RayN*)) {
  alignas(64) int valid[N];
  alignas(64) RayHitN rh{};
  alignas(64) RayN shadow{};
  constexpr float kUntouched = 12345.0f;
  for (int i = 0; i < N; ++i) {
    const TestRay& r = rays[first + i];
    valid[i] = i % 3 == 2 ? 0 : -1;
    rh.ray.org_x[i] = shadow.org_x[i] = float(r.o.x);
    rh.ray.org_y[i] = shadow.org_y[i] = float(r.o.y);
    rh.ray.org_z[i] = shadow.org_z[i] = float(r.o.z);
    rh.ray.dir_x[i] = shadow.dir_x[i] = float(r.d.x);
    rh.ray.dir_y[i] = shadow.dir_y[i] = float(r.d.y);
    rh.ray.dir_z[i] = shadow.dir_z[i] = float(r.d.z);
    rh.ray.tnear[i] = shadow.tnear[i] = 0;
    rh.ray.tfar[i] = valid[i] ? kInfF : kUntouched;
    rh.ray.mask[i] = shadow.mask[i] = ~0u;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    // Occlusion up to just before the single-ray hit (not occluded), or to infinity on a miss.
    shadow.tfar[i] = valid[i] ? (std::isinf(singleT[first + i]) ? kInfF : 0.999f * singleT[first + i]) : kUntouched;
  }
  TraceCounters counters;
  TraceContext context;
  initTraceContext(context, counters);
  intersect(valid, f.scene.get(), &context.embree, &rh);
  TraceContext context2;
  initTraceContext(context2, counters);
  occluded(valid, f.scene.get(), &context2.embree, &shadow);
  for (int i = 0; i < N; ++i) {
    CAPTURE(N, first + i);
    if (!valid[i]) {
      CHECK(rh.ray.tfar[i] == kUntouched);
      CHECK(rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID);
      CHECK(shadow.tfar[i] == kUntouched);
      continue;
    }
    const bool hit = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    CHECK(hit == !std::isinf(singleT[first + i]));
    if (hit) CHECK(sameRoot(rh.ray.tfar[i], singleT[first + i], rays[first + i]));
    CHECK(shadow.tfar[i] >= 0);  // nothing before the first hit
  }
  // With the full segment, occlusion is exactly "has a hit".
  for (int i = 0; i < N; ++i)
    if (valid[i]) shadow.tfar[i] = kInfF;
  TraceContext context3;
  initTraceContext(context3, counters);
  occluded(valid, f.scene.get(), &context3.embree, &shadow);
  for (int i = 0; i < N; ++i)
    if (valid[i]) {
      CAPTURE(N, first + i);
      CHECK((shadow.tfar[i] < 0) == !std::isinf(singleT[first + i]));
    }
}

}  // namespace

TEST_CASE("Clipped cell boxes lose no hit: Embree's closest root equals a loop over every cell", "[iso_geometry]") {
  for (const int rounds : {1, 3})
  for (const bool grouped : {true, false})
  for (double iso : {0.5, 0.2}) {
    const Fixture f(iso, grouped, rounds);
    CAPTURE(rounds, grouped, iso, f.candidates.size(), f.geometry->primitiveCount());
    REQUIRE(f.geometry->primitiveCount() > 100);
    CHECK(f.geometry->primitiveCount() <= f.candidates.size());
    // Groups of cells are Embree's primitives: fewer of them than cells.
    if (grouped) {
      CHECK(f.geometry->groupCount() < f.geometry->primitiveCount());
      CHECK(f.geometry->groupCount() * IsoGeometry::kGroupSize >= f.geometry->primitiveCount());
    } else {
      CHECK(f.geometry->groupCount() == f.geometry->primitiveCount());
    }
    const auto rays = randomRays(f.field->dims(), 400, 7);
    int hits = 0;
    for (std::size_t r = 0; r < rays.size(); ++r) {
      const double reference = f.bruteForce(rays[r]);
      unsigned primId = 0;
      const float t = f.single(rays[r], &primId);
      CAPTURE(r, reference, t);
      CHECK(std::isinf(t) == std::isinf(reference));
      if (!std::isinf(reference)) {
        ++hits;
        CHECK(sameRoot(t, reference, rays[r]));
        // The hit names the cell (not the run) that holds the root.
        REQUIRE(primId < f.geometry->primitiveCount());
        const auto c = f.geometry->cellOfPrimitive(primId);
        RootStats stats;
        const auto root = firstCrossingInCellBox(f.field->cellBezier(c[0], c[1], c[2]), Vec3{double(c[0]), double(c[1]), double(c[2])},
                                                 rays[r].o, rays[r].d, 0.0, std::numeric_limits<double>::infinity(), f.geometry->iso(), stats);
        REQUIRE(root);
        CHECK(sameRoot(*root, t, rays[r]));
      }
    }
    CHECK(hits > 200);
  }
}

TEST_CASE("Unclipped candidates (whole cells as boxes) give the clipped boxes' hits bit for bit, after 1 or 3 rounds (with cell shells)", "[iso_geometry]") {
  // The same closest hit, to the bit, and the same cell (primitive ids differ: the kept lists do).
  auto checkSameHits = [](const Fixture& clipped, const Fixture& whole) {
    const auto rays = randomRays(clipped.field->dims(), 400, 13);
    int hits = 0;
    for (const TestRay& ray : rays) {
      unsigned clippedPrim = 0, wholePrim = 0;
      const float a = clipped.single(ray, &clippedPrim), b = whole.single(ray, &wholePrim);
      CHECK(std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b));
      if (std::isinf(a)) continue;
      ++hits;
      CHECK(clipped.geometry->cellOfPrimitive(clippedPrim) == whole.geometry->cellOfPrimitive(wholePrim));
    }
    CHECK(hits > 200);
  };
  for (const bool grouped : {true, false})
    for (double iso : {0.5, 0.2}) {
      const Fixture once(iso, grouped, 1), thrice(iso, grouped, 3), whole(iso, grouped, /*clipRounds=*/0);
      CAPTURE(grouped, iso);
      // Every candidate is kept, also those the clip proves empty; further rounds prove more empty.
      CHECK(whole.geometry->primitiveCount() == whole.candidates.size());
      CHECK(once.geometry->primitiveCount() <= whole.geometry->primitiveCount());
      CHECK(thrice.geometry->primitiveCount() < once.geometry->primitiveCount());
      checkSameHits(once, whole);
      checkSameHits(thrice, whole);
      // Cell shells (iso_cell_shell.h) come with more than one round, and turned rays away there.
      CHECK(once.shellRejects == 0);
      CHECK(thrice.shellRejects > 0);
    }
}

TEST_CASE("Packets of 4, 8 and 16 rays give the single-ray hits; inactive lanes stay untouched", "[iso_geometry]") {
  for (const bool grouped : {true, false}) {
  const Fixture f(0.5, grouped);
  CAPTURE(grouped);
  const auto rays = randomRays(f.field->dims(), 96, 11);
  std::vector<float> singleT;
  for (const TestRay& r : rays) singleT.push_back(f.single(r));
  for (std::size_t first = 0; first + 16 <= rays.size(); first += 16) {
    checkPacket<4, RTCRayHit4, RTCRay4>(f, rays, singleT, first, &rtcIntersect4, &rtcOccluded4);
    checkPacket<8, RTCRayHit8, RTCRay8>(f, rays, singleT, first, &rtcIntersect8, &rtcOccluded8);
    checkPacket<16, RTCRayHit16, RTCRay16>(f, rays, singleT, first, &rtcIntersect16, &rtcOccluded16);
  }
  }
}

}  // namespace isospline::test
