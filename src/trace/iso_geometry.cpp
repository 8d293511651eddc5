#include "isospline/trace/iso_geometry.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "isospline/core/cpu_features.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_cell_box.h"
#include "iso_geometry_kernels.h"

namespace isospline {

// The AVX2 and AVX-512 callbacks are iso_geometry_avx2.cpp's and iso_geometry_avx512.cpp's, not
// instantiated here: each instantiation is made in one file only, where it calls that file's own
// (internal) copies of the kernels.
extern template void IsoGeometry::intersectCallback<KernelTarget::Avx2>(const RTCIntersectFunctionNArguments*);
extern template void IsoGeometry::occludedCallback<KernelTarget::Avx2>(const RTCOccludedFunctionNArguments*);
extern template void IsoGeometry::intersectCallback<KernelTarget::Avx512>(const RTCIntersectFunctionNArguments*);
extern template void IsoGeometry::occludedCallback<KernelTarget::Avx512>(const RTCOccludedFunctionNArguments*);

namespace {
constexpr std::size_t kMacrocellChunk = 64;  // macrocells per parallel chunk of the clip
// Shells where the box gets more than one clipping round, i.e. where there are 8 primary rays or
// more per candidate cell (cellBoxClipRounds): each costs about 0.3 us of build (the fit and its
// residual, BM_CellBoxAndShell), which a large CT's millions of candidates, seen by a ray or two
// each, would not earn back.
bool withShells(int clipRounds) { return clipRounds >= 2; }
}  // namespace

IsoGeometry::IsoGeometry(RTCDevice device, const SplineField& field, const CellBounds& bounds, double iso,
                         const std::vector<uint32_t>& candidateCells, const std::vector<uint32_t>& macrocellStarts,
                         bool grouped, int clipRounds)
    : field_(field), bounds_(bounds), iso_(iso), grouped_(grouped) {
  // Clip every candidate in parallel chunks of whole macrocells; per macrocell the kept cells are
  // ordered by group (then id) and each non-empty group starts a primitive. Concatenating the
  // chunks in order keeps the primitives (and the image) independent of the thread count.
  const std::size_t macrocells = macrocellStarts.empty() ? 0 : macrocellStarts.size() - 1;
  const std::size_t chunks = (macrocells + kMacrocellChunk - 1) / kMacrocellChunk;
  std::vector<std::vector<uint32_t>> keptCells(chunks);
  std::vector<std::vector<QuantizedBox>> keptBoxes(chunks);
  std::vector<std::vector<CellShell>> keptShells(chunks);
  const bool shells = withShells(clipRounds);
  std::vector<std::vector<uint32_t>> groupStarts(chunks);  // local indices
  constexpr int kM = CellBounds::kMacrocellCells;
  constexpr int gx = kM / kGroupCells[0], gy = kM / kGroupCells[1], gz = kM / kGroupCells[2];
  constexpr int kGroups = gx * gy * gz;  // per macrocell
  static_assert(kM % kGroupCells[0] == 0 && kM % kGroupCells[1] == 0 && kM % kGroupCells[2] == 0);
  const bool cubic = field.reconstruction() != Reconstruction::Trilinear;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks), [&](const tbb::blocked_range<std::size_t>& r) {
    constexpr int kCells = kM * kM * kM;
    uint32_t ids[kCells];
    QuantizedBox boxes[kCells];
    CellShell cellShells[kCells];
    uint8_t group[kCells];
    // The macrocell's x-y converted coefficient slices, [i][j][z - k0 + 1], each computed once:
    // the cells of a column share three of their four (SplineField::bezierSlice).
    SplineField::BezierSlice slices[kM][kM][kM + 3];
    bool sliceDone[kM][kM][kM + 3];
    std::array<float, 64> patch;
    ClipNet lastNet;
    for (std::size_t chunk = r.begin(); chunk != r.end(); ++chunk) {
      const std::size_t lastMacrocell = std::min(macrocells, (chunk + 1) * kMacrocellChunk);
      const std::size_t candidatesHere = macrocellStarts[lastMacrocell] - macrocellStarts[chunk * kMacrocellChunk];
      keptCells[chunk].reserve(candidatesHere);
      keptBoxes[chunk].reserve(candidatesHere);
      if (shells) keptShells[chunk].reserve(candidatesHere);
      if (grouped) groupStarts[chunk].reserve(candidatesHere / 2);
      for (std::size_t m = chunk * kMacrocellChunk; m < lastMacrocell; ++m) {
        int kept = 0;
        int count[kGroups + 1] = {};
        std::memset(sliceDone, 0, sizeof sliceDone);
        for (uint32_t n = macrocellStarts[m]; n < macrocellStarts[m + 1]; ++n) {
          const auto c = bounds.cellIndex(candidateCells[n]);
          std::optional<LocalBox> box = LocalBox{};  // unclipped: the whole cell
          if (clipRounds > 0) {
            if (cubic) {
              const int64_t a = c[0] % kM, b = c[1] % kM, k0 = c[2] - c[2] % kM;
              for (int64_t z = c[2] - 1; z <= c[2] + 2; ++z) {
                const int64_t zi = z - k0 + 1;
                if (!sliceDone[a][b][zi]) field.bezierSlice(c[0], c[1], z, slices[a][b][zi]), sliceDone[a][b][zi] = true;
              }
              const auto& column = slices[a][b];
              const int64_t z0 = c[2] - k0;  // slice k - 1
              SplineField::bezierFromSlices(column[z0], column[z0 + 1], column[z0 + 2], column[z0 + 3], patch);
            } else {
              patch = field.cellBezier(c[0], c[1], c[2]);
            }
            box = isoCellBox(patch, iso, clipRounds, shells ? &lastNet : nullptr);
          }
          if (!box) continue;
          if (shells) cellShells[kept] = isoCellShell(patch, iso, *box, &lastNet);
          QuantizedBox& q = boxes[kept];
          for (int a = 0; a < 3; ++a) {
            q.lo[a] = uint8_t(std::clamp(std::floor(box->lo[a] * kBoxSteps), 0.0, double(kBoxSteps)));
            q.hi[a] = uint8_t(std::clamp(std::ceil(box->hi[a] * kBoxSteps), 0.0, double(kBoxSteps)));
          }
          q.offset = offsetInBlock(c);
          ids[kept] = candidateCells[n];
          group[kept] = uint8_t(c[0] % kM / kGroupCells[0] +
                                gx * (c[1] % kM / kGroupCells[1] + gy * (c[2] % kM / kGroupCells[2])));
          ++count[group[kept] + 1];
          ++kept;
        }
        // A counting sort by group (stable: ids stay ascending within a group).
        auto& cellsOut = keptCells[chunk];
        auto& boxesOut = keptBoxes[chunk];
        const auto base = uint32_t(cellsOut.size());
        if (!grouped) {  // one cell per primitive, in ascending id
          cellsOut.insert(cellsOut.end(), ids, ids + kept);
          boxesOut.insert(boxesOut.end(), boxes, boxes + kept);
          if (shells) keptShells[chunk].insert(keptShells[chunk].end(), cellShells, cellShells + kept);
          continue;
        }
        for (int g = 0; g < kGroups; ++g) {
          if (count[g + 1] > 0) groupStarts[chunk].push_back(base + uint32_t(count[g]));
          count[g + 1] += count[g];
        }
        cellsOut.resize(base + std::size_t(kept));
        boxesOut.resize(cellsOut.size());
        if (shells) keptShells[chunk].resize(cellsOut.size());
        for (int n = 0; n < kept; ++n) {
          const auto at = base + uint32_t(count[group[n]]++);
          cellsOut[at] = ids[n];
          boxesOut[at] = boxes[n];
          if (shells) keptShells[chunk][at] = cellShells[n];
        }
      }
    }
  });
  std::size_t total = 0, groups = 0;
  for (std::size_t chunk = 0; chunk < chunks; ++chunk) total += keptCells[chunk].size(), groups += groupStarts[chunk].size();
  cells_.reserve(total);
  boxes_.reserve(total);
  if (shells) shells_.resize(total);
  if (grouped) groupStart_.reserve(groups + 1);
  for (std::size_t chunk = 0; chunk < chunks; ++chunk) {
    const auto offset = uint32_t(cells_.size());
    for (uint32_t start : groupStarts[chunk]) groupStart_.push_back(offset + start);
    cells_.insert(cells_.end(), keptCells[chunk].begin(), keptCells[chunk].end());
    boxes_.insert(boxes_.end(), keptBoxes[chunk].begin(), keptBoxes[chunk].end());
    for (std::size_t n = 0; n < keptShells[chunk].size(); ++n)
      shells_[offset + n] = {keptCells[chunk][n], keptShells[chunk][n]};
  }
  if (grouped) groupStart_.push_back(uint32_t(cells_.size()));

  geometry_ = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geometry_, static_cast<unsigned>(groupCount()));
  // The bounds callback's own userPtr argument is ignored by Embree 3 (embree#432): everything
  // goes through the geometry user pointer.
  rtcSetGeometryUserData(geometry_, this);
  rtcSetGeometryBoundsFunction(geometry_, &IsoGeometry::boundsCallback, nullptr);
  switch (callbackTarget()) {
    case KernelTarget::Avx512:
      rtcSetGeometryIntersectFunction(geometry_, &IsoGeometry::intersectCallback<KernelTarget::Avx512>);
      rtcSetGeometryOccludedFunction(geometry_, &IsoGeometry::occludedCallback<KernelTarget::Avx512>);
      break;
    case KernelTarget::Avx2:
      rtcSetGeometryIntersectFunction(geometry_, &IsoGeometry::intersectCallback<KernelTarget::Avx2>);
      rtcSetGeometryOccludedFunction(geometry_, &IsoGeometry::occludedCallback<KernelTarget::Avx2>);
      break;
    case KernelTarget::Baseline:
      rtcSetGeometryIntersectFunction(geometry_, &IsoGeometry::intersectCallback<KernelTarget::Baseline>);
      rtcSetGeometryOccludedFunction(geometry_, &IsoGeometry::occludedCallback<KernelTarget::Baseline>);
      break;
  }
  rtcCommitGeometry(geometry_);
}

KernelTarget IsoGeometry::callbackTarget() {
  const SimdIsa isa = floatPassIsa();
  if (isa == SimdIsa::Avx512 && cpuRunsAvx512Kernels()) return KernelTarget::Avx512;
  if (runsAvx2Paths(isa) && cpuRunsAvx2Kernels()) return KernelTarget::Avx2;
  return KernelTarget::Baseline;
}

IsoGeometry::~IsoGeometry() {
  if (geometry_) rtcReleaseGeometry(geometry_);
}

unsigned IsoGeometry::attachTo(RTCScene scene) { return rtcAttachGeometry(scene, geometry_); }

void IsoGeometry::boundsCallback(const RTCBoundsFunctionArguments* args) {
  const auto* self = static_cast<const IsoGeometry*>(args->geometryUserPtr);
  // Each cell's clipped box in index space, rounded outwards to float (the scene is built robust,
  // so a ray touching the box still enters it), and their union over the group. The callback itself
  // clips to the whole cell, as the DDA does: the box only decides which rays reach it, and a root
  // lies inside it.
  auto below = [](double v) { return std::nextafter(float(v), -std::numeric_limits<float>::infinity()); };
  auto above = [](double v) { return std::nextafter(float(v), std::numeric_limits<float>::infinity()); };
  // The union is taken in double, then rounded once (below and above are monotone).
  std::array<double, 3> lo{HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  // Each cell is its block's corner plus its offset there (no id-to-index divisions per cell).
  const std::array<int64_t, 3> block = self->blockOf(args->primID);
  const auto [first, last] = self->cellsOfPrimitive(args->primID);
  for (uint32_t n = first; n < last; ++n) {
    const QuantizedBox& q = self->boxes_[n];
    const std::array<int, 3> offset = blockOffset(q.offset);
    for (int a = 0; a < 3; ++a) {
      const double corner = double(block[std::size_t(a)] + offset[a]);
      lo[a] = std::min(lo[a], corner + kStepOf[q.lo[a]]);
      hi[a] = std::max(hi[a], corner + kStepOf[q.hi[a]]);
    }
  }
  if (self->boxesInWorld_) {  // per axis scaled (maybe flipped) and moved, in double, then rounded outwards
    const Affine& w = self->worldFromIndex_;
    for (int a = 0; a < 3; ++a) {
      const double scale = w.linear.m[std::size_t(a)][std::size_t(a)], offset = w.offset[a];
      const double first = scale * lo[a] + offset, second = scale * hi[a] + offset;
      lo[a] = std::min(first, second);
      hi[a] = std::max(first, second);
    }
  }
  std::array<float, 3> lower, upper;
  for (int a = 0; a < 3; ++a) lower[a] = below(lo[a]), upper[a] = above(hi[a]);
  RTCBounds* b = args->bounds_o;
  b->lower_x = lower[0];
  b->lower_y = lower[1];
  b->lower_z = lower[2];
  b->upper_x = upper[0];
  b->upper_y = upper[1];
  b->upper_z = upper[2];
}

std::array<int64_t, 3> IsoGeometry::blockOf(unsigned group) const {
  auto c = bounds_.cellIndex(cells_[cellsOfPrimitive(group).first]);
  for (int a = 0; a < 3; ++a) c[a] -= c[a] % kGroupCells[std::size_t(a)];
  return c;
}

template void IsoGeometry::intersectCallback<KernelTarget::Baseline>(const RTCIntersectFunctionNArguments*);
template void IsoGeometry::occludedCallback<KernelTarget::Baseline>(const RTCOccludedFunctionNArguments*);

}  // namespace isospline
