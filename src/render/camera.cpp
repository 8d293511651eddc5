#include "isospline/render/camera.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "isospline/core/error.h"

namespace isospline {

namespace {
constexpr double kDegrees = std::numbers::pi / 180.0;

// The frame of the pinned model; `up` parallel to the view direction is an error for explicit
// cameras (auto cameras never get there: their elevation is clamped).
void viewFrame(const Vec3& eye, const Vec3& lookAt, const Vec3& up, Vec3& forward, Vec3& right, Vec3& trueUp) {
  forward = normalize(lookAt - eye);
  if (!(length(lookAt - eye) > 0) || !isFinite(forward)) throw Error("camera", "eye and look_at coincide");
  right = normalize(cross(forward, up));
  if (!(length(cross(forward, up)) > 1e-12 * length(up)) || !isFinite(right))
    throw Error("camera", "up is parallel to the viewing direction (or zero)");
  trueUp = cross(right, forward);
}

// Embree's rays are float and must stay within its validity bounds (|origin| < 1.8e18); an eye
// far beyond the volume also puts the surface below float resolution. Refused by key name.
void checkCameraScale(const CameraDesc& desc, const std::pair<Vec3, Vec3>& worldBox) {
  constexpr double kMaxRadii = 1e6;
  const std::pair<const char*, Vec3> keys[] = {{"camera.eye", desc.eye}, {"camera.look_at", desc.lookAt}, {"camera.up", desc.up}};
  for (const auto& [key, v] : keys)
    if (!isFinite(v)) throw Error(key, "is not finite");
  if (!isFinite(worldBox.first) || !isFinite(worldBox.second)) return;
  const Vec3 centre = (worldBox.first + worldBox.second) * 0.5;
  const double radius = 0.5 * length(worldBox.second - worldBox.first);
  if (!(radius > 0)) return;
  for (const auto& [key, v] : {keys[0], keys[1]})
    if (length(v - centre) > kMaxRadii * radius)
      throw Error(key, "lies more than 1e6 volume radii (" + std::to_string(kMaxRadii * radius) +
                           " world units) from the volume: float32 rays cannot resolve the surface from there");
}

uint64_t mix64(uint64_t z) {
  // splitmix64's finaliser: a bijective avalanche of the packed pixel/sample/dimension key.
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
}  // namespace

CameraDesc resolveAutoCamera(const CameraDesc& desc, int width, int height, const std::pair<Vec3, Vec3>& worldBox) {
  CameraDesc out = desc;
  out.type = CameraType::Perspective;
  const Vec3 centre = (worldBox.first + worldBox.second) * 0.5;
  const double radius = std::max(0.5 * length(worldBox.second - worldBox.first), 1e-12);
  if (!(desc.zoom > 0)) throw Error("camera", "zoom must be positive");
  if (!(desc.fov > 0 && desc.fov < 180)) throw Error("camera", "fov must lie in (0, 180) degrees");
  // Straight up or down makes up = +z parallel to the view: stop just short of the pole.
  const double elevation = std::clamp(desc.elevation, -89.9, 89.9) * kDegrees;
  const double azimuth = desc.azimuth * kDegrees;
  const Vec3 towardsEye{std::cos(elevation) * std::sin(azimuth), -std::cos(elevation) * std::cos(azimuth),
                        std::sin(elevation)};
  const double tanHalfV = std::tan(0.5 * desc.fov * kDegrees);
  const double tanHalfH = tanHalfV * double(width) / double(height);
  const double halfAngle = std::atan(std::min(tanHalfV, tanHalfH));
  // The sphere of radius R seen from distance D subtends asin(R / D): fit it in the smaller half-fov.
  const double distance = radius / std::sin(halfAngle) / desc.zoom;
  out.eye = centre + towardsEye * distance;
  out.lookAt = centre;
  out.up = {0, 0, 1};
  return out;
}

Camera::Camera(const CameraDesc& descIn, int width, int height, const std::pair<Vec3, Vec3>& worldBox)
    : width_(width), height_(height) {
  if (width <= 0 || height <= 0) throw Error("image", "width and height must be positive");
  const CameraDesc desc = descIn.type == CameraType::Auto ? resolveAutoCamera(descIn, width, height, worldBox) : descIn;
  orthographic_ = desc.type == CameraType::Orthographic;
  checkCameraScale(desc, worldBox);
  eye_ = desc.eye;
  viewFrame(desc.eye, desc.lookAt, desc.up, forward_, right_, up_);
  aspect_ = double(width) / double(height);
  if (orthographic_) {
    if (!(desc.height > 0)) throw Error("camera", "orthographic height must be positive");
    viewHeight_ = desc.height;
  } else {
    if (!(desc.fov > 0 && desc.fov < 180)) throw Error("camera", "fov must lie in (0, 180) degrees");
    tanHalf_ = std::tan(0.5 * desc.fov * kDegrees);
  }
}

Ray Camera::generate(double px, double py) const {
  Ray ray;
  generate(px, py, ray);
  return ray;
}

void Camera::generate(double px, double py, Ray& ray) const {
  const double sx = 2.0 * px / width_ - 1.0;   // -1 at the left edge, +1 at the right
  const double sy = 1.0 - 2.0 * py / height_;  // +1 at the top row (y = 0)
  if (orthographic_) {
    const double half = 0.5 * viewHeight_;
    ray.origin = eye_ + (right_ * (sx * aspect_) + up_ * sy) * half;
    ray.direction = forward_;
    return;
  }
  const double u = sx * aspect_ * tanHalf_, v = sy * tanHalf_;
  ray.origin = eye_;
  ray.direction = normalize(forward_ + right_ * u + up_ * v);
}

std::optional<std::pair<double, double>> Camera::project(const Vec3& p) const {
  const Vec3 d = p - eye_;
  double sx = 0, sy = 0;
  if (orthographic_) {
    const double half = 0.5 * viewHeight_;
    sx = dot(d, right_) / (half * aspect_);
    sy = dot(d, up_) / half;
  } else {
    const double z = dot(d, forward_);
    if (!(z > 0)) return std::nullopt;
    sx = dot(d, right_) / (z * aspect_ * tanHalf_);
    sy = dot(d, up_) / (z * tanHalf_);
  }
  return std::pair{(sx + 1.0) * 0.5 * width_, (1.0 - sy) * 0.5 * height_};
}

double pixelRandom(int x, int y, int sample, int dimension) {
  // Chained, not packed into one key: packed bit fields overlap once an index outgrows its field
  // (dimension 18 of sample 0 was dimension 2 of sample 1), and AO uses many dimensions.
  const uint64_t pixel = mix64((uint64_t(uint32_t(x)) << 32) | uint32_t(y));
  const uint64_t h = mix64(mix64(pixel + uint32_t(sample)) + uint32_t(dimension));
  return double(h >> 11) * 0x1.0p-53;  // 53 random bits in [0, 1)
}

std::pair<double, double> pixelSample(int x, int y, int s, int count) {
  if (count <= 1) return {x + 0.5, y + 0.5};
  const int columns = int(std::ceil(std::sqrt(double(count))));
  const int rows = (count + columns - 1) / columns;
  const int cx = s % columns, cy = s / columns;
  return {x + (cx + pixelRandom(x, y, s, 0)) / columns, y + (cy + pixelRandom(x, y, s, 1)) / rows};
}

}  // namespace isospline
