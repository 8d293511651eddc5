// A frame's RenderStats as the JSON object `isospline render --stats` writes and the viewer's
// /api/stats serves (the keys are documented in docs/scenes.md, "--stats").
#pragma once

#include <nlohmann/json.hpp>

#include "isospline/render/renderer.h"

namespace isospline {

// rays, callbacks, roots, root_iterations, float_rejects, float_roots, root_isa, rays_per_s, load_s, prefilter_s, bounds_s,
// bounds_macrocells_computed, bounds_macrocells_reused, build_s, render_s, active_cells,
// bvh_bytes, bvh_quality, cell_boxes, packet_lanes, peak_rss_bytes.
nlohmann::json renderStatsJson(const RenderStats& stats);

}  // namespace isospline
