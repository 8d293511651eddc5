// Shared pieces of the Python module (issue 16): the Python-side wrappers of Volume, Field and
// Renderer, array conversions, and the mapping of isospline::Error to Python exceptions. The
// module calls only the library's public headers; nothing of the renderer is copied here.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <memory>
#include <mutex>
#include <shared_mutex>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/render/renderer.h"
#include "isospline/volume/volume.h"

namespace isospline::python {

namespace py = pybind11;

// ---- errors ---------------------------------------------------------------------------------

// The module's translator: Error -> ValueError (FileNotFoundError when the reason is "no such
// file"), RenderCancelled -> KeyboardInterrupt.
void registerErrorTranslation();

// Rethrows `e` as OSError (FileNotFoundError / PermissionError by errno, with the file name) when
// it is about one of `paths` and that path does not exist or cannot be read; else rethrows `e`
// unchanged (the translator makes it a ValueError).
[[noreturn]] void rethrowForPaths(const Error& e, const std::vector<std::string>& paths);

// Runs f(); an Error it throws goes through rethrowForPaths.
template <class F>
auto withPaths(const std::vector<std::string>& paths, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    rethrowForPaths(e, paths);
  }
}

// A path argument: str or os.PathLike (os.fspath), as a std::string.
std::string pathArg(py::handle path, const char* name);

// ---- arrays ---------------------------------------------------------------------------------

// An array of points (..., 3) as float64 C-contiguous; ValueError naming `name` otherwise.
py::array_t<double, py::array::c_style | py::array::forcecast> pointsArg(py::handle points, const char* name);
// The shape of `a` without its last axis, plus `tail`.
std::vector<py::ssize_t> leadingShape(const py::array& a, std::initializer_list<py::ssize_t> tail);

// A sequence of 3 finite numbers, as Vec3; Error(name, ...) in the command line's words otherwise.
Vec3 vec3Arg(py::handle value, const std::string& name);

// An isovalue or a sequence (or 1-D array) of them: at least one, all finite.
std::vector<double> isoArg(py::handle iso);

// Keeps a Python object alive from C++ (a shared_ptr deleter that takes the GIL).
std::shared_ptr<const void> keepAlive(py::object object);

// ---- the wrapped objects ----------------------------------------------------------------------

// isospline.Field: a SplineField over a shared Volume, with its cell bounds built on first use
// (first_hits, mesh) and kept.
struct PyField {
  std::shared_ptr<const Volume> volume;
  std::shared_ptr<const SplineField> field;

  const CellBounds& bounds() const;  // thread-safe, built once

 private:
  mutable std::once_flag boundsOnce_;
  mutable std::unique_ptr<CellBounds> bounds_;
};

// isospline.Renderer: the library's Renderer plus the lock that lets render() calls run
// concurrently (shared) while update() waits for exclusive access.
struct PyRenderer {
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<Renderer> renderer;
  double setupSeconds = 0;  // volume load + field + bounds, for the stats
  mutable std::shared_mutex mutex;
};

// The scene for render() / Renderer(): `scene` (None, a path or a dict) with `overrides` merged
// into its JSON, parsed by the library's parser (so every key gets its checks and messages).
// `volume` (None, a Volume, or a path) replaces the scene's volume.
struct SceneArgs {
  SceneDesc scene;
  std::shared_ptr<const Volume> volume;  // set when the caller passed a Volume
  std::vector<std::string> paths;        // files named by the arguments (for OSError)
};
SceneArgs sceneArgs(py::handle scene, py::handle volume, const py::dict& overrides);
// Applies `overrides` to an existing scene (Renderer.update): sceneToJson, merge, parseScene.
SceneDesc applySceneOverrides(const SceneDesc& scene, const py::dict& overrides);

// The render result as the dict of numpy arrays + stats.
py::dict renderResultDict(RenderResult&& result, double setupSeconds, int samplesPerPixel);
// Runs renderer.render(frame) on a worker thread with the GIL released, calling `progress`
// (done, total) and polling for signals on the calling thread; KeyboardInterrupt (or an exception
// from `progress`) cancels the frame and is raised.
RenderResult renderInterruptible(const PyRenderer& renderer, FrameOptions frame, py::object progress);

// Module parts.
void bindVolume(py::module_& m);
void bindField(py::module_& m);
void bindRender(py::module_& m);
void bindMesh(py::module_& m);

}  // namespace isospline::python
