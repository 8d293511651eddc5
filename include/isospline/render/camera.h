// The pinned camera model (docs/conventions.md, "Camera model"): perspective and orthographic,
// pixel (x, y) with y = 0 the top row, 1 sample per pixel through the pixel centre, stratified
// jitter with a per-pixel deterministic seed beyond that. `auto` orbits the volume's world bounding
// box.
#pragma once

#include <cstdint>
#include <optional>
#include <utility>

#include "isospline/core/ray.h"
#include "isospline/scene/scene_desc.h"

namespace isospline {

class Camera {
 public:
  // Resolves `desc` for a width x height image; `worldBox` (lo, hi) is what `auto` frames.
  // Throws Error("camera", ...) for a degenerate eye/look-at/up or a non-positive fov/height.
  Camera(const CameraDesc& desc, int width, int height, const std::pair<Vec3, Vec3>& worldBox);

  // The ray through continuous image coordinates (px, py): pixel (x, y)'s centre is
  // (x + 0.5, y + 0.5).
  Ray generate(double px, double py) const;
  // The same ray written into `ray`: a packet's lanes take it in place (copied from a returned
  // Ray, its 16-byte loads waited for the 8-byte stores that had just written it).
  void generate(double px, double py, Ray& ray) const;
  // The inverse: the continuous image coordinates whose ray passes through world point p, or
  // nullopt for a perspective camera when p does not lie in front of the eye.
  std::optional<std::pair<double, double>> project(const Vec3& p) const;

  bool orthographic() const { return orthographic_; }
  const Vec3& eye() const { return eye_; }
  const Vec3& forward() const { return forward_; }
  const Vec3& right() const { return right_; }
  const Vec3& up() const { return up_; }

 private:
  bool orthographic_ = false;
  int width_, height_;
  Vec3 eye_, forward_, right_, up_;
  double tanHalf_ = 1, viewHeight_ = 2, aspect_ = 1;
};

// The auto camera's eye for a world box: it looks at the box centre from azimuth/elevation
// (degrees; azimuth 0 sits on the -y side looking along +y, positive azimuth turns
// counter-clockwise about +z, elevation above the xy-plane) at the distance where the bounding
// sphere fills the smaller field of view, divided by zoom.
CameraDesc resolveAutoCamera(const CameraDesc& desc, int width, int height, const std::pair<Vec3, Vec3>& worldBox);

// Deterministic per-pixel random numbers (a 64-bit mix of pixel, sample and dimension), so the
// image is the same bytes whatever the thread count and tile order.
double pixelRandom(int x, int y, int sample, int dimension);

// Sample `s` of `count` in pixel (x, y): the centre for count == 1, else a jittered point in
// stratum s of a ceil(sqrt(count)) x ceil(count / that) grid.
std::pair<double, double> pixelSample(int x, int y, int s, int count);

}  // namespace isospline
