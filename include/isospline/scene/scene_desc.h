// Everything one render needs, as plain data (docs/scenes.md names its JSON keys; the parser in
// scene_io.h fills this struct and the command line overrides it). The renderer consumes it.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "isospline/volume/generators.h"
#include "isospline/core/math.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/volume_io.h"

namespace isospline {

enum class SurfaceGeometry { Implicit, Mesh };
enum class Accel { Embree, Dda, March };
enum class CameraType { Perspective, Orthographic, Auto };
enum class LightType { Headlight, Directional };

struct VolumeDesc {
  std::optional<std::string> path;           // a file (resolved against the scene's folder)
  std::optional<GeneratorOptions> generator;  // or a generator
  LoadOptions load;                           // raw options, allow_nonfinite
  Reconstruction reconstruction = Reconstruction::BSplineInterp;
  Boundary boundary = Boundary::Mirror;
};

// The largest MeshDesc::refine the scene parser and the mesh commands accept: 64^3 refined cells
// per voxel is already far past the spline's own accuracy.
constexpr int kMaxMeshRefine = 64;

struct MeshDesc {
  int refine = 1;      // samples per voxel edge for marching cubes on the spline, 1..kMaxMeshRefine
  bool snap = false;   // vertices on the spline surface by a 1-D root solve
  bool smoothNormals = true;  // "normals": "smooth" | "flat"
};

struct SurfaceDesc {
  double iso = 0.5;
  Vec3 color{0.8, 0.8, 0.8};  // linear RGB 0..1
  double opacity = 1.0;
  SurfaceGeometry geometry = SurfaceGeometry::Implicit;
};

struct ClipDesc {
  std::optional<std::array<Vec3, 2>> box;     // world space [lo, hi]
  std::vector<std::array<double, 4>> planes;  // keep n.p + d >= 0
};

struct CameraDesc {
  CameraType type = CameraType::Auto;
  Vec3 eye{0, -4, 0}, lookAt{0, 0, 0}, up{0, 0, 1};
  double fov = 35.0;     // vertical, degrees (perspective)
  double height = 2.0;   // view height in world units (orthographic)
  double azimuth = 30.0, elevation = 25.0, zoom = 1.0;  // auto
};

struct LightDesc {
  LightType type = LightType::Headlight;
  Vec3 direction{0, 0, -1};  // direction the light travels (directional)
  Vec3 color{1, 1, 1};
  double intensity = 1.0;
};

struct AmbientOcclusionDesc {
  int samples = 0;  // 0: off
  double radius = 1.0;
};

struct ImageDesc {
  int width = 512, height = 512;
  int samplesPerPixel = 1;
};

// The AOVs an EXR output can carry, in channel order (film.h names their channels).
inline constexpr std::array<std::string_view, 4> kAovNames{"depth", "normal", "position", "cell"};

struct OutputDesc {
  std::string path = "out.png";
  std::vector<std::string> aovs;  // some of kAovNames (EXR only); empty: all of them
};

struct SceneDesc {
  std::string file;  // the scene file, for error messages ("" for the built-in default)
  VolumeDesc volume;
  std::vector<SurfaceDesc> surfaces{SurfaceDesc{}};
  MeshDesc mesh;
  ClipDesc clip;
  NormalMode normals = NormalMode::Analytic;
  Accel accel = Accel::Embree;
  CameraDesc camera;
  std::vector<LightDesc> lights{LightDesc{}};
  bool shadows = false;
  AmbientOcclusionDesc ambientOcclusion;
  Vec3 background{0.08, 0.08, 0.1};
  ImageDesc image;
  OutputDesc output;
  int threads = 0;  // 0: all cores
};

// The built-in default: Marschner-Lobb 64^3, interpolation spline, analytic normals, iso 0.5.
SceneDesc defaultScene();

}  // namespace isospline
