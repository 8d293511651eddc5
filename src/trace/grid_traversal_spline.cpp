// The SplineField / CellBounds side of grid_traversal.h, in its own translation unit so the
// traversals link without the spline core (tests on hand-made polynomial fields).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "isospline/field/cell_bounds.h"
#include "isospline/trace/grid_traversal.h"
#include "isospline/field/spline_field.h"

namespace isospline {

Dims SplineCellField::cellDims() const {
  const Dims& n = field_->dims();
  return {n[0] - 1, n[1] - 1, n[2] - 1};
}

std::array<float, 64> SplineCellField::cellBezier(int64_t i, int64_t j, int64_t k) const {
  return field_->cellBezier(i, j, k);
}

double SplineCellField::value(const Vec3& p) const { return field_->value(p); }

ActiveCellMask::ActiveCellMask(const CellBounds& bounds, double iso)
    : ActiveCellMask(bounds, bounds.activeCells(iso), iso) {}

ActiveCellMask::ActiveCellMask(const CellBounds& bounds, const std::vector<uint32_t>& activeIds, double iso)
    : ActiveCellMask(bounds.cellDims(), activeIds, iso) {
  // The sign of every inactive cell, for the march's skipping (its range excludes iso). In
  // parallel over 64-cell words, so no two tasks write the same word.
  above_.assign(bits_.size(), 0);
  const uint64_t cells = bounds.cellCount();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, above_.size()),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t w = r.begin(); w != r.end(); ++w) {
                        const uint64_t end = std::min<uint64_t>(cells, uint64_t(w + 1) * 64);
                        for (uint64_t id = uint64_t(w) * 64; id < end; ++id) {
                          if ((bits_[w] >> (id & 63)) & 1u) continue;
                          const auto c = bounds.cellIndex(static_cast<uint32_t>(id));
                          if (bounds.conservativeRange(c[0], c[1], c[2]).lo > iso) setAbove(id);
                        }
                      }
                    });
}

}  // namespace isospline
