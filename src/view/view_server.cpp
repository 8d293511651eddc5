#include "view_server.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <iostream>
#include <limits>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <utility>

#include <httplib.h>

#include "access.h"
#include "isospline/core/error.h"
#include "isospline/core/progress.h"
#include "isospline/render/camera.h"
#include "isospline/render/film.h"
#include "isospline/render/renderer.h"
#include "isospline/render/stats_json.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"
#include "scene_patch.h"
#include "view_page.h"  // generated from page/ by embed_page.cmake

namespace isospline::view {

namespace {

using nlohmann::json;

// A request the server refuses, with the status and the message of the JSON error body.
struct HttpError {
  int status;
  std::string message;
};

constexpr const char* kTokenCookie = "isospline_token";
constexpr int kHistogramBins = 128;
// Worker threads of the HTTP server: the page needs a few, scripts may send many at once (the
// rest wait in the queue).
constexpr std::size_t kHttpThreads = 12;

void sendJson(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump() + "\n", "application/json");
}

void sendError(httplib::Response& res, int status, const std::string& message) {
  sendJson(res, status, json{{"error", message}});
}

// An integer query parameter in [lo, hi], or `fallback` when absent.
int intParam(const httplib::Request& req, const std::string& name, int lo, int hi, int fallback) {
  if (!req.has_param(name)) return fallback;
  const std::string text = req.get_param_value(name);
  long long value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty())
    throw HttpError{400, name + ": must be an integer, got '" + text + "'"};
  if (value < lo || value > hi)
    throw HttpError{400, name + ": must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                             ", got " + text};
  return static_cast<int>(value);
}

// Range and histogram of the samples, for the isovalue sliders.
json volumeJson(const Volume& v) {
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float x : v.samples)
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(lo <= hi)) lo = hi = 0;
  std::vector<uint64_t> counts(kHistogramBins, 0);
  const double scale = hi > lo ? kHistogramBins / (double(hi) - double(lo)) : 0;
  for (float x : v.samples)
    if (std::isfinite(x))
      ++counts[std::min<std::size_t>(kHistogramBins - 1, static_cast<std::size_t>((double(x) - lo) * scale))];
  const auto [boxLo, boxHi] = v.worldBounds();
  return {{"dims", v.dims},
          {"spacing", {v.spacing.x, v.spacing.y, v.spacing.z}},
          {"world_box", {{boxLo.x, boxLo.y, boxLo.z}, {boxHi.x, boxHi.y, boxHi.z}}},
          {"min", lo},
          {"max", hi},
          {"units", v.units},
          {"format", v.format},
          {"histogram", {{"min", lo}, {"max", hi}, {"counts", counts}}}};
}

std::string sceneText(const SceneDesc& scene) { return formatJson(sceneToJson(scene)) + "\n"; }

}  // namespace

struct ViewServer::Impl {
  ViewOptions options;
  int port = 0;
  httplib::Server http;

  std::unique_ptr<Renderer> renderer;
  std::shared_mutex renderMutex;  // render() shared, setScene() exclusive
  std::mutex writeMutex;          // one scene change at a time; frames wait for one in progress
  std::mutex stateMutex;          // the fields below
  SceneDesc scene;
  std::string sceneJsonText;  // GET /api/scene: what `isospline render --print-scene` prints
  uint64_t generation = 0;    // +1 per scene change
  json lastStats = json::object();
  json volumeInfo;

  std::mutex frameMutex;
  std::shared_ptr<std::atomic<bool>> frameCancel;  // of the progressive frame in flight

  std::atomic<bool> stopping{false};
  std::atomic<bool> done{false};

  // The setup's progress bar, while the constructor runs: the Renderer keeps its stage callback
  // for later rebuilds (setScene), which report nothing.
  std::atomic<ProgressBar*> setupBar{nullptr};

  Impl(const SceneDesc& s, ViewOptions o) : options(std::move(o)), scene(s) {
    ProgressBar bar(stderrIsTerminal(), std::cerr);
    setupBar = &bar;
    renderer = std::make_unique<Renderer>(scene, nullptr, [this](const std::string& stage) {
      if (ProgressBar* b = setupBar.load()) b->stage(stage);
    });
    setupBar = nullptr;
    bar.finish();
    scene = renderer->scene();
    scene.file = s.file;
    sceneJsonText = sceneText(scene);
    volumeInfo = volumeJson(renderer->volume());
    routes();
  }

  void cancelFrame() {
    std::lock_guard lock(frameMutex);
    if (frameCancel) frameCancel->store(true);
  }

  struct Frame {
    std::string png;
    uint64_t generation = 0;
  };

  Frame render(int width, int height, int spp, const std::atomic<bool>* cancel, const char* kind) {
    { std::lock_guard wait(writeMutex); }  // a scene change in progress goes first
    std::shared_lock lock(renderMutex);
    uint64_t gen;
    {
      std::lock_guard state(stateMutex);
      gen = generation;
    }
    FrameOptions frame;
    frame.width = width;
    frame.height = height;
    frame.samplesPerPixel = spp;
    frame.cancel = cancel;
    RenderResult result = renderer->render(frame);
    Frame out{encodePng(result.image), gen};
    json stats = renderStatsJson(result.stats);  // the keys of `isospline render --stats`
    stats["width"] = result.image.width;
    stats["height"] = result.image.height;
    stats["samples_per_pixel"] = spp;
    stats["generation"] = gen;
    stats["kind"] = kind;
    std::lock_guard state(stateMutex);
    lastStats = std::move(stats);
    return out;
  }

  // The size and spp of an image request: the scene's unless the query gives them.
  std::tuple<int, int, int> frameSize(const httplib::Request& req) {
    ImageDesc image;
    {
      std::lock_guard state(stateMutex);
      image = scene.image;
    }
    const int fallbackW = std::min(image.width, kMaxViewImageSide);
    const int fallbackH = std::min(image.height, kMaxViewImageSide);
    return {intParam(req, "width", 1, kMaxViewImageSide, fallbackW),
            intParam(req, "height", 1, kMaxViewImageSide, fallbackH),
            intParam(req, "spp", 1, static_cast<int>(kMaxSamplesPerPixel), image.samplesPerPixel)};
  }

  void sendPng(httplib::Response& res, const Frame& frame) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Isospline-Generation", std::to_string(frame.generation));
    res.set_content(frame.png, "image/png");
  }

  // GET /api/image.png: full quality, never cancelled by other requests (only by shutdown).
  void getImage(const httplib::Request& req, httplib::Response& res) {
    const auto [w, h, spp] = frameSize(req);
    sendPng(res, render(w, h, spp, &stopping, "image"));
  }

  // GET /api/frame.png: a progressive frame; the next frame request or scene change cancels it.
  void getFrame(const httplib::Request& req, httplib::Response& res) {
    const auto [w, h, spp] = frameSize(req);
    auto cancel = std::make_shared<std::atomic<bool>>(false);
    {
      std::lock_guard lock(frameMutex);
      if (frameCancel) frameCancel->store(true);
      frameCancel = cancel;
    }
    if (stopping) cancel->store(true);
    Frame frame = render(w, h, spp, cancel.get(), "frame");
    sendPng(res, frame);
  }

  void getScene(const httplib::Request&, httplib::Response& res) {
    std::string text;
    uint64_t gen;
    {
      std::lock_guard state(stateMutex);
      text = sceneJsonText;
      gen = generation;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Isospline-Generation", std::to_string(gen));
    res.set_content(text, "application/json");
  }

  // POST /api/scene: merge, check with the scene parser, then rebuild what changed.
  void postScene(const httplib::Request& req, httplib::Response& res) {
    std::lock_guard write(writeMutex);
    const json patch = json::parse(req.body, nullptr, false, true);
    if (patch.is_discarded()) {
      try {
        parseScene(req.body, "request");  // the parser's own syntax message, with line and column
      } catch (const Error& e) {
        throw HttpError{400, e.what()};
      }
      throw HttpError{400, "request: not valid JSON"};
    }
    SceneDesc current;
    {
      std::lock_guard state(stateMutex);
      current = scene;
    }
    json currentJson = sceneToJson(current);
    json merged = mergeScenePatch(currentJson, patch);
    if (merged["volume"] != currentJson["volume"])
      throw HttpError{400, "request: /volume: the volume cannot be changed through the API (start the viewer "
                           "with another scene or --volume)"};
    SceneDesc next = parseScene(merged.dump(), "request");
    next.file = current.file;
    next.threads = current.threads;
    checkSceneFiles(next);
    cancelFrame();
    std::string text = sceneText(next);
    uint64_t gen;
    {
      std::unique_lock lock(renderMutex);
      try {
        renderer->setScene(next);
      } catch (const Error&) {
        renderer->setScene(current);  // what was built before; it built then
        throw;
      }
      std::lock_guard state(stateMutex);
      scene = next;
      sceneJsonText = text;
      gen = ++generation;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Isospline-Generation", std::to_string(gen));
    res.set_content(text, "application/json");
  }

  // GET /api/camera: the camera as eye / look_at (an auto camera resolved for the scene's image).
  void getCamera(const httplib::Request&, httplib::Response& res) {
    SceneDesc s;
    {
      std::lock_guard state(stateMutex);
      s = scene;
    }
    if (s.camera.type == CameraType::Auto)
      s.camera = resolveAutoCamera(s.camera, s.image.width, s.image.height, renderer->volume().worldBounds());
    sendJson(res, 200, sceneToJson(s)["camera"]);
  }

  // Every request: the Host header, then the token, then the body size; before the body is read.
  httplib::Server::HandlerResponse admit(const httplib::Request& req, httplib::Response& res) {
    if (!hostAllowed(req.get_header_value("Host"), options.host, port)) {
      sendError(res, 403, "forbidden: the Host header must name this server (" + url() + ")");
      return httplib::Server::HandlerResponse::Handled;
    }
    if (!options.token.empty()) {
      std::string given;
      const std::string auth = req.get_header_value("Authorization");
      if (auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
      else if (req.has_param("token")) given = req.get_param_value("token");
      else given = cookieValue(req.get_header_value("Cookie"), kTokenCookie);
      if (!sameToken(options.token, given)) {
        res.set_header("WWW-Authenticate", "Bearer realm=\"isospline\"");
        sendError(res, 401, given.empty() ? "unauthorized: this viewer needs its token (Authorization: Bearer T, "
                                            "or ?token=T on the page's address)"
                                          : "unauthorized: wrong token");
        return httplib::Server::HandlerResponse::Handled;
      }
      // The page's first load carries ?token=: keep it in a cookie for its images and requests.
      if (req.has_param("token"))
        res.set_header("Set-Cookie", std::string(kTokenCookie) + "=" + options.token +
                                         "; Path=/; HttpOnly; SameSite=Strict");
    }
    if (req.has_header("Content-Length")) {
      const std::string text = req.get_header_value("Content-Length");
      unsigned long long length = 0;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), length);
      if (ec != std::errc() || end != text.data() + text.size() || length > kMaxRequestBody) {
        sendError(res, 413, "request body larger than 1 MiB");
        res.set_header("Connection", "close");
        return httplib::Server::HandlerResponse::Handled;
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  }

  template <class Fn>
  httplib::Server::Handler guarded(Fn fn) {
    return [this, fn](const httplib::Request& req, httplib::Response& res) {
      try {
        (this->*fn)(req, res);
      } catch (const HttpError& e) {
        sendError(res, e.status, e.message);
      } catch (const RenderCancelled&) {
        sendError(res, stopping ? 503 : 409,
                  stopping ? "the viewer is shutting down" : "cancelled: a newer request replaced this frame");
      } catch (const Error& e) {
        sendError(res, 400, e.what());
      } catch (const std::bad_alloc&) {
        sendError(res, 500, "out of memory");
      } catch (const std::exception& e) {
        sendError(res, 500, e.what());
      }
    };
  }

  void page(httplib::Response& res, std::string_view text, const char* type) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_content(std::string(text), type);
  }

  void routes() {
    http.new_task_queue = [] { return new httplib::ThreadPool(kHttpThreads); };
    http.set_payload_max_length(kMaxRequestBody);
    http.set_keep_alive_timeout(2);  // bounds how long shutdown waits for idle connections
    http.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) { return admit(req, res); });
    http.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      page(res, page::index_html, "text/html; charset=utf-8");
    });
    http.Get("/viewer.js", [this](const httplib::Request&, httplib::Response& res) {
      page(res, page::viewer_js, "application/javascript; charset=utf-8");
    });
    http.Get("/viewer.css", [this](const httplib::Request&, httplib::Response& res) {
      page(res, page::viewer_css, "text/css; charset=utf-8");
    });
    http.Get("/api/scene", guarded(&Impl::getScene));
    http.Post("/api/scene", guarded(&Impl::postScene));
    http.Get("/api/image.png", guarded(&Impl::getImage));
    http.Get("/api/frame.png", guarded(&Impl::getFrame));
    http.Get("/api/camera", guarded(&Impl::getCamera));
    http.Get("/api/stats", [this](const httplib::Request&, httplib::Response& res) {
      std::lock_guard state(stateMutex);
      sendJson(res, 200, lastStats);
    });
    http.Get("/api/volume", [this](const httplib::Request&, httplib::Response& res) {
      sendJson(res, 200, volumeInfo);
    });
    http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      if (res.body.empty()) {
        const int status = res.status;
        sendError(res, status, status == 404   ? "no such endpoint"
                               : status == 413 ? "request body larger than 1 MiB"
                                               : "bad request (HTTP " + std::to_string(status) + ")");
      }
    });
  }

  std::string url() const {
    const bool v6 = options.host.find(':') != std::string::npos;
    return "http://" + (v6 ? "[" + options.host + "]" : options.host) + ":" + std::to_string(port) + "/";
  }
};

ViewServer::ViewServer(const SceneDesc& scene, ViewOptions options)
    : impl_(std::make_unique<Impl>(scene, std::move(options))) {}

ViewServer::~ViewServer() = default;

int ViewServer::bind() {
  Impl& m = *impl_;
  if (m.options.port == 0) {
    m.port = m.http.bind_to_any_port(m.options.host);
  } else {
    m.port = m.http.bind_to_port(m.options.host, m.options.port) ? m.options.port : -1;
  }
  if (m.port <= 0)
    throw Error(m.options.host + ":" + std::to_string(m.options.port),
                "cannot listen there (address in use, or not an address of this machine)");
  return m.port;
}

std::string ViewServer::url() const { return impl_->url(); }

void ViewServer::run() {
  if (!impl_->stopping) impl_->http.listen_after_bind();
  impl_->done = true;
}

void ViewServer::stop() {
  impl_->stopping = true;
  impl_->cancelFrame();
  impl_->http.stop();
}

bool ViewServer::finished() const { return impl_->done; }

}  // namespace isospline::view
