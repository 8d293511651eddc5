// isospline.Field (value, gradient and Hessian of the reconstruction at many points, in parallel
// with the GIL released) and isospline.first_hits (exact first roots along arbitrary rays).
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "common.h"
#include "isospline/render/surface.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/trace/embree_tracer.h"

namespace isospline::python {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The one spelling of each enumerator (spline_field.h's tables); "must be one of ..." otherwise.
template <class E, std::size_t N>
E namedArg(const std::string& text, const std::array<NamedValue<E>, N>& names, const char* what) {
  std::string list;
  for (const auto& n : names) {
    if (n.name == text) return n.value;
    list += (list.empty() ? "" : ", ") + std::string(n.name);
  }
  throw Error(what, "must be one of " + list + ", got '" + text + "'");
}

template <class Fn>
void parallelPoints(int64_t n, Fn fn) {
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, n, 256), [&](const tbb::blocked_range<int64_t>& r) {
    for (int64_t i = r.begin(); i != r.end(); ++i) fn(i);
  });
}

// Index-space point of row i of `points`, or nullopt outside [0, n-1]^3. World points within
// 1e-9 of a face count as on it (affine round-off), as `isospline probe --world` does.
struct PointMap {
  const SplineField& field;
  bool index;
  bool map(const double* q, Vec3& p) const {
    p = {q[0], q[1], q[2]};
    if (!index) p = field.indexFromWorld().point(p);
    const double snap = index ? 0.0 : 1e-9;
    for (int a = 0; a < 3; ++a) {
      const double hi = double(field.dims()[a] - 1);
      if (p[a] < 0 && p[a] >= -snap) p[a] = 0;
      if (p[a] > hi && p[a] <= hi + snap) p[a] = hi;
    }
    return field.contains(p);
  }
};

// Evaluates `eval(indexPoint, out)` (writing `width` numbers) at every row of `points` inside the
// grid, NaN elsewhere, in parallel without the GIL; the result has shape points.shape[:-1] + tail.
template <class Eval>
py::array_t<double> evaluate(const PyField& f, py::handle points, bool index,
                             std::initializer_list<py::ssize_t> tail, Eval eval) {
  auto pts = pointsArg(points, "points");
  const int64_t n = pts.size() / 3;
  int64_t width = 1;
  for (py::ssize_t t : tail) width *= t;
  py::array_t<double> out(leadingShape(pts, tail));
  const double* in = pts.data();
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    const PointMap pm{*f.field, index};
    parallelPoints(n, [&](int64_t i) {
      Vec3 p;
      double* row = o + width * i;
      if (pm.map(in + 3 * i, p)) eval(p, row);
      else std::fill(row, row + width, kNaN);
    });
  }
  return out;
}

py::array_t<double> fieldValue(const PyField& f, py::handle points, bool index) {
  return evaluate(f, points, index, {}, [&](const Vec3& p, double* out) { *out = f.field->value(p); });
}

py::array_t<double> fieldGradient(const PyField& f, py::handle points, const std::string& normals, bool index) {
  const NormalMode mode = namedArg(normals, kNormalModeNames, "normals");
  const Mat3& toWorld = f.field->worldGradientFromIndexGradient();
  return evaluate(f, points, index, {3}, [&](const Vec3& p, double* out) {
    Vec3 g = f.field->gradient(p, mode);
    if (!index) g = toWorld * g;
    for (int a = 0; a < 3; ++a) out[a] = g[a];
  });
}

py::array_t<double> fieldHessian(const PyField& f, py::handle points, bool index) {
  const Mat3& g = f.field->worldGradientFromIndexGradient();
  return evaluate(f, points, index, {3, 3}, [&](const Vec3& p, double* out) {
    const auto s = f.field->sample(p, true).hessian;
    Mat3 h = Mat3::fromRows({s[0], s[1], s[2]}, {s[1], s[3], s[4]}, {s[2], s[4], s[5]});
    if (!index) h = g * h * g.transposed();  // H_world = M^-T H_index M^-1
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out[3 * r + c] = h.m[r][c];
  });
}

py::dict firstHits(py::object target, py::handle origins, py::handle directions, py::handle iso, py::handle normals) {
  const PyField* pyField = nullptr;
  const PyRenderer* pyRenderer = nullptr;
  if (py::isinstance<PyField>(target)) pyField = &target.cast<const PyField&>();
  else if (py::isinstance<PyRenderer>(target)) pyRenderer = &target.cast<const PyRenderer&>();
  else throw py::type_error("first_hits: field must be an isospline.Field or isospline.Renderer");

  NormalMode mode = NormalMode::Analytic;
  if (!normals.is_none()) mode = namedArg(normals.cast<std::string>(), kNormalModeNames, "normals");
  else if (pyRenderer) mode = pyRenderer->renderer->scene().normals;
  const std::vector<double> isovalues = isoArg(iso);

  // Origins may be one point for all directions (or the other way round): numpy broadcasting.
  py::object np = py::module_::import("numpy");
  py::tuple both;
  try {
    both = np.attr("broadcast_arrays")(np.attr("asarray")(origins), np.attr("asarray")(directions));
  } catch (const py::error_already_set&) {
    throw Error("origins", "and directions must have shapes (N, 3) (or broadcast to them)");
  }
  auto o = pointsArg(both[0], "origins");
  auto d = pointsArg(both[1], "directions");
  const int64_t n = o.size() / 3;

  py::array_t<double> t(leadingShape(o, {}));
  py::array_t<bool> hit(leadingShape(o, {}));
  py::array_t<int32_t> surface(leadingShape(o, {}));
  py::array_t<int32_t> cell(leadingShape(o, {3}));
  py::array_t<double> normal(leadingShape(o, {3}));
  py::array_t<double> position(leadingShape(o, {3}));
  const double* po = o.data();
  const double* pd = d.data();
  double* pt = t.mutable_data();
  bool* ph = hit.mutable_data();
  int32_t* ps = surface.mutable_data();
  int32_t* pc = cell.mutable_data();
  double* pn = normal.mutable_data();
  double* pp = position.mutable_data();

  std::atomic<int64_t> badRay{-1};
  {
    py::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock;
    if (pyRenderer) lock = std::shared_lock(pyRenderer->mutex);  // no update() while we trace its field
    const SplineField& field = pyField ? *pyField->field : pyRenderer->renderer->field();
    const CellBounds& bounds = pyField ? pyField->bounds() : pyRenderer->renderer->bounds();
    std::vector<TraceSurface> surfaces;
    for (double v : isovalues) surfaces.push_back(TraceSurface{v, nullptr});
    EmbreeDevice device;
    const EmbreeTracer tracer(device, field, bounds, surfaces);
    tbb::enumerable_thread_specific<TraceScratch> scratch;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, n, 64), [&](const tbb::blocked_range<int64_t>& r) {
      ScopedFlushDenormals ftz;
      TraceScratch& s = scratch.local();
      for (int64_t i = r.begin(); i != r.end(); ++i) {
        const Vec3 origin{po[3 * i], po[3 * i + 1], po[3 * i + 2]};
        const Vec3 dir{pd[3 * i], pd[3 * i + 1], pd[3 * i + 2]};
        const double len = length(dir);
        pt[i] = kInf;
        ph[i] = false;
        ps[i] = -1;
        for (int a = 0; a < 3; ++a) {
          pc[3 * i + a] = -1;
          pn[3 * i + a] = 0;
          pp[3 * i + a] = 0;
        }
        if (!isFinite(origin) || !(len > 0) || !std::isfinite(len)) {
          int64_t none = -1;
          badRay.compare_exchange_strong(none, i);
          continue;
        }
        const Ray ray{origin, dir / len};
        const TraceHit h = tracer.intersect(ray, 0.0, kInf, s);
        if (!h.valid()) continue;
        const SurfaceHit sh = implicitSurfaceHit(field, mode, ray, h.t, h.surface, h.cell);
        pt[i] = h.t;
        ph[i] = true;
        ps[i] = h.surface;
        for (int a = 0; a < 3; ++a) {
          pc[3 * i + a] = int32_t(h.cell[a]);
          pn[3 * i + a] = sh.normal[a];
          pp[3 * i + a] = sh.position[a];
        }
      }
    });
  }
  if (badRay.load() >= 0)
    throw Error("directions", "ray " + std::to_string(badRay.load()) +
                                  " has a zero or non-finite direction or a non-finite origin");
  py::dict out;
  out["t"] = t;
  out["hit"] = hit;
  out["cell"] = cell;
  out["normal"] = normal;
  out["position"] = position;
  out["surface"] = surface;
  return out;
}

}  // namespace

const CellBounds& PyField::bounds() const {
  std::call_once(boundsOnce_, [&] { bounds_ = std::make_unique<CellBounds>(*field); });
  return *bounds_;
}

void bindField(py::module_& m) {
  using namespace pybind11::literals;
  py::class_<PyField, std::shared_ptr<PyField>>(m, "Field", R"doc(
The continuous field reconstructed from a Volume, with its exact derivatives.

Field(volume, reconstruction="bspline-interp", boundary="mirror")

reconstruction  "bspline-interp" (the cubic B-spline through the samples: prefiltered),
                "bspline-approx" (coefficients = samples, smooths) or "trilinear".
boundary        "mirror" or "periodic": how the spline continues past the grid.

value(points), gradient(points), hessian(points) take an array of shape (N, 3) (or (..., 3)) of
world points x, y, z, or index coordinates with index=True, and return float64 arrays of shape
(N,), (N, 3), (N, 3, 3); derivatives are in the space of the points. Points outside the sample
grid [0, n-1]^3 give NaN. Evaluation releases the GIL and runs in parallel.
)doc")
      .def(py::init([](std::shared_ptr<Volume> volume, const std::string& reconstruction, const std::string& boundary) {
             if (!volume) throw py::type_error("Field: volume must be an isospline.Volume");
             const Reconstruction r = namedArg(reconstruction, kReconstructionNames, "reconstruction");
             const Boundary b = namedArg(boundary, kBoundaryNames, "boundary");
             auto f = std::make_shared<PyField>();
             f->volume = volume;
             {
               py::gil_scoped_release release;
               f->field = std::make_shared<SplineField>(f->volume, r, b);
             }
             return f;
           }),
           "volume"_a, "reconstruction"_a = "bspline-interp", "boundary"_a = "mirror")
      .def("value", &fieldValue, "points"_a, "index"_a = false,
           "value(points, index=False) -> float64 array (N,): the reconstructed value at each point.")
      .def("gradient", &fieldGradient, "points"_a, "normals"_a = "analytic", "index"_a = false,
           R"doc(gradient(points, normals="analytic", index=False) -> float64 array (N, 3).

normals: "analytic" (the exact gradient of the reconstruction), "icd" (the paper's improved
central differences of the field) or "cd" (central differences of the samples, interpolated).
World gradients are taken from index space by the inverse transpose of world_from_index.)doc")
      .def("hessian", &fieldHessian, "points"_a, "index"_a = false,
           "hessian(points, index=False) -> float64 array (N, 3, 3): the exact second derivatives "
           "(world: M^-T H M^-1).")
      .def_property_readonly("volume", [](const PyField& f) { return std::const_pointer_cast<Volume>(f.volume); },
                             "The Volume the field reconstructs.")
      .def_property_readonly("reconstruction",
                             [](const PyField& f) { return std::string(reconstructionName(f.field->reconstruction())); })
      .def_property_readonly("boundary",
                             [](const PyField& f) { return std::string(boundaryName(f.field->boundary())); })
      .def("__repr__", [](const PyField& f) {
        return "isospline.Field(" + std::string(py::repr(py::cast(std::const_pointer_cast<Volume>(f.volume)))) +
               ", reconstruction='" + std::string(reconstructionName(f.field->reconstruction())) + "', boundary='" +
               std::string(boundaryName(f.field->boundary())) + "')";
      });

  m.def("first_hits", &firstHits, "field"_a, "origins"_a, "directions"_a, "iso"_a, "normals"_a = py::none(),
        R"doc(
first_hits(field, origins, directions, iso, normals=None) -> dict

Exact first roots of field = iso along world rays origin + t * direction / |direction|, t >= 0:
the renderer's certified root finder over the cells whose spline bounds hold iso (Embree BVH).

field       a Field, or a Renderer (its field and cell bounds are reused).
origins, directions  arrays (N, 3), world x, y, z (one of them may be a single (3,) vector).
iso         an isovalue, or a list of them (the closest surface wins; see "surface").
normals     "analytic" | "icd" | "cd" for the normal (default analytic; a Renderer's scene's).

Returns a dict of arrays: t (N,) float64, the world distance (inf on a miss); hit (N,) bool;
cell (N, 3) int32, the hit cell's index (i, j, k), -1 on a miss; normal (N, 3), unit, world,
facing the ray as the render's normal AOV (0 on a miss); position (N, 3) world (0 on a miss);
surface (N,) int32, which isovalue was hit (-1 on a miss).
)doc");
}

}  // namespace isospline::python
