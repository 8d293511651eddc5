// isospline.mesh (marching cubes on the spline field or the raw samples) and
// isospline.mesh_report (CGAL's checks: valid, closed, components, area, volume).
#include "common.h"
#include "isospline/mesh/cgal/cgal_mesh.h"
#include "isospline/mesh/marching_cubes.h"

namespace isospline::python {

namespace {

// mesh()'s arguments, with the command line's checks and messages (isospline mesh).
TriangleMesh extract(py::handle source, double iso, int refine, bool snap, bool samples) {
  if (!std::isfinite(iso)) throw Error("iso", "must be finite");
  if (refine < 1 || refine > kMaxMeshRefine)
    throw Error("refine", "must be between 1 and " + std::to_string(kMaxMeshRefine) + ", got " + std::to_string(refine));
  if (samples && (snap || refine != 1))
    throw Error("samples", "raw-sample marching cubes takes neither refine nor snap");
  std::shared_ptr<const PyField> field;
  std::shared_ptr<const Volume> volume;
  if (py::isinstance<PyField>(source)) {
    field = source.cast<std::shared_ptr<PyField>>();
    volume = field->volume;
  } else if (py::isinstance<Volume>(source)) {
    volume = source.cast<std::shared_ptr<Volume>>();
  } else {
    throw py::type_error("mesh: the first argument must be an isospline.Field or isospline.Volume");
  }
  volume->requireCells("mesh");  // a slab has no cells (the command line's rule)
  MeshDesc options;
  options.refine = refine;
  options.snap = snap;
  py::gil_scoped_release release;
  if (samples) return marchingCubesSamples(*volume, iso);
  if (!field) {
    // A volume: the default reconstruction (the interpolation spline, mirror boundary).
    auto f = std::make_shared<PyField>();
    f->volume = volume;
    f->field = std::make_shared<SplineField>(volume, Reconstruction::BSplineInterp, Boundary::Mirror);
    field = f;
  }
  return marchingCubesField(*field->field, field->bounds(), iso, options);
}

py::tuple meshArrays(TriangleMesh&& mesh) {
  const py::ssize_t nv = py::ssize_t(mesh.vertices.size()), nf = py::ssize_t(mesh.triangles.size());
  py::array_t<float> vertices({nv, py::ssize_t(3)});
  py::array_t<uint32_t> faces({nf, py::ssize_t(3)});
  py::array_t<float> normals({py::ssize_t(mesh.normals.size()), py::ssize_t(3)});
  std::memcpy(vertices.mutable_data(), mesh.vertices.data(), sizeof(float) * 3 * nv);
  std::memcpy(faces.mutable_data(), mesh.triangles.data(), sizeof(uint32_t) * 3 * nf);
  std::memcpy(normals.mutable_data(), mesh.normals.data(), sizeof(float) * 3 * mesh.normals.size());
  return py::make_tuple(vertices, faces, normals);
}

// A (vertices, faces[, normals]) tuple from Python (e.g. scikit-image's marching_cubes) as a mesh.
TriangleMesh meshFromArrays(py::handle tuple) {
  py::sequence seq = py::reinterpret_borrow<py::sequence>(tuple);
  if (seq.size() < 2) throw Error("mesh", "needs (vertices, faces[, normals])");
  auto v = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(seq[0]);
  auto f = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(seq[1]);
  if (!v || v.ndim() != 2 || v.shape(1) != 3) throw Error("vertices", "must be an array of shape (V, 3)");
  if (!f || f.ndim() != 2 || f.shape(1) != 3) throw Error("faces", "must be an array of shape (F, 3)");
  TriangleMesh mesh;
  mesh.vertices.resize(std::size_t(v.shape(0)));
  std::memcpy(mesh.vertices.data(), v.data(), sizeof(float) * 3 * mesh.vertices.size());
  mesh.triangles.resize(std::size_t(f.shape(0)));
  const int64_t* fi = f.data();
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int a = 0; a < 3; ++a) {
      const int64_t index = fi[3 * t + a];
      if (index < 0 || index >= v.shape(0))
        throw Error("faces", "vertex index " + std::to_string(index) + " out of range");
      mesh.triangles[t][a] = uint32_t(index);
    }
  return mesh;
}

py::dict report(const TriangleMesh& mesh, bool selfIntersect) {
  mesh::MeshCheck check;
  {
    py::gil_scoped_release release;
    check = mesh::checkMesh(mesh, selfIntersect);
  }
  py::dict out;
  out["vertices"] = check.vertices;
  out["triangles"] = check.triangles;
  out["rejected_triangles"] = check.rejectedTriangles;
  out["valid"] = check.valid;
  out["closed"] = check.closed;
  out["border_edges"] = check.borderEdges;
  out["components"] = check.components;
  out["outward"] = check.outward ? py::object(py::bool_(*check.outward)) : py::object(py::none());
  out["self_intersecting"] =
      check.selfIntersecting ? py::object(py::bool_(*check.selfIntersecting)) : py::object(py::none());
  out["area"] = check.area;
  out["volume"] = check.volume ? py::object(py::float_(*check.volume)) : py::object(py::none());
  return out;
}

}  // namespace

void bindMesh(py::module_& m) {
  using namespace pybind11::literals;
  m.def(
      "mesh",
      [](py::object source, double iso, int refine, bool snap, bool samples) {
        return meshArrays(extract(source, iso, refine, snap, samples));
      },
      "field_or_volume"_a, "iso"_a, "refine"_a = 1, "snap"_a = false, "samples"_a = false, R"doc(
mesh(field_or_volume, iso, refine=1, snap=False, samples=False) -> (vertices, faces, normals)

Marching cubes of the isosurface, as `isospline mesh`: on the spline field resampled `refine`
times per voxel edge (1..64; a Volume gets the default bspline-interp/mirror field), vertices
moved onto the spline surface by a root solve with snap=True, normals from the analytic
gradient; or, with samples=True, classic marching cubes of the raw samples (neither refine nor
snap). The mesh is watertight where the surface stays inside the volume, oriented outward
(towards lower values), counter-clockwise seen from outside.

vertices (V, 3) float32 world x, y, z; faces (F, 3) uint32; normals (V, 3) float32 unit.
)doc");

  m.def(
      "mesh_report",
      [](py::object source, py::object iso, int refine, bool snap, bool samples, bool selfIntersect) {
        if (py::isinstance<py::tuple>(source) || py::isinstance<py::list>(source)) {
          if (!iso.is_none()) throw Error("iso", "is not used for a given mesh");
          return report(meshFromArrays(source), selfIntersect);
        }
        if (iso.is_none()) throw Error("iso", "an isovalue is required for a field or volume");
        return report(extract(source, iso.cast<double>(), refine, snap, samples), selfIntersect);
      },
      "field_or_volume"_a, "iso"_a = py::none(), "refine"_a = 1, "snap"_a = false, "samples"_a = false,
      "self_intersect"_a = false, R"doc(
mesh_report(field_or_volume, iso, refine=1, snap=False, samples=False, self_intersect=False) -> dict
mesh_report((vertices, faces[, normals]), self_intersect=False) -> dict

CGAL's checks of the marching-cubes mesh (or of a given mesh, e.g. scikit-image's), as
`isospline mesh` prints them: vertices, triangles, rejected_triangles (refused by CGAL's
Surface_mesh: non-manifold), valid, closed, border_edges, components, outward (None for an
open mesh), self_intersecting (None unless self_intersect=True: the slow check), area, volume
(None for an open mesh).
)doc");
}

}  // namespace isospline::python
