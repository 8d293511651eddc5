// The tracer interface (trace/tracer.h): the Embree path and the reference DDA answer the same
// rays with the same hits (t, surface, cell) over several implicit surfaces; a mesh surface goes
// through Embree triangles behind ClosestHitTracer, which keeps the nearer hit of its parts; the
// per-surface build report says what each surface became.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "isospline/core/cpu_features.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/trace/embree_tracer.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/grid_tracer.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/tracer.h"
#include "isospline/volume/generators.h"

namespace isospline::test {

namespace {

struct SphereSetup {
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<SplineField> field;
  std::unique_ptr<CellBounds> bounds;
  SphereSetup() {
    GeneratorOptions g;
    g.kind = "sphere";
    g.size = 20;
    volume = std::make_shared<Volume>(generateVolume(g));
    field = std::make_unique<SplineField>(volume, Reconstruction::BSplineInterp);
    bounds = std::make_unique<CellBounds>(*field);
  }
};

// World rays from a sphere of radius 3 towards random points of [-0.8, 0.8]^3.
std::vector<Ray> randomRays(int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Ray> rays;
  while (int(rays.size()) < count) {
    const Vec3 from{u(rng), u(rng), u(rng)};
    if (length(from) < 0.2) continue;
    const Vec3 origin = normalize(from) * 3.0, target{0.8 * u(rng), 0.8 * u(rng), 0.8 * u(rng)};
    rays.push_back({origin, normalize(target - origin)});
  }
  return rays;
}

}  // namespace

TEST_CASE("Embree and DDA tracers give the same hits", "[tracer]") {
  SphereSetup s;
  const std::vector<TraceSurface> surfaces{{0.0, nullptr}, {0.25, nullptr}, {-0.2, nullptr}};
  EmbreeDevice device;
  const EmbreeTracer embree(device, *s.field, *s.bounds, surfaces);
  const GridTracer dda(GridTraversal::Dda, *s.field, *s.bounds, surfaces);
  REQUIRE(embree.surfaceBuilds().size() == 3);
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(embree.surfaceBuilds()[k].candidateCells == dda.surfaceBuilds()[k].candidateCells);
    CHECK(embree.surfaceBuilds()[k].primitives > 0);
    CHECK(embree.surfaceBuilds()[k].primitives <= embree.surfaceBuilds()[k].candidateCells);
  }
  CHECK(embree.accelerationBytes() > 0);
  CHECK(dda.accelerationBytes() == 0);
  TraceScratch scratch;
  int hits = 0;
  for (const Ray& ray : randomRays(400, 7)) {
    const TraceHit a = embree.intersect(ray, 0.0, INFINITY, scratch);
    const TraceHit b = dda.intersect(ray, 0.0, INFINITY, scratch);
    REQUIRE(a.valid() == b.valid());
    CHECK(embree.occluded(ray, INFINITY, scratch) == a.valid());
    CHECK(dda.occluded(ray, INFINITY, scratch) == b.valid());
    if (!a.valid()) continue;
    ++hits;
    // The same clip and root finder on the same double index-space ray; Embree hands t back in float.
    CHECK(float(a.t) == float(b.t));
    CHECK(a.surface == b.surface);
    CHECK(a.cell == b.cell);
    CHECK(a.triangle == TraceHit::kNoTriangle);
    // The outermost surface (iso -0.2, radius 0.8) is the first one met from outside.
    CHECK(a.surface == 2);
    // A segment that ends before the hit sees nothing.
    CHECK_FALSE(embree.intersect(ray, 0.0, a.t * 0.999, scratch).valid());
    CHECK_FALSE(embree.occluded(ray, a.t * 0.999, scratch));
  }
  CHECK(hits > 100);
  CHECK(scratch.counters.callbacks > 0);
  CHECK(scratch.counters.roots > 0);
}

TEST_CASE("ClosestHitTracer keeps the nearer of a mesh and an implicit surface", "[tracer]") {
  SphereSetup s;
  MeshDesc mesh;
  // The mesh of iso -0.2 (radius 0.8) outside the implicit iso 0.2 (radius 0.4).
  auto triangles = std::make_shared<const TriangleMesh>(marchingCubesField(*s.field, *s.bounds, -0.2, mesh));
  REQUIRE_FALSE(triangles->triangles.empty());
  const std::vector<TraceSurface> surfaces{{0.2, nullptr}, {-0.2, triangles}};
  EmbreeDevice device;
  std::vector<std::unique_ptr<Tracer>> parts;
  parts.push_back(std::make_unique<EmbreeTracer>(device, *s.field, *s.bounds, surfaces, EmbreeTracer::Implicit::Skipped));
  parts.push_back(std::make_unique<GridTracer>(GridTraversal::Dda, *s.field, *s.bounds, surfaces));
  const ClosestHitTracer both(std::move(parts));
  CHECK(both.surfaceBuilds()[1].primitives == triangles->triangles.size());
  CHECK(both.surfaceBuilds()[0].candidateCells > 0);
  TraceScratch scratch;
  const Ray ray{{0, -3, 0.05}, {0, 1, 0}};
  const TraceHit first = both.intersect(ray, 0.0, INFINITY, scratch);
  REQUIRE(first.valid());
  CHECK(first.surface == 1);  // the mesh, at about y = -0.8
  CHECK(first.triangle != TraceHit::kNoTriangle);
  CHECK(first.t == Approx(3.0 - 0.8).margin(0.02));
  // Starting past the mesh's front, the implicit sphere of radius 0.4 is next.
  const TraceHit second = both.intersect(ray, first.t + 1e-3, INFINITY, scratch);
  REQUIRE(second.valid());
  CHECK(second.surface == 0);
  CHECK(second.cell[0] >= 0);
  CHECK(second.t == Approx(3.0 - 0.4).margin(0.01));
}

TEST_CASE("Packets give the hits of single rays; inactive lanes stay untouched", "[tracer][packet]") {
  SphereSetup s;
  MeshDesc meshDesc;
  // Three implicit surfaces and a mesh between them: cells, triangles and misses in one packet.
  auto mesh = std::make_shared<const TriangleMesh>(marchingCubesField(*s.field, *s.bounds, 0.1, meshDesc));
  const std::vector<TraceSurface> surfaces{{0.0, nullptr}, {0.25, nullptr}, {-0.2, nullptr}, {0.1, mesh}};
  // The default device (one 16-wide packet on an AVX-512 CPU), and one held to AVX2: two 8-wide
  // packets per block on any CPU.
  for (const char* config : {static_cast<const char*>(nullptr), "isa=avx2"}) {
  INFO((config ? config : "default device"));
  EmbreeDevice device(config);
  const bool native16 = rtcGetDeviceProperty(device.get(), RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
  if (config) CHECK(!native16);
  // Medium: one cell per primitive; low: cell groups, whose callbacks try several cells per lane.
  for (BvhQuality quality : {BvhQuality::Medium, BvhQuality::Low}) {
  INFO(std::string(nameOf(kBvhQualityNames, quality)));
  const EmbreeTracer embree(device, *s.field, *s.bounds, surfaces, EmbreeTracer::Implicit::Traced, quality);
  CHECK(embree.packetLanes() == (native16 ? 16 : 8));
  const GridTracer dda(GridTraversal::Dda, *s.field, *s.bounds, {{0.0, nullptr}, {0.25, nullptr}, {-0.2, nullptr}});
  const std::vector<Ray> rays = randomRays(8 * 300, 11);
  std::mt19937 rng(5);
  TraceScratch scratch;
  scratch.hitGradients = true;  // implicit hits carry the analytic gradient at their root
  int implicitHits = 0, meshHits = 0, misses = 0, inactive = 0;
  TraceHit sentinel;
  sentinel.t = -123.0;
  sentinel.surface = 77;
  sentinel.triangle = 999;
  // Every field set, so that an active lane's hit written over it must write them all
  // (EmbreeTracer::writeHit: in place, no fresh TraceHit).
  sentinel.cell = {5, 6, 7};
  sentinel.u = sentinel.v = 0.25f;
  sentinel.hasGradient = true;
  sentinel.gradient = {1, 2, 3};
  for (std::size_t first = 0; first < rays.size(); first += kPacketWidth) {
    RayPacket packet;
    PacketHits hits;
    for (int i = 0; i < kPacketWidth; ++i) {
      packet.rays[i] = rays[first + i];
      packet.active[i] = rng() % 5 != 0;  // about one lane in five off
      packet.tnear[i] = rng() % 4 == 0 ? 2.5 : 0.0;  // some start inside the outer sphere
      packet.tfar[i] = rng() % 7 == 0 ? 2.6 : INFINITY;
      hits[i] = sentinel;
    }
    embree.intersectPacket(packet, hits, scratch);
    for (int i = 0; i < kPacketWidth; ++i) {
      const TraceHit& got = hits[i];
      if (!packet.active[i]) {
        ++inactive;
        CHECK(got.t == sentinel.t);
        CHECK(got.surface == sentinel.surface);
        CHECK(got.triangle == sentinel.triangle);
        continue;
      }
      const TraceHit want = embree.intersect(packet.rays[i], packet.tnear[i], packet.tfar[i], scratch);
      REQUIRE(got.valid() == want.valid());
      if (!got.valid()) {
        ++misses;
        continue;
      }
      // Bit for bit: the callbacks root-find on the same double index-space ray.
      CHECK(got.t == want.t);
      CHECK(got.surface == want.surface);
      CHECK(got.cell == want.cell);
      CHECK(got.triangle == want.triangle);
      CHECK(got.u == want.u);
      CHECK(got.v == want.v);
      CHECK(got.hasGradient == want.hasGradient);
      CHECK(got.gradient == want.gradient);  // the same operations on the same root: bit for bit
      if (got.triangle != TraceHit::kNoTriangle) {
        ++meshHits;
        CHECK_FALSE(got.hasGradient);
      } else {
        ++implicitHits;
        // The gradient of the patch at the root is the field's there, up to the patch's float
        // control points: against the B-spline's own evaluation at the hit point.
        REQUIRE(got.hasGradient);
        const Vec3 p = s.field->indexFromWorld().point(packet.rays[i].origin + packet.rays[i].direction * got.t);
        const Vec3 reference = s.field->sample(p).gradient;
        CHECK(length(got.gradient - reference) <= 1e-4 * length(reference) + 1e-6);
        // Without TraceScratch::hitGradients the hit is the same, without a gradient.
        TraceScratch plain;
        const TraceHit bare = embree.intersect(packet.rays[i], packet.tnear[i], packet.tfar[i], plain);
        CHECK(bare.t == got.t);
        CHECK_FALSE(bare.hasGradient);
        // And the reference traversal agrees with the packet's implicit hits as it does with
        // single rays, when the mesh is not in front.
        const TraceHit ref = dda.intersect(packet.rays[i], packet.tnear[i], packet.tfar[i], scratch);
        REQUIRE(ref.valid());
        CHECK(float(ref.t) == float(got.t));
        CHECK(ref.cell == got.cell);
      }
    }
  }
  CHECK(implicitHits > 200);
  CHECK(meshHits > 50);
  CHECK(misses > 20);
  CHECK(inactive > 200);
  // A packet with no active lane traces nothing and changes nothing.
  RayPacket none;
  PacketHits untouched;
  untouched.fill(sentinel);
  embree.intersectPacket(none, untouched, scratch);
  for (const TraceHit& h : untouched) CHECK(h.surface == sentinel.surface);
  }
  }
}

TEST_CASE("Every compile of the cells' callbacks gives the same hits and gradients, bit for bit", "[tracer][packet]") {
  // The callbacks exist for the baseline, AVX2 and AVX-512 (core/cpu_features.h, KernelTarget);
  // a tracer built under each root-finder ISA this CPU has registers the compile that ISA allows
  // (IsoGeometry::callbackTarget), and all must answer as the scalar ISA's baseline callbacks do:
  // the same operations in the same order, whatever instructions carry them.
  SphereSetup s;
  const std::vector<TraceSurface> surfaces{{0.0, nullptr}, {0.25, nullptr}, {-0.2, nullptr}};
  const std::vector<Ray> rays = randomRays(kPacketWidth * 40, 23);
  EmbreeDevice device;
  struct Answer {
    TraceHit packetHit, singleHit;
    bool occluded;
  };
  const SimdIsa original = floatPassIsa();
  std::vector<KernelTarget> targetsRun;
  for (BvhQuality quality : {BvhQuality::Medium, BvhQuality::Low}) {  // one cell per primitive; groups
    INFO(std::string(nameOf(kBvhQualityNames, quality)));
    std::vector<Answer> reference;
    for (SimdIsa isa : {SimdIsa::Scalar, SimdIsa::Sse2, SimdIsa::Avx2, SimdIsa::Avx512}) {
      if (!detail::setFloatPassIsa(isa)) continue;
      INFO(simdIsaName(isa));
      const KernelTarget expected = isa == SimdIsa::Avx512 && cpuRunsAvx512Kernels() ? KernelTarget::Avx512
                                    : runsAvx2Paths(isa) && cpuRunsAvx2Kernels()     ? KernelTarget::Avx2
                                                                                     : KernelTarget::Baseline;
      CHECK(IsoGeometry::callbackTarget() == expected);
      targetsRun.push_back(expected);
      const EmbreeTracer embree(device, *s.field, *s.bounds, surfaces, EmbreeTracer::Implicit::Traced, quality);
      TraceScratch scratch;
      scratch.hitGradients = true;
      std::vector<Answer> answers(rays.size());
      for (std::size_t first = 0; first < rays.size(); first += kPacketWidth) {
        RayPacket packet;
        PacketHits hits;
        for (int i = 0; i < kPacketWidth; ++i) {
          packet.rays[i] = rays[first + i];
          packet.active[i] = (first / kPacketWidth + i) % 7 != 0;  // a few lanes off
          packet.tfar[i] = INFINITY;
        }
        embree.intersectPacket(packet, hits, scratch);
        for (int i = 0; i < kPacketWidth; ++i) answers[first + i].packetHit = packet.active[i] ? hits[i] : TraceHit{};
      }
      for (std::size_t r = 0; r < rays.size(); ++r) {
        answers[r].singleHit = embree.intersect(rays[r], 0.0, INFINITY, scratch);
        answers[r].occluded = embree.occluded(rays[r], INFINITY, scratch);
      }
      if (reference.empty()) {
        reference = answers;  // the scalar ISA: always there, always the baseline callbacks
        REQUIRE(expected == KernelTarget::Baseline);
        continue;
      }
      int hits = 0;
      for (std::size_t r = 0; r < rays.size(); ++r) {
        for (auto [got, want] : {std::pair{answers[r].packetHit, reference[r].packetHit},
                                 std::pair{answers[r].singleHit, reference[r].singleHit}}) {
          REQUIRE(got.valid() == want.valid());
          if (!got.valid()) continue;
          ++hits;
          CHECK(got.t == want.t);
          CHECK(got.surface == want.surface);
          CHECK(got.cell == want.cell);
          REQUIRE(got.hasGradient);
          CHECK(got.gradient == want.gradient);
        }
        CHECK(answers[r].occluded == reference[r].occluded);
      }
      CHECK(hits > 300);
    }
  }
  detail::setFloatPassIsa(original);
  // Which compiles ran depends on the CPU; on an AVX-512 machine all three.
  CHECK(std::count(targetsRun.begin(), targetsRun.end(), KernelTarget::Baseline) >= 2);
  if (cpuRunsAvx2Kernels()) CHECK(std::count(targetsRun.begin(), targetsRun.end(), KernelTarget::Avx2) >= 2);
  if (cpuRunsAvx512Kernels()) CHECK(std::count(targetsRun.begin(), targetsRun.end(), KernelTarget::Avx512) == 2);
}

}  // namespace isospline::test
