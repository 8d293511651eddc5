// The SplineField / CellBounds side of grid_traversal.h, in its own translation unit so the
// traversals link without the spline core (tests on hand-made polynomial fields).
#include "isospline/cell_bounds.h"
#include "isospline/grid_traversal.h"
#include "isospline/spline_field.h"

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
    : ActiveCellMask(bounds.cellDims(), bounds.activeCells(iso), iso) {
  // The sign of every inactive cell, for the march's skipping (its range excludes iso).
  above_.assign(bits_.size(), 0);
  const Dims& n = cellDims_;
  uint64_t id = 0;
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i, ++id)
        if (!active(i, j, k) && bounds.bezierRange(i, j, k).lo > iso) setAbove(id);
}

}  // namespace isospline
