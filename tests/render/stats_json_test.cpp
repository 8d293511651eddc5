// The --stats / /api/stats object of a frame: every key, each from its RenderStats field.
#include <catch2/catch.hpp>

#include "isospline/render/stats_json.h"

#include <string>

#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_geometry.h"

namespace isospline::test {

TEST_CASE("renderStatsJson names every RenderStats field", "[render]") {
  RenderStats s;
  s.rays = 10;
  s.callbacks = 11;
  s.roots = 12;
  s.rootIterations = 13;
  s.floatRejects = 16;
  s.floatRoots = 17;
  s.shellRejects = 18;
  s.raysPerSecond = 14.5;
  s.loadSeconds = 1;
  s.prefilterSeconds = 2;
  s.boundsSeconds = 3;
  s.macrocellsComputed = 4;
  s.macrocellsReused = 5;
  s.buildSeconds = 6;
  s.renderSeconds = 7;
  s.activeCells = 8;
  s.bvhBytes = 9;
  s.bvhQuality = BvhQuality::Low;
  s.clippedCellBoxes = false;
  s.peakRssBytes = 15;
  s.packetLanes = 16;
  const nlohmann::json j = renderStatsJson(s);
  CHECK(j.size() == 23);
  CHECK(j["packet_lanes"] == 16);
  CHECK(j["cell_boxes"] == "whole");
  s.clippedCellBoxes = true;
  CHECK(renderStatsJson(s)["cell_boxes"] == "clipped");
  CHECK(j["float_rejects"] == 16);
  CHECK(j["float_roots"] == 17);
  CHECK(j["shell_rejects"] == 18);
  // The root finder's kernels: the one chosen at start-up for this CPU.
  CHECK(j["root_isa"] == std::string(simdIsaName(floatPassIsa())));
  // The cells' callbacks: the compile a geometry built now registers.
  CHECK(j["callback_target"] == std::string(kernelTargetName(IsoGeometry::callbackTarget())));
  CHECK(j["rays"] == 10);
  CHECK(j["callbacks"] == 11);
  CHECK(j["roots"] == 12);
  CHECK(j["root_iterations"] == 13);
  CHECK(j["rays_per_s"] == 14.5);
  CHECK(j["load_s"] == 1.0);
  CHECK(j["prefilter_s"] == 2.0);
  CHECK(j["bounds_s"] == 3.0);
  CHECK(j["bounds_macrocells_computed"] == 4);
  CHECK(j["bounds_macrocells_reused"] == 5);
  CHECK(j["build_s"] == 6.0);
  CHECK(j["render_s"] == 7.0);
  CHECK(j["active_cells"] == 8);
  CHECK(j["bvh_bytes"] == 9);
  CHECK(j["bvh_quality"] == "low");
  CHECK(j["peak_rss_bytes"] == 15);
}

}  // namespace isospline::test
