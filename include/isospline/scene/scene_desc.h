// Everything one render needs, as plain data (docs/scenes.md names its JSON keys; the parser in
// scene_io.h fills this struct and the command line overrides it). The renderer consumes it.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/core/names.h"
#include "isospline/field/field_options.h"
#include "isospline/mesh/mesh_options.h"
#include "isospline/trace/bvh_quality.h"
#include "isospline/volume/generator_options.h"
#include "isospline/volume/load_options.h"

namespace isospline {

enum class SurfaceGeometry { Implicit, Mesh };
enum class Accel { Embree, Dda, March };
enum class CameraType { Perspective, Orthographic, Auto };
enum class LightType { Headlight, Directional };

// Spellings in scene files and options, in the order docs/scenes.md lists them (core/names.h).
inline constexpr std::array<NamedValue<SurfaceGeometry>, 2> kGeometryNames{{
    {"implicit", SurfaceGeometry::Implicit},
    {"mesh", SurfaceGeometry::Mesh},
}};
inline constexpr std::array<NamedValue<Accel>, 3> kAccelNames{{
    {"embree", Accel::Embree},
    {"dda", Accel::Dda},
    {"march", Accel::March},
}};
inline constexpr std::array<NamedValue<CameraType>, 3> kCameraTypeNames{{
    {"perspective", CameraType::Perspective},
    {"orthographic", CameraType::Orthographic},
    {"auto", CameraType::Auto},
}};
inline constexpr std::array<NamedValue<LightType>, 2> kLightTypeNames{{
    {"headlight", LightType::Headlight},
    {"directional", LightType::Directional},
}};

struct VolumeDesc {
  std::optional<std::string> path;           // a file (resolved against the scene's folder)
  std::optional<GeneratorOptions> generator;  // or a generator
  LoadOptions load;                           // raw options, allow_nonfinite
  Reconstruction reconstruction = Reconstruction::BSplineInterp;
  Boundary boundary = Boundary::Mirror;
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
  MeshDesc mesh;  // mesh/mesh_options.h: MeshOptions (refine up to kMaxMeshRefine, snap, normals)
  ClipDesc clip;
  NormalMode normals = NormalMode::Analytic;
  Accel accel = Accel::Embree;
  BvhQuality bvhQuality = BvhQuality::Auto;  // trace/bvh_quality.h; docs/renderer.md weighs it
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

// The colour of surface `index` when the scene gives none: a light grey first, then well
// separated hues (cycling after eight).
Vec3 surfacePalette(std::size_t index);

// Replaces the isovalues of scene.surfaces in order, keeping their colours, opacities and
// geometries; fewer values drop the surfaces left over, more add surfaces coloured from
// surfacePalette(). `what` names the option or key in the error for an empty list (`--iso`).
void replaceIsovalues(SceneDesc& scene, const std::vector<double>& isovalues, const std::string& what);

}  // namespace isospline
