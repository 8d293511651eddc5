#include "isospline/render/stats_json.h"

#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_geometry.h"

namespace isospline {

nlohmann::json renderStatsJson(const RenderStats& s) {
  return {{"rays", s.rays},
          {"callbacks", s.callbacks},
          {"roots", s.roots},
          {"root_iterations", s.rootIterations},
          {"float_rejects", s.floatRejects},
          {"float_roots", s.floatRoots},
          {"shell_rejects", s.shellRejects},
          {"root_isa", simdIsaName(floatPassIsa())},
          {"callback_target", kernelTargetName(IsoGeometry::callbackTarget())},
          {"rays_per_s", s.raysPerSecond},
          {"load_s", s.loadSeconds},
          {"prefilter_s", s.prefilterSeconds},
          {"bounds_s", s.boundsSeconds},
          {"bounds_macrocells_computed", s.macrocellsComputed},
          {"bounds_macrocells_reused", s.macrocellsReused},
          {"build_s", s.buildSeconds},
          {"render_s", s.renderSeconds},
          {"active_cells", s.activeCells},
          {"bvh_bytes", s.bvhBytes},
          {"bvh_quality", std::string(nameOf(kBvhQualityNames, s.bvhQuality))},
          {"cell_boxes", s.clippedCellBoxes ? "clipped" : "whole"},
          {"packet_lanes", s.packetLanes},
          {"peak_rss_bytes", s.peakRssBytes}};
}

}  // namespace isospline
