// isospline.Volume (a numpy array viewed without a copy where it is float32 C-contiguous) and
// isospline.load (every format the command line reads).
#include <algorithm>
#include <cmath>
#include <optional>

#include "common.h"
#include "isospline/volume/volume_io.h"

namespace isospline::python {

namespace {

constexpr const char* kArrayName = "array";

std::string shapeText(const py::array& a) { return std::string(py::str(a.attr("shape"))); }

// Whether `a` can be viewed as the volume's samples as it is: float32, native byte order,
// C-contiguous (x fastest) and aligned.
bool viewable(const py::array& a) {
  const py::dtype dt = a.dtype();
  return dt.kind() == 'f' && dt.itemsize() == 4 && dt.attr("isnative").cast<bool>() &&
         (a.flags() & py::array::c_style) && a.attr("flags").attr("aligned").cast<bool>();
}

Mat3 directionArg(py::handle direction) {
  if (direction.is_none()) return Mat3::identity();
  py::array_t<double, py::array::c_style | py::array::forcecast> d;
  try {
    d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(direction);
  } catch (const py::error_already_set&) {
  }
  if (!d) throw Error("direction", "must be a 3x3 matrix of numbers, got " + std::string(py::repr(direction)));
  if (d.ndim() != 2 || d.shape(0) != 3 || d.shape(1) != 3)
    throw Error("direction", "must be a 3x3 matrix whose columns are the world directions of the x, y, z index "
                             "axes, got shape " + shapeText(d));
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      m.m[r][c] = d.at(r, c);
      if (!std::isfinite(m.m[r][c])) throw Error("direction", "must hold finite numbers");
    }
  return m;
}

std::shared_ptr<Volume> volumeFromArray(py::handle object, py::handle spacing, py::handle origin,
                                        py::handle direction, bool allowNonfinite) {
  py::array a = py::array::ensure(object);
  if (!a) throw Error(kArrayName, "must be a numpy array (or convertible to one)");
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw Error(kArrayName, "must hold real numbers, got dtype " + std::string(py::str(a.dtype())));
  if (a.ndim() != 3)
    throw Error(kArrayName, "must be 3-D, indexed [z, y, x]; got " + std::to_string(a.ndim()) + "-D shape " +
                                shapeText(a));
  auto volume = std::make_shared<Volume>();
  volume->dims = {int64_t(a.shape(2)), int64_t(a.shape(1)), int64_t(a.shape(0))};
  const int64_t count = checkedVoxelCount(volume->dims, sizeof(float), kArrayName);
  volume->spacing = vec3Arg(spacing, "spacing");
  volume->origin = vec3Arg(origin, "origin");
  volume->direction = directionArg(direction);
  volume->sourceType = kind == 'f' ? (a.dtype().itemsize() <= 4 ? VoxelType::Float32 : VoxelType::Float64)
                       : kind == 'u' ? (a.dtype().itemsize() == 1   ? VoxelType::UInt8
                                        : a.dtype().itemsize() == 2 ? VoxelType::UInt16
                                                                    : VoxelType::UInt32)
                                     : (a.dtype().itemsize() == 1   ? VoxelType::Int8
                                        : a.dtype().itemsize() == 2 ? VoxelType::Int16
                                                                    : VoxelType::Int32);
  volume->format = "numpy";
  volume->source = kArrayName;

  // The samples: the caller's buffer itself, or one converted copy (float32, C order, native).
  py::array samples = viewable(a) ? a : py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!samples) throw py::error_already_set();
  const float* data = static_cast<const float*>(samples.data());
  volume->setView(data, std::size_t(count), keepAlive(samples));

  int64_t bad = 0;
  {
    py::gil_scoped_release release;
    bad = std::count_if(data, data + count, [](float s) { return !std::isfinite(s); });
  }
  if (bad > 0) {
    if (!allowNonfinite)
      throw Error(kArrayName, std::to_string(bad) + " samples are NaN or Inf; allow_nonfinite=True replaces them by "
                                                    "the nearest finite neighbour");
    // Our own copy to repair; the caller's array stays as it is.
    Volume owned = *volume;
    owned.setView(nullptr, 0, nullptr);  // owned samples again
    owned.samples.assign(data, data + count);
    replaceNonfinite(owned);
    warn(std::string(kArrayName) + ": replaced " + std::to_string(bad) +
         " NaN/Inf samples by their nearest finite neighbour");
    *volume = std::move(owned);
  }
  volume->validate();
  return volume;
}

// Raw options as the command line's --raw --type --endian --spacing --offset, by keyword.
LoadOptions loadOptionsArg(const py::kwargs& kwargs) {
  LoadOptions options;
  py::object raw = py::none(), type = py::none(), endian = py::none(), spacing = py::none(), offset = py::none();
  for (auto [key, value] : kwargs) {
    const std::string k = key.cast<std::string>();
    py::object v = py::reinterpret_borrow<py::object>(value);
    if (k == "raw") raw = v;
    else if (k == "type") type = v;
    else if (k == "endian") endian = v;
    else if (k == "spacing") spacing = v;
    else if (k == "offset") offset = v;
    else if (k == "allow_nonfinite") options.allowNonfinite = v.cast<bool>();
    else
      throw py::type_error("load() got an unexpected keyword argument '" + k +
                           "' (raw options: raw, type, endian, spacing, offset, allow_nonfinite)");
  }
  if (raw.is_none()) {
    for (const auto& [name, value] : {std::pair{"type", type}, {"endian", endian}, {"spacing", spacing}, {"offset", offset}})
      if (!value.is_none()) throw Error(name, "is a raw option: it needs raw=(nx, ny, nz)");
    return options;
  }
  auto joined = [](py::handle seq, const char* name) {
    if (py::isinstance<py::str>(seq) || !py::isinstance<py::sequence>(seq))
      throw Error(name, "needs 3 values (x, y, z), got " + std::string(py::repr(seq)));
    std::string text;
    for (py::handle item : seq) {
      if (!text.empty()) text += ',';
      text += std::string(py::str(item));
    }
    return text;
  };
  const std::string dims = joined(raw, "raw");
  const std::string typeText = type.is_none() ? "uint8" : std::string(py::str(type));
  const std::string endianText = endian.is_none() ? "little" : std::string(py::str(endian));
  int64_t offsetValue = 0;
  if (!offset.is_none()) {
    if (!PyLong_Check(offset.ptr()) || offset.cast<int64_t>() < 0)
      throw Error("offset", "must be a non-negative integer, got " + std::string(py::repr(offset)));
    offsetValue = offset.cast<int64_t>();
  }
  try {
    options.raw = makeRawOptions(dims, typeText, endianText, "", uint64_t(offsetValue));
  } catch (const Error& e) {
    // The command line's message, naming the keyword instead of the option (--raw -> raw).
    const std::string& subject = e.subject();
    throw Error(subject.rfind("--", 0) == 0 ? subject.substr(2) : subject, e.reason());
  }
  if (!spacing.is_none()) options.raw->spacing = vec3Arg(spacing, "spacing");
  return options;
}

py::array matrixArray(const Mat3& a) {
  py::array_t<double> out({3, 3});
  auto o = out.mutable_unchecked<2>();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) o(r, c) = a.m[r][c];
  return out;
}

py::tuple vecTuple(const Vec3& v) { return py::make_tuple(v.x, v.y, v.z); }

}  // namespace

void bindVolume(py::module_& m) {
  using namespace pybind11::literals;
  py::class_<Volume, std::shared_ptr<Volume>>(m, "Volume", R"doc(
A scalar volume on a regular grid: the samples and the geometry that places them in the world.

Volume(array, spacing=(1, 1, 1), origin=(0, 0, 0), direction=None, allow_nonfinite=False)

array      3-D array indexed [z, y, x] (C order: x fastest), any real dtype. A float32,
           native-endian, C-contiguous array is used in place, without a copy (keep in mind that
           writing to it later changes the volume's samples, but not a Field made before);
           anything else (integers, float64, big-endian, strided views) is converted once.
spacing    voxel size along x, y, z (world units, positive).
origin     world position of sample [0, 0, 0], x, y, z.
direction  3x3 matrix whose columns are the world directions of the x, y, z index axes
           (identity by default): world = origin + direction @ diag(spacing) @ (x, y, z).
           World space is patient LPS, as for every file the command line reads.
allow_nonfinite  replace NaN/Inf samples by the nearest finite one (a copy) instead of raising.

Raises ValueError for a 2-D or 4-D array, an empty one, NaN/Inf samples, a spacing or origin
that is not 3 finite numbers, or a singular direction: the messages are the command line's.
)doc")
      .def(py::init([](py::object array, py::object spacing, py::object origin, py::object direction,
                       bool allowNonfinite) {
             return volumeFromArray(array, spacing, origin, direction, allowNonfinite);
           }),
           "array"_a, "spacing"_a = py::make_tuple(1.0, 1.0, 1.0), "origin"_a = py::make_tuple(0.0, 0.0, 0.0),
           "direction"_a = py::none(), "allow_nonfinite"_a = false)
      .def_property_readonly(
          "shape", [](const Volume& v) { return py::make_tuple(v.dims[2], v.dims[1], v.dims[0]); },
          "The samples' array shape (nz, ny, nx).")
      .def_property_readonly(
          "spacing", [](const Volume& v) { return vecTuple(v.spacing); }, "Voxel size (x, y, z), world units.")
      .def_property_readonly(
          "origin", [](const Volume& v) { return vecTuple(v.origin); }, "World position of sample [0, 0, 0] (x, y, z).")
      .def_property_readonly(
          "direction", [](const Volume& v) { return matrixArray(v.direction); },
          "3x3: columns are the world directions of the x, y, z index axes.")
      .def_property_readonly(
          "world_from_index",
          [](const Volume& v) {
            const Affine a = v.worldFromIndex();
            py::array_t<double> out({4, 4});
            auto o = out.mutable_unchecked<2>();
            for (int r = 0; r < 4; ++r)
              for (int c = 0; c < 4; ++c) o(r, c) = r == 3 ? (c == 3 ? 1.0 : 0.0) : c == 3 ? a.offset[r] : a.linear.m[r][c];
            return out;
          },
          "4x4 homogeneous matrix: world = M @ (x, y, z, 1) for index coordinates x, y, z.")
      .def_property_readonly(
          "range",
          [](const Volume& v) {
            std::pair<float, float> r;
            {
              py::gil_scoped_release release;
              r = v.valueRange();
            }
            return py::make_tuple(double(r.first), double(r.second));
          },
          "(min, max) of the samples.")
      .def_property_readonly(
          "world_bounds",
          [](const Volume& v) {
            const auto [lo, hi] = v.worldBounds();
            return py::make_tuple(vecTuple(lo), vecTuple(hi));
          },
          "Axis-aligned world box ((x0, y0, z0), (x1, y1, z1)) of the sample grid.")
      .def_property_readonly(
          "array",
          [](py::object self) {
            const Volume& v = self.cast<const Volume&>();
            const py::ssize_t f = sizeof(float);
            py::array_t<float> a({py::ssize_t(v.dims[2]), py::ssize_t(v.dims[1]), py::ssize_t(v.dims[0])},
                                 {f * v.dims[0] * v.dims[1], f * v.dims[0], f}, v.data(), self);
            a.attr("flags").attr("writeable") = false;
            return a;
          },
          "The float32 samples as a read-only array [z, y, x] (no copy: for a float32 C-contiguous input this is "
          "that array's memory).")
      .def_property_readonly(
          "source_type", [](const Volume& v) { return std::string(voxelTypeName(v.sourceType)); },
          "The voxel type before conversion to float32 (uint8 ... float64).")
      .def_property_readonly("format", [](const Volume& v) { return v.format; },
                             "nrrd, nifti, metaimage, dicom, raw, generated or numpy.")
      .def_property_readonly("source", [](const Volume& v) { return v.source; }, "The file the samples came from.")
      .def("__repr__", [](const Volume& v) {
        return "isospline.Volume(shape=(" + std::to_string(v.dims[2]) + ", " + std::to_string(v.dims[1]) + ", " +
               std::to_string(v.dims[0]) + "), spacing=" + std::string(py::repr(vecTuple(v.spacing))) +
               ", format='" + v.format + "', source='" + v.source + "')";
      });

  m.def(
      "load",
      [](py::object path, py::kwargs rawOptions) {
        const std::string file = pathArg(path, "path");
        const LoadOptions options = loadOptionsArg(rawOptions);
        std::shared_ptr<Volume> volume;
        withPaths({file}, [&] {
          py::gil_scoped_release release;
          volume = std::make_shared<Volume>(loadVolume(file, options));
        });
        return volume;
      },
      "path"_a, R"doc(
load(path, **raw_options) -> Volume

Reads any volume the command line reads: NRRD (.nrrd, .nhdr), NIfTI-1/2 (.nii, .nii.gz),
MetaImage (.mhd, .mha), a DICOM folder, or headerless raw data with the raw options
raw=(nx, ny, nz), type="uint8"|"int8"|"uint16"|"int16"|"uint32"|"int32"|"float32"|"float64",
endian="little"|"big", spacing=(sx, sy, sz), offset=BYTES (as --raw --type --endian --spacing
--offset). allow_nonfinite=True replaces NaN/Inf samples instead of refusing the file.

Raises OSError (FileNotFoundError, PermissionError) when the file is missing or unreadable,
ValueError when its content or an option is bad.
)doc");
}

}  // namespace isospline::python
