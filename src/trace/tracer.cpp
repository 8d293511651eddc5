#include "isospline/trace/tracer.h"

#include <algorithm>

#include "isospline/core/check.h"

namespace isospline {

void Tracer::intersectPacket(const RayPacket& packet, PacketHits& hits, TraceScratch& scratch) const {
  for (int i = 0; i < kPacketWidth; ++i)
    if (packet.active[i]) hits[i] = intersect(packet.rays[i], packet.tnear[i], packet.tfar[i], scratch);
}

ClosestHitTracer::ClosestHitTracer(std::vector<std::unique_ptr<Tracer>> parts) : parts_(std::move(parts)) {
  for (const auto& part : parts_) {
    CHECK(part != nullptr);
    const auto& builds = part->surfaceBuilds();
    builds_.resize(std::max(builds_.size(), builds.size()));
    for (std::size_t s = 0; s < builds.size(); ++s) {
      builds_[s].candidateCells += builds[s].candidateCells;
      builds_[s].primitives += builds[s].primitives;
      if (builds[s].selection.candidateMacrocells > 0) builds_[s].selection = builds[s].selection;
    }
  }
}

TraceHit ClosestHitTracer::intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const {
  TraceHit closest;
  for (const auto& part : parts_) {
    const TraceHit hit = part->intersect(ray, tnear, std::min(tfar, closest.t), scratch);
    if (hit.valid() && hit.t <= std::min(tfar, closest.t)) closest = hit;
  }
  return closest;
}

bool ClosestHitTracer::occluded(const Ray& ray, double tfar, TraceScratch& scratch) const {
  return std::any_of(parts_.begin(), parts_.end(), [&](const auto& part) { return part->occluded(ray, tfar, scratch); });
}

uint64_t ClosestHitTracer::accelerationBytes() const {
  uint64_t bytes = 0;
  for (const auto& part : parts_) bytes += part->accelerationBytes();
  return bytes;
}

}  // namespace isospline
