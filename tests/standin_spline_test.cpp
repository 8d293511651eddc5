// TEMPORARY test-only stand-in for the spline core (issue 4) so the renderer's tests link before it
// lands: the approximation spline (coefficients = samples, mirror boundary) for every mode.
// Delete this file when src/spline_field.cpp and src/cell_bounds.cpp arrive from main.
#include <algorithm>
#include <cmath>

#include "isospline/cell_bounds.h"
#include "isospline/spline_field.h"

namespace isospline {
namespace {
double b3(double x) {
  x = std::abs(x);
  if (x < 1) return (4 - 6 * x * x + 3 * x * x * x) / 6;
  if (x < 2) return (2 - x) * (2 - x) * (2 - x) / 6;
  return 0;
}
double b3d(double x) {
  const double s = x < 0 ? -1 : 1;
  x = std::abs(x);
  if (x < 1) return s * (-12 * x + 9 * x * x) / 6;
  if (x < 2) return s * -3 * (2 - x) * (2 - x) / 6;
  return 0;
}
int64_t mirror(int64_t i, int64_t n) {
  if (n == 1) return 0;
  const int64_t period = 2 * (n - 1);
  i = ((i % period) + period) % period;
  return i < n ? i : period - i;
}
}  // namespace

SplineField::SplineField(std::shared_ptr<const Volume> volume, Reconstruction reconstruction, Boundary boundary)
    : volume_(std::move(volume)), reconstruction_(reconstruction), boundary_(boundary) {}

bool SplineField::contains(const Vec3& p) const {
  for (int a = 0; a < 3; ++a)
    if (!(p[a] >= 0 && p[a] <= double(dims()[a] - 1))) return false;
  return true;
}

FieldSample SplineField::sample(const Vec3& p, bool) const {
  FieldSample s;
  const Dims& n = dims();
  int64_t base[3] = {0, 0, 0};
  double w[3][4] = {}, dw[3][4] = {};
  for (int a = 0; a < 3; ++a) {
    base[a] = int64_t(std::floor(p[a])) - 1;
    for (int k = 0; k < 4; ++k) {
      w[a][k] = b3(p[a] - double(base[a] + k));
      dw[a][k] = b3d(p[a] - double(base[a] + k));
    }
  }
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const double v = volume_->at(mirror(base[0] + a, n[0]), mirror(base[1] + b, n[1]), mirror(base[2] + c, n[2]));
        s.value += v * w[0][a] * w[1][b] * w[2][c];
        s.gradient.x += v * dw[0][a] * w[1][b] * w[2][c];
        s.gradient.y += v * w[0][a] * dw[1][b] * w[2][c];
        s.gradient.z += v * w[0][a] * w[1][b] * dw[2][c];
      }
  return s;
}

double SplineField::value(const Vec3& p) const { return sample(p).value; }
Vec3 SplineField::gradient(const Vec3& p, NormalMode) const { return sample(p).gradient; }

std::array<float, 64> SplineField::cellBezier(int64_t i, int64_t j, int64_t k) const {
  const Dims& n = dims();
  double c[64];
  for (int z = 0; z < 4; ++z)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x)
        c[x + 4 * (y + 4 * z)] = volume_->at(mirror(i - 1 + x, n[0]), mirror(j - 1 + y, n[1]), mirror(k - 1 + z, n[2]));
  // B-spline segment -> Bezier per axis (design.md).
  auto convert = [&](int stride, int s1, int s2) {
    for (int q = 0; q < 4; ++q)
      for (int r = 0; r < 4; ++r) {
        double* base = c + q * s1 + r * s2;
        const double c0 = base[0], c1 = base[stride], c2 = base[2 * stride], c3 = base[3 * stride];
        base[0] = (c0 + 4 * c1 + c2) / 6;
        base[stride] = (4 * c1 + 2 * c2) / 6;
        base[2 * stride] = (2 * c1 + 4 * c2) / 6;
        base[3 * stride] = (c1 + 4 * c2 + c3) / 6;
      }
  };
  convert(1, 4, 16);
  convert(4, 1, 16);
  convert(16, 1, 4);
  std::array<float, 64> out;
  for (int q = 0; q < 64; ++q) out[q] = float(c[q]);
  return out;
}

std::size_t SplineField::memoryBytes() const { return 0; }

CellBounds::CellBounds(const SplineField& field) : field_(&field) {
  for (int a = 0; a < 3; ++a) cellDims_[a] = std::max<int64_t>(field.dims()[a] - 1, 0);
  ranges_.resize(cellCount());
  for (int64_t k = 0; k < cellDims_[2]; ++k)
    for (int64_t j = 0; j < cellDims_[1]; ++j)
      for (int64_t i = 0; i < cellDims_[0]; ++i) {
        const auto b = field.cellBezier(i, j, k);
        ranges_[cellId(i, j, k)] = {*std::min_element(b.begin(), b.end()), *std::max_element(b.begin(), b.end())};
      }
}

ValueRange CellBounds::bezierRange(int64_t i, int64_t j, int64_t k) const { return ranges_[cellId(i, j, k)]; }

std::vector<uint32_t> CellBounds::activeCells(double iso) const {
  std::vector<uint32_t> out;
  for (uint32_t id = 0; id < ranges_.size(); ++id)
    if (ranges_[id].contains(iso)) out.push_back(id);
  return out;
}

std::size_t CellBounds::memoryBytes() const { return ranges_.size() * sizeof(ValueRange); }

}  // namespace isospline
