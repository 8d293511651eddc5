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
    : ActiveCellMask(bounds.cellDims(), bounds.activeCells(iso), iso) {}

}  // namespace isospline
