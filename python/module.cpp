// The `isospline` Python module (issue 16): numpy volumes in; images, hits, meshes and
// measurements out. Errors, argument conversions, and the module definition.
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <filesystem>

#include "common.h"
#include "isospline/core/parse.h"
#include "isospline/scene/scene_io.h"
#include "isospline/volume/itk/itk_reader.h"
#include "isospline/volume/volume_io.h"

namespace isospline::python {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void raiseOSError(int error, const std::string& message, const std::string& filename) {
  py::object args = py::make_tuple(error, message, filename);
  PyErr_SetObject(PyExc_OSError, args.ptr());
  throw py::error_already_set();
}

// "no such file: X" / "no such file or directory" -> the file it names (X, else the subject).
bool noSuchFile(const Error& e, std::string& file) {
  const std::string& why = e.reason();
  if (why.rfind("no such file", 0) != 0) return false;
  const auto colon = why.find(": ");
  file = colon == std::string::npos ? e.subject() : why.substr(colon + 2);
  return true;
}

}  // namespace

void registerErrorTranslation() {
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      std::string file;
      if (noSuchFile(e, file)) {
        py::object args = py::make_tuple(ENOENT, std::string(e.what()), file);
        PyErr_SetObject(PyExc_OSError, args.ptr());
      } else {
        PyErr_SetString(PyExc_ValueError, e.what());
      }
    } catch (const RenderCancelled& e) {
      PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
    }
  });
}

void rethrowForPaths(const Error& e, const std::vector<std::string>& paths) {
  for (const std::string& path : paths) {
    if (path.empty() || e.subject() != path) continue;
    std::error_code ec;
    if (!fs::exists(path, ec)) raiseOSError(ENOENT, e.reason(), path);
    if (::access(path.c_str(), R_OK) != 0) raiseOSError(errno, e.reason(), path);
  }
  throw e;
}

std::string pathArg(py::handle path, const char* name) {
  try {
    return py::module_::import("os").attr("fspath")(path).cast<std::string>();
  } catch (const py::error_already_set&) {
    throw py::type_error(std::string(name) + ": must be a path (str or os.PathLike), not " +
                         std::string(py::str(py::type::handle_of(path).attr("__name__"))));
  }
}

py::array_t<double, py::array::c_style | py::array::forcecast> pointsArg(py::handle points, const char* name) {
  using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
  py::array raw = py::array::ensure(points);
  if (!raw) throw Error(name, "must be an array of shape (N, 3)");
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw Error(name, "must hold real numbers, got dtype " + std::string(py::str(raw.dtype())));
  if (raw.ndim() < 1 || raw.shape(raw.ndim() - 1) != 3)
    throw Error(name, "must be an array of shape (N, 3), got shape " + std::string(py::str(raw.attr("shape"))));
  return Array::ensure(raw);
}

std::vector<py::ssize_t> leadingShape(const py::array& a, std::initializer_list<py::ssize_t> tail) {
  std::vector<py::ssize_t> shape(a.shape(), a.shape() + a.ndim() - 1);
  shape.insert(shape.end(), tail);
  return shape;
}

Vec3 vec3Arg(py::handle value, const std::string& name) {
  // The command line's comma-separated text of the values, so the checks and messages are its own.
  if (py::isinstance<py::str>(value) || !py::isinstance<py::sequence>(value)) {
    py::array a = py::array::ensure(value);
    if (!a || a.ndim() != 1)
      throw Error(name, "needs 3 values (x, y, z), got " + std::string(py::repr(value)));
    value = a;
  }
  std::string text;
  bool first = true;
  for (py::handle item : value) {
    std::string word;
    if (!py::isinstance<py::bool_>(item) && !PyLong_Check(item.ptr()) && PyNumber_Check(item.ptr())) {
      try {
        word = std::string(py::repr(py::float_(py::reinterpret_borrow<py::object>(item))));
      } catch (const py::error_already_set&) {
        word = std::string(py::str(item));
      }
    } else {
      word = std::string(py::str(item));
    }
    if (!first) text += ',';
    text += word;
    first = false;
  }
  if (first) throw Error(name, "needs 3 comma-separated values, got ''");
  if (name == "spacing") {
    try {
      return makeRawOptions("1,1,1", "float32", "little", text.empty() ? std::string(",") : text, 0).spacing;
    } catch (const Error& e) {
      throw Error(name, e.reason());
    }
  }
  const std::vector<double> v = [&] {
    const std::optional<std::vector<double>> numbers = parseNumbers(text);
    if (!numbers) throw Error(name, "'" + text + "' is not a comma-separated list of 3 numbers");
    return *numbers;
  }();
  if (v.size() != 3) throw Error(name, "needs 3 comma-separated values, got '" + text + "'");
  return {v[0], v[1], v[2]};
}

std::vector<double> isoArg(py::handle iso) {
  std::vector<double> values;
  py::object items = py::reinterpret_borrow<py::object>(iso);
  if (!py::isinstance<py::sequence>(iso) || py::isinstance<py::str>(iso)) {
    py::array a = py::array::ensure(iso);
    items = a && a.ndim() == 1 ? py::object(a) : py::object(py::make_tuple(iso));
  }
  for (py::handle v : items) values.push_back(v.cast<double>());
  if (values.empty()) throw Error("iso", "needs at least one isovalue");
  for (double v : values)
    if (!std::isfinite(v)) throw Error("iso", "isovalues must be finite");
  return values;
}

std::shared_ptr<const void> keepAlive(py::object object) {
  return std::shared_ptr<const void>(new py::object(std::move(object)), [](const py::object* o) {
    if (!Py_IsInitialized()) return;  // interpreter gone: nothing to release any more
    py::gil_scoped_acquire gil;
    delete o;
  });
}

}  // namespace isospline::python

PYBIND11_MODULE(isospline, m) {
  using namespace isospline::python;
  m.doc() = R"doc(Exact B-spline isosurface ray tracing of volume data.

numpy volumes in; images, exact ray hits, marching-cubes meshes and their measurements out.

    import numpy as np, isospline
    vol = isospline.Volume(array_zyx, spacing=(0.8, 0.8, 1.5))   # or isospline.load("ct.nii.gz")
    img = isospline.render(volume=vol, iso=[500, 1150], width=512, height=512)
    isospline.write_image(img, "ct.png")
    f = isospline.Field(vol)                                     # bspline-interp, mirror
    f.value(points), f.gradient(points), f.hessian(points)       # world points (N, 3)
    hits = isospline.first_hits(f, origins, directions, iso=500)
    vertices, faces, normals = isospline.mesh(f, 500, refine=2)

Arrays are indexed [z, y, x] (C order, as nibabel's `.T` or SimpleITK's GetArrayFromImage give
them); coordinates (spacing, origin, points, directions) are in x, y, z order, world space LPS:
world = origin + direction @ diag(spacing) @ (x, y, z). Bad input raises ValueError with the
command line's message, file problems OSError, and Ctrl-C cancels a render (KeyboardInterrupt).
Long calls release the GIL and run in parallel (TBB).)doc";
  m.attr("__version__") = ISOSPLINE_VERSION;
  // NIfTI, MetaImage and DICOM readers live in isospline_itk; install them into loadVolume().
  isospline::registerItkReaders();
  // The docstrings open with their Python signature; pybind11's generated ones would say "object".
  pybind11::options options;
  options.disable_function_signatures();
  registerErrorTranslation();
  bindVolume(m);
  bindField(m);
  bindRender(m);
  bindMesh(m);
}
