// The viewer's HTTP server: the page (embedded in the binary) and the JSON/PNG API over one
// Renderer (docs in README.md, "Viewer"). Renders take the renderer shared, scene changes take it
// exclusive; a new progressive frame, or a scene change, cancels the frame in flight.
#pragma once

#include <memory>
#include <string>

#include "isospline/scene/scene_desc.h"

namespace isospline::view {

// The largest image side /api/image.png and /api/frame.png render, and the largest request body.
constexpr int kMaxViewImageSide = 8192;
constexpr std::size_t kMaxRequestBody = std::size_t{1} << 20;

struct ViewOptions {
  std::string host = "127.0.0.1";
  int port = 8080;     // 0: the system picks one
  std::string token;   // required on every request when not empty
};

class ViewServer {
 public:
  // Loads the volume and builds the renderer (the slow part: setup stages go to a progress bar
  // on a terminal).
  ViewServer(const SceneDesc& scene, ViewOptions options);
  ~ViewServer();
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  // Binds the address; returns the port (the chosen one for port 0). Throws Error on failure.
  int bind();
  // "http://HOST:PORT/" (IPv6 hosts in brackets).
  std::string url() const;
  // Serves until stop(); returns at once if stop() came first.
  void run();
  // From any thread: refuses new work, cancels renders in flight and ends run(). Call repeatedly
  // until finished(): a stop that races the start of run() may be missed by the HTTP library.
  void stop();
  bool finished() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace isospline::view
