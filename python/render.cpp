// isospline.render, isospline.Renderer and isospline.write_image: scenes (a path or a dict in the
// scene schema) with keyword overrides merged into the scene's JSON and parsed by the library's
// parser, rendered on worker threads with the GIL released; Ctrl-C cancels.
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "common.h"
#include "isospline/render/compare/mesh_comparison.h"
#include "isospline/render/film.h"
#include "isospline/render/stats_json.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"
#include "isospline/scene/scene_volume.h"

namespace isospline::python {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The keyword overrides that are not top-level scene keys.
constexpr const char* kFrameKeys[] = {"width", "height", "samples_per_pixel"};

// A Python value (dict, list, numbers, numpy scalars and arrays, paths) as JSON.
json toJson(py::handle value) {
  py::module_ jsonModule = py::module_::import("json");
  py::cpp_function fallback([](py::object o) -> py::object {
    if (py::hasattr(o, "tolist")) return o.attr("tolist")();
    if (py::hasattr(o, "__fspath__")) return py::module_::import("os").attr("fspath")(o);
    throw py::type_error("scene values must be JSON-like (dict, list, str, numbers, bool, None), not " +
                         std::string(py::str(py::type::handle_of(o).attr("__name__"))));
  });
  const std::string text =
      jsonModule.attr("dumps")(value, py::arg("default") = fallback, py::arg("allow_nan") = false).cast<std::string>();
  return json::parse(text);
}

py::object toPython(const json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

// Merges an override into the scene's JSON: objects key by key (image, mesh, camera of the same
// type, ...), anything else (and an object of another "type") replaces the key.
void mergeKey(json& root, const std::string& key, const json& value) {
  if (value.is_object() && root.contains(key) && root[key].is_object()) {
    json& target = root[key];
    if (value.contains("type") && target.contains("type") && value["type"] != target["type"]) {
      target = value;
      return;
    }
    for (const auto& [k, v] : value.items()) target[k] = v;
    return;
  }
  root[key] = value;
}

// The scene JSON with `overrides` applied, parsed (errors name `file` and the JSON pointer), then
// the overrides that are not keys: iso (as --iso) and threads (as --threads).
SceneDesc parseWithOverrides(json root, const std::string& file, const py::dict& overrides, int threads) {
  std::optional<std::vector<double>> iso;
  for (auto [key, value] : overrides) {
    const std::string k = key.cast<std::string>();
    if (k == "iso") {
      iso = isoArg(value);
    } else if (k == "threads") {
      if (!PyLong_Check(value.ptr()) || value.cast<int64_t>() < 0 || value.cast<int64_t>() > 4096)
        throw Error("threads", "must be 0 (all cores) or a positive integer, got " + std::string(py::repr(value)));
      threads = value.cast<int>();
    } else if (std::find(std::begin(kFrameKeys), std::end(kFrameKeys), k) != std::end(kFrameKeys)) {
      if (!root.contains("image") || !root["image"].is_object()) root["image"] = json::object();
      root["image"][k] = toJson(value);
    } else if (k == "volume" || k == "scene") {
      throw py::type_error("'" + k + "' is an argument, not an override");
    } else {
      mergeKey(root, k, toJson(value));  // an unknown key is the parser's error
    }
  }
  SceneDesc scene = parseScene(root.dump(), file);
  if (iso) replaceIsovalues(scene, *iso, "iso");
  scene.threads = threads;
  return scene;
}

// A Volume object stands in for the scene's volume: a placeholder the parser accepts and the
// Renderer never loads (Renderer(scene, volume) ignores scene.volume's source).
const json kVolumePlaceholder = {{"generator", "sphere"}, {"size", 2}};

}  // namespace

SceneArgs sceneArgs(py::handle sceneArg, py::handle volumeArg, const py::dict& overrides) {
  SceneArgs out;
  json root;
  std::string file;
  if (sceneArg.is_none()) {
    root = sceneToJson(defaultScene());
  } else if (py::isinstance<py::dict>(sceneArg)) {
    root = toJson(sceneArg);
    if (!root.is_object()) throw Error("scene", "must be a dict in the scene schema (docs/scenes.md)");
  } else {
    const std::string path = pathArg(sceneArg, "scene");
    out.paths.push_back(path);
    const SceneDesc loaded = withPaths(out.paths, [&] { return loadScene(path); });
    root = sceneToJson(loaded);
    file = loaded.file;
  }
  if (!volumeArg.is_none()) {
    if (py::isinstance<Volume>(volumeArg)) {
      out.volume = volumeArg.cast<std::shared_ptr<Volume>>();
      root["volume"] = kVolumePlaceholder;
    } else {
      // A file, as --volume: relative to the working folder, replacing the scene's file or generator.
      const std::string path = fs::absolute(pathArg(volumeArg, "volume")).lexically_normal().string();
      json v = {{"path", path}};
      if (root.contains("volume") && root["volume"].is_object() && root["volume"].contains("allow_nonfinite"))
        v["allow_nonfinite"] = root["volume"]["allow_nonfinite"];
      root["volume"] = v;
    }
  }
  out.scene = parseWithOverrides(root, file, overrides, 0);
  if (!out.volume) {
    if (out.scene.volume.path) out.paths.push_back(*out.scene.volume.path);
    withPaths(out.paths, [&] { checkSceneFiles(out.scene); });
  }
  return out;
}

SceneDesc applySceneOverrides(const SceneDesc& scene, const py::dict& overrides) {
  return parseWithOverrides(sceneToJson(scene), scene.file, overrides, scene.threads);
}

namespace {

template <class T>
py::array vectorArray(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* heap = new std::vector<T>(std::move(values));
  py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, heap->data(), owner);
}

}  // namespace

py::dict renderResultDict(RenderResult&& result, double setupSeconds, int samplesPerPixel) {
  RenderImage& image = result.image;
  const py::ssize_t h = image.height, w = image.width;
  py::dict out;
  out["rgba"] = vectorArray(std::move(image.rgba), {h, w, 4});
  out["depth"] = vectorArray(std::move(image.depth), {h, w});
  out["normal"] = vectorArray(std::move(image.normal), {h, w, 3});
  out["position"] = vectorArray(std::move(image.position), {h, w, 3});
  out["cell"] = vectorArray(std::move(image.cell), {h, w, 3});
  // The keys of `isospline render --stats` (one function writes them for every front end).
  json keys = renderStatsJson(result.stats);
  keys["setup_s"] = setupSeconds;
  keys["width"] = image.width;
  keys["height"] = image.height;
  keys["samples_per_pixel"] = samplesPerPixel;
  py::object stats = toPython(keys);
  out["stats"] = stats;
  return out;
}

RenderResult renderInterruptible(const PyRenderer& r, FrameOptions frame, py::object progress) {
  std::atomic<bool> cancel{false};
  std::atomic<int> done{0}, total{0};
  frame.cancel = &cancel;
  frame.progress = [&](int d, int t) {  // worker threads, one at a time: no Python here
    total.store(t);
    done.store(d);
  };
  std::mutex mutex;
  std::condition_variable finishedCv;
  bool finished = false;
  RenderResult result;
  std::exception_ptr failure;
  std::optional<py::error_already_set> pending;  // KeyboardInterrupt, or what progress raised
  int reported = -1;
  {
    py::gil_scoped_release release;
    std::thread worker([&] {
      try {
        std::shared_lock lock(r.mutex);  // concurrent renders share; update() waits
        result = r.renderer->render(frame);
      } catch (...) {
        failure = std::current_exception();
      }
      {
        std::lock_guard lock(mutex);
        finished = true;
      }
      finishedCv.notify_all();
    });
    for (;;) {
      {
        std::unique_lock lock(mutex);
        if (finishedCv.wait_for(lock, std::chrono::milliseconds(30), [&] { return finished; })) break;
      }
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) {  // runs the handlers: Ctrl-C raises KeyboardInterrupt here
        pending.emplace();
        cancel = true;
        break;
      }
      const int d = done.load();
      if (!progress.is_none() && d != reported) {
        reported = d;
        try {
          progress(d, total.load());
        } catch (py::error_already_set& e) {
          pending.emplace(std::move(e));
          cancel = true;
          break;
        }
      }
    }
    worker.join();
  }
  if (pending) throw std::move(*pending);
  if (failure) std::rethrow_exception(failure);
  if (!progress.is_none() && reported != total.load()) progress(total.load(), total.load());
  return result;
}

namespace {

std::shared_ptr<PyRenderer> makeRenderer(py::handle scene, py::handle volume, const py::dict& overrides) {
  SceneArgs args = sceneArgs(scene, volume, overrides);
  auto r = std::make_shared<PyRenderer>();
  const auto start = std::chrono::steady_clock::now();
  withPaths(args.paths, [&] {
    py::gil_scoped_release release;
    r->volume = args.volume ? args.volume : std::shared_ptr<const Volume>(loadSceneVolume(args.scene));
    r->renderer = std::make_unique<Renderer>(args.scene, r->volume);
  });
  r->setupSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

// Renderer.update: the scene snapshot, the overrides applied (with the GIL: they are Python
// values), then setScene once no render is in flight. Returns the scene now in effect.
SceneDesc updateScene(PyRenderer& r, const py::dict& overrides) {
  SceneDesc current;
  {
    py::gil_scoped_release release;
    std::shared_lock lock(r.mutex);
    current = r.renderer->scene();
  }
  if (overrides.size() == 0) return current;
  SceneDesc scene = applySceneOverrides(current, overrides);
  py::gil_scoped_release release;
  std::unique_lock lock(r.mutex);
  r.renderer->setScene(scene);
  return scene;
}

int frameSize(py::handle value, const char* name) {
  if (!PyLong_Check(value.ptr()) || value.cast<int64_t>() < 1 || value.cast<int64_t>() > 32768)
    throw Error(name, "must be a positive integer (at most 32768), got " + std::string(py::repr(value)));
  return value.cast<int>();
}

py::dict renderWith(PyRenderer& r, py::object progress, const py::dict& overrides, bool firstFrame) {
  // width, height, samples_per_pixel: this frame only; anything else updates the scene.
  FrameOptions frame;
  py::dict sceneOverrides;
  for (auto [key, value] : overrides) {
    const std::string k = key.cast<std::string>();
    if (k == "width") frame.width = frameSize(value, "width");
    else if (k == "height") frame.height = frameSize(value, "height");
    else if (k == "samples_per_pixel") frame.samplesPerPixel = frameSize(value, "samples_per_pixel");
    else sceneOverrides[key] = value;
  }
  const SceneDesc scene = updateScene(r, sceneOverrides);
  if ((frame.width == 0) != (frame.height == 0)) {
    if (frame.width == 0) frame.width = scene.image.width;
    if (frame.height == 0) frame.height = scene.image.height;
  }
  const int spp = frame.samplesPerPixel > 0 ? frame.samplesPerPixel : scene.image.samplesPerPixel;
  RenderResult result = renderInterruptible(r, frame, progress);
  return renderResultDict(std::move(result), firstFrame ? r.setupSeconds : 0.0, spp);
}

const char* kOverridesDoc = R"doc(
Overrides (keyword arguments) are the scene's top-level keys (docs/scenes.md), merged into the
scene before the library's parser checks it, so a bad value raises ValueError with the parser's
message (`scene: /image/width: must be a positive integer ...`):
  surfaces=[{"iso": 500, "opacity": 0.35}, {"iso": 1150}], reconstruction="bspline-approx",
  boundary, normals="icd", accel="dda", camera={"azimuth": 200} (objects merge key by key, a
  camera of another "type" replaces it), lights, shadows, ambient_occlusion, background, clip,
  mesh, image, output;
and, as the command line's options: iso=500 or iso=[500, 1150] (replaces the isovalues in order,
keeping colours, as --iso), width=, height=, samples_per_pixel= (image keys), threads=N (worker
threads, 0 = all cores, as --threads).)doc";

const char* kResultDoc = R"doc(
Returns a dict of numpy arrays, row 0 at the top of the image:
  rgba      (H, W, 4) float32, linear RGB composited over the background, A = coverage
  depth     (H, W) float32, world distance of the first opaque hit (inf on a miss, as in the EXR)
  normal    (H, W, 3) float32, world unit normal facing the camera (0 on a miss)
  position  (H, W, 3) float32, world hit point
  cell      (H, W, 3) int32, hit cell (i, j, k), -1 on a miss
  stats     dict: the keys of `isospline render --stats` (rays, callbacks, roots, root_iterations,
            rays_per_s, build_s, render_s, active_cells, bvh_bytes, peak_rss_bytes, setup_s,
            width, height, samples_per_pixel)
progress(done, total) is called on the calling thread as tiles finish; Ctrl-C (KeyboardInterrupt)
cancels the render. The render releases the GIL: other Python threads run meanwhile.)doc";

}  // namespace

void bindRender(py::module_& m) {
  using namespace pybind11::literals;

  m.def(
      "compare",
      [](py::object scene, py::object volume, py::object refine, py::object images, py::kwargs overrides) {
        SceneArgs args = sceneArgs(scene, volume, overrides);
        MeshComparisonOptions options;
        options.refinements.clear();
        for (py::handle r : refine) {
          if (!py::isinstance<py::int_>(r) || py::isinstance<py::bool_>(r))
            throw Error("refine", "must be a list of integers 1..64");
          options.refinements.push_back(r.cast<int>());
        }
        if (!images.is_none()) options.imagesFolder = pathArg(images, "images");
        options.name = args.scene.file.empty() ? std::string("scene") : args.scene.file;
        json report;
        {
          py::gil_scoped_release release;
          report = withPaths(args.paths, [&] { return compareMeshes(args.scene, args.volume, options); });
        }
        return toPython(report);
      },
      "scene"_a = py::none(), "volume"_a = py::none(), "refine"_a = py::make_tuple(1, 2, 4), "images"_a = py::none(),
      R"doc(
compare(scene=None, volume=None, refine=(1, 2, 4), images=None, **overrides) -> dict

The first surface of the scene as marching-cubes meshes at each refinement, measured against the
implicit surface the ray tracer hits, as `isospline compare` does: {"iso", "implicit_hits",
"voxel", "refinements": [{"refine", "triangles", "vertices", "extraction_seconds",
"mesh_to_implicit", "implicit_to_mesh", "hausdorff", "image_depth", "image_normal_deg",
"image_mismatch_fraction"}, ...]}, each distance in "world" units and in "voxels". scene, volume
and the overrides as for render(); images: a folder for the per-pixel heat maps.
)doc");

  m.def(
      "render",
      [](py::object scene, py::object volume, py::object progress, py::kwargs overrides) {
        std::shared_ptr<PyRenderer> r = makeRenderer(scene, volume, overrides);
        return renderWith(*r, progress, py::dict(), true);
      },
      "scene"_a = py::none(), "volume"_a = py::none(), "progress"_a = py::none(),
      (std::string(R"doc(
render(scene=None, volume=None, progress=None, **overrides) -> dict

Ray-traces the isosurfaces of a scene, as `isospline render` does (without writing a file: see
write_image). scene is None (the built-in default: Marschner-Lobb 64^3, iso 0.5), a scene file
path, or a dict in the scene schema (relative paths from the working folder). volume is None (the
scene's), a Volume (then the scene's "volume" key may be left out and is ignored), or a volume
file (as --volume).
)doc") + kOverridesDoc + "\n" + kResultDoc)
          .c_str());

  py::class_<PyRenderer, std::shared_ptr<PyRenderer>>(m, "Renderer",
                                                      (std::string(R"doc(
A renderer that keeps the volume, the spline field and the per-cell bounds, so repeated renders
with new isovalues, cameras, colours or image sizes rebuild only what changed (for a new
isovalue: the active cells and BVH; for a camera or colour: nothing).

Renderer(scene=None, volume=None, **overrides)    as render()
r.render(progress=None, **overrides) -> dict       width/height/samples_per_pixel apply to this
                                                   frame; other overrides update the scene
r.update(**overrides)                              changes the scene (kept for later renders)
r.scene -> dict                                    the effective scene, every default filled in
r.volume -> Volume

render() may run in several Python threads at once on one Renderer (they share it); update()
waits until no render is in flight.
)doc") + kOverridesDoc)
                                                          .c_str())
      .def(py::init([](py::object scene, py::object volume, py::kwargs overrides) {
             return makeRenderer(scene, volume, overrides);
           }),
           "scene"_a = py::none(), "volume"_a = py::none())
      .def(
          "render",
          [](PyRenderer& r, py::object progress, py::kwargs overrides) {
            return renderWith(r, progress, overrides, false);
          },
          "progress"_a = py::none(), (std::string("render(progress=None, **overrides) -> dict\n") + kResultDoc).c_str())
      .def(
          "update",
          [](PyRenderer& r, py::kwargs overrides) { updateScene(r, overrides); },
          "update(**overrides): applies scene overrides (iso=, camera=, surfaces=, ...), rebuilding only what "
          "they change.")
      .def_property_readonly(
          "scene",
          [](const PyRenderer& r) {
            json j;
            {
              py::gil_scoped_release release;
              std::shared_lock lock(r.mutex);
              j = sceneToJson(r.renderer->scene());
            }
            return toPython(j);
          },
          "The effective scene as a dict (what `isospline render --print-scene` prints).")
      .def_property_readonly(
          "volume", [](const PyRenderer& r) { return std::const_pointer_cast<Volume>(r.volume); },
          "The Volume being rendered.");

  m.def(
      "write_image",
      [](py::object image, py::object pathArgument, py::object aovs) {
        const std::string path = pathArg(pathArgument, "path");
        py::object rgbaObject = py::isinstance<py::dict>(image) ? image.attr("get")("rgba") : image;
        if (rgbaObject.is_none()) throw Error("image", "needs an 'rgba' array (H, W, 4)");
        auto rgba = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(rgbaObject);
        if (!rgba || rgba.ndim() != 3 || rgba.shape(2) != 4 || rgba.shape(0) < 1 || rgba.shape(1) < 1)
          throw Error("image", "rgba must be a float array of shape (H, W, 4)");
        const int h = int(rgba.shape(0)), w = int(rgba.shape(1));
        RenderImage out = RenderImage::blank(w, h);
        std::copy(rgba.data(), rgba.data() + rgba.size(), out.rgba.begin());
        if (py::isinstance<py::dict>(image)) {
          auto take = [&](const char* key, auto& target, int channels) {
            using T = typename std::decay_t<decltype(target)>::value_type;
            py::object v = image.attr("get")(key);
            if (v.is_none()) return;
            auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(v);
            if (!a || a.size() != py::ssize_t(target.size()) || a.shape(0) != h || a.shape(1) != w)
              throw Error(std::string("image['") + key + "']", "must have shape (" + std::to_string(h) + ", " +
                                                                   std::to_string(w) +
                                                                   (channels > 1 ? ", " + std::to_string(channels) : "") +
                                                                   ")");
            std::copy(a.data(), a.data() + a.size(), target.begin());
          };
          take("depth", out.depth, 1);
          take("normal", out.normal, 3);
          take("position", out.position, 3);
          take("cell", out.cell, 3);
        }
        OutputDesc output;
        output.path = path;
        if (!aovs.is_none()) {
          if (py::isinstance<py::str>(aovs)) output.aovs.push_back(aovs.cast<std::string>());
          else
            for (py::handle a : aovs) output.aovs.push_back(py::str(a).cast<std::string>());
        }
        // Folders are created as the command line creates them; a folder we cannot write is OSError.
        const fs::path parent = fs::path(path).parent_path();
        if (!parent.empty()) {
          std::error_code ec;
          fs::create_directories(parent, ec);
          if (ec) {
            py::object args = py::make_tuple(ec.value(), "cannot create the folder: " + ec.message(), parent.string());
            PyErr_SetObject(PyExc_OSError, args.ptr());
            throw py::error_already_set();
          }
        }
        const std::string folder = parent.empty() ? std::string(".") : parent.string();
        if (::access(folder.c_str(), W_OK) != 0) {
          py::object args = py::make_tuple(errno, "cannot write into the folder", folder);
          PyErr_SetObject(PyExc_OSError, args.ptr());
          throw py::error_already_set();
        }
        py::gil_scoped_release release;
        writeRenderImage(out, output);
      },
      "image"_a, "path"_a, "aovs"_a = py::none(), R"doc(
write_image(image, path, aovs=None)

Writes a render() result (or an rgba array (H, W, 4)) as the command line does: .png/.jpg/.tif
8-bit sRGB (colour composited over the background), .exr linear float RGBA plus the AOV channels
depth, normal.x/y/z, position.x/y/z, cell.i/j/k (aovs: a list of "depth", "normal", "position",
"cell"; None: all of them). Missing folders are created. ValueError for an unknown extension or
AOVs on a non-EXR file; OSError when the folder cannot be created or written.
)doc");
}

}  // namespace isospline::python
