// Scene JSON <-> SceneDesc.
//
// Parsing is strict in the way Tungsten's JSON scenes are: every object is read through an
// ObjectReader that records which keys it asked for, so an unknown (misspelt) key is an error
// naming its JSON pointer instead of being ignored. Keys that only apply to one variant (a
// perspective camera's fov, a sphere generator's radius) are unknown for the other variants.
#include "isospline/scene/scene_io.h"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <utility>

#include "isospline/core/error.h"
#include "isospline/core/names.h"
#include "isospline/scene/scene_checks.h"

namespace isospline {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// ---- the strict object reader -----------------------------------------------------------------

// The JSON pointer of array element `index` under `pointer`.
std::string element(const std::string& pointer, std::size_t index) { return fmt::format("{}/{}", pointer, index); }

std::string escapePointerToken(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') out += "~0";
    else if (c == '/') out += "~1";
    else out += c;
  }
  return out;
}

struct Context {
  std::string file;   // the name errors show ("scene" for text without a file)
  fs::path folder;    // relative paths resolve against it
  std::string given;  // SceneDesc::file: the name as given, possibly empty

  // What errors at `pointer` name: "scene.json: /image/width".
  std::string subject(const std::string& pointer) const {
    return fmt::format("{}: {}", file, pointer.empty() ? std::string("/") : pointer);
  }
  [[noreturn]] void fail(const std::string& pointer, const std::string& why) const {
    throw Error(subject(pointer), why);
  }
};

std::string typeDescription(const json& j) {
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  if (j.is_array()) return "an array";
  if (j.is_object()) return "an object";
  return "null";
}

class ObjectReader {
 public:
  ObjectReader(const Context& ctx, const json& object, std::string pointer)
      : ctx_(ctx), object_(object), pointer_(std::move(pointer)) {
    if (!object_.is_object()) ctx_.fail(pointer_, "must be an object, not " + typeDescription(object_));
  }

  std::string at(const std::string& key) const { return pointer_ + "/" + escapePointerToken(key); }
  const std::string& pointer() const { return pointer_; }
  const Context& context() const { return ctx_; }
  bool has(const std::string& key) const { return object_.contains(key); }

  const json* optional(const std::string& key) {
    known_.push_back(key);
    auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }
  const json& required(const std::string& key, const std::string& why = "") {
    const json* j = optional(key);
    if (!j) ctx_.fail(at(key), why.empty() ? std::string("missing required key") : fmt::format("missing required key ({})", why));
    return *j;
  }

  // Any key not asked for is unknown: most likely a typo, which must not pass silently.
  void finish() const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (std::find(known_.begin(), known_.end(), it.key()) != known_.end()) continue;
      std::string list;
      for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
      ctx_.fail(at(it.key()), list.empty() ? std::string("unknown key") : fmt::format("unknown key (expected one of: {})", list));
    }
  }

 private:
  const Context& ctx_;
  const json& object_;
  std::string pointer_;
  std::vector<std::string> known_;
};

double readNumber(const Context& ctx, const json& j, const std::string& ptr) {
  if (!j.is_number()) ctx.fail(ptr, "must be a number, not " + typeDescription(j));
  return checkFinite(j.get<double>(), ctx.subject(ptr));
}

double readNumberIn(const Context& ctx, const json& j, const std::string& ptr, double lo, double hi,
                    bool openLo, bool openHi, const std::string& rule) {
  double v = readNumber(ctx, j, ptr);
  if ((openLo ? v <= lo : v < lo) || (openHi ? v >= hi : v > hi)) ctx.fail(ptr, rule + ", got " + formatNumber(v));
  return v;
}

double readPositive(const Context& ctx, const json& j, const std::string& ptr) {
  return checkPositive(readNumber(ctx, j, ptr), ctx.subject(ptr));
}

int64_t readInt(const Context& ctx, const json& j, const std::string& ptr, int64_t lo, int64_t hi) {
  if (!j.is_number_integer()) ctx.fail(ptr, integerRule(lo, hi) + ", not " + typeDescription(j));
  if (j.is_number_unsigned() && j.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX))
    ctx.fail(ptr, integerRule(lo, hi));
  return checkInteger(j.get<int64_t>(), lo, hi, ctx.subject(ptr));
}

bool readBool(const Context& ctx, const json& j, const std::string& ptr) {
  if (!j.is_boolean()) ctx.fail(ptr, "must be true or false, not " + typeDescription(j));
  return j.get<bool>();
}

std::string readString(const Context& ctx, const json& j, const std::string& ptr) {
  if (!j.is_string()) ctx.fail(ptr, "must be a string, not " + typeDescription(j));
  std::string s = j.get<std::string>();
  if (s.empty()) ctx.fail(ptr, "must not be empty");
  return s;
}

template <class Table>
NamedValueType<Table> readChoice(const Context& ctx, const json& j, const std::string& ptr, const Table& table) {
  if (!j.is_string()) ctx.fail(ptr, choiceRule(table) + ", not " + typeDescription(j));
  return parseChoice(table, j.get<std::string>(), ctx.subject(ptr));
}

const json& readArray(const Context& ctx, const json& j, const std::string& ptr, std::size_t size,
                      const std::string& what) {
  if (!j.is_array() || (size && j.size() != size)) ctx.fail(ptr, "must be " + what);
  return j;
}

Vec3 readVec3(const Context& ctx, const json& j, const std::string& ptr) {
  readArray(ctx, j, ptr, 3, "an array of 3 numbers [x, y, z]");
  Vec3 v;
  for (int i = 0; i < 3; ++i) v[i] = readNumber(ctx, j[i], element(ptr, i));
  return v;
}

Vec3 readNonZeroVec3(const Context& ctx, const json& j, const std::string& ptr) {
  Vec3 v = readVec3(ctx, j, ptr);
  if (length(v) == 0) ctx.fail(ptr, "must not be the zero vector");
  return v;
}

// Linear RGB; `maxComponent` 1 for surface and background colours, unbounded for light colours.
Vec3 readColor(const Context& ctx, const json& j, const std::string& ptr, bool unitRange) {
  readArray(ctx, j, ptr, 3, "an array of 3 numbers [r, g, b]");
  Vec3 c;
  for (int i = 0; i < 3; ++i) {
    std::string p = element(ptr, i);
    c[i] = unitRange ? readNumberIn(ctx, j[i], p, 0, 1, false, false, "must be a number from 0 to 1")
                     : readNumberIn(ctx, j[i], p, 0, HUGE_VAL, false, false, "must be a non-negative number");
  }
  return c;
}

// ---- the sections of a scene ------------------------------------------------------------------

RawOptions readRaw(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  RawOptions raw;
  const json& dims = readArray(ctx, r.required("dims"), r.at("dims"), 3, "an array of 3 positive integers");
  for (int i = 0; i < 3; ++i)
    raw.dims[i] = readInt(ctx, dims[i], element(r.at("dims"), i), 1, INT32_MAX);
  const json& type = r.required("type");
  if (!type.is_string() || !parseVoxelType(type.get<std::string>()))
    ctx.fail(r.at("type"), "must be one of uint8, int8, uint16, int16, uint32, int32, float32, float64");
  raw.type = *parseVoxelType(type.get<std::string>());
  if (const json* e = r.optional("endian")) {
    std::string endian = e->is_string() ? e->get<std::string>() : "";
    if (endian != "little" && endian != "big") ctx.fail(r.at("endian"), "must be little or big");
    raw.bigEndian = endian == "big";
  }
  if (const json* s = r.optional("spacing")) {
    raw.spacing = readVec3(ctx, *s, r.at("spacing"));
    for (int i = 0; i < 3; ++i)
      if (!(raw.spacing[i] > 0)) ctx.fail(element(r.at("spacing"), i), "must be a positive number");
  }
  if (const json* o = r.optional("offset")) raw.offset = static_cast<uint64_t>(readInt(ctx, *o, r.at("offset"), 0, INT64_MAX));
  r.finish();
  return raw;
}

VolumeDesc readVolume(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  VolumeDesc v;
  bool hasPath = r.has("path"), hasGenerator = r.has("generator");
  if (hasPath == hasGenerator)
    ctx.fail(ptr, hasPath ? "give either \"path\" or \"generator\", not both" : "needs \"path\" (a file) or \"generator\"");
  if (hasPath) {
    v.path = resolvePath(ctx.folder, readString(ctx, *r.optional("path"), r.at("path"))).string();
    if (const json* raw = r.optional("raw")) v.load.raw = readRaw(ctx, *raw, r.at("raw"));
    if (const json* a = r.optional("allow_nonfinite")) v.load.allowNonfinite = readBool(ctx, *a, r.at("allow_nonfinite"));
  } else {
    GeneratorOptions g;
    g.kind = readChoice(ctx, *r.optional("generator"), r.at("generator"), kGeneratorKinds);
    if (const json* s = r.optional("size")) g.size = readInt(ctx, *s, r.at("size"), 2, kMaxGeneratorSize);
    if (g.kind == "marschner-lobb") {
      if (const json* a = r.optional("alpha")) g.alpha = readNumber(ctx, *a, r.at("alpha"));
      if (const json* f = r.optional("fM")) g.fM = readNumber(ctx, *f, r.at("fM"));
    } else if (g.kind == "sphere") {
      if (const json* rad = r.optional("radius")) g.radius = readPositive(ctx, *rad, r.at("radius"));
    } else {
      if (const json* ring = r.optional("ring")) g.ring = readPositive(ctx, *ring, r.at("ring"));
      if (const json* tube = r.optional("tube")) g.tube = readPositive(ctx, *tube, r.at("tube"));
    }
    if (const json* n = r.optional("noise"))
      g.noise = readNumberIn(ctx, *n, r.at("noise"), 0, HUGE_VAL, false, false, "must be a non-negative number");
    if (const json* s = r.optional("seed")) g.seed = static_cast<uint64_t>(readInt(ctx, *s, r.at("seed"), 0, INT64_MAX));
    v.generator = g;
  }
  r.finish();
  return v;
}

SurfaceDesc readSurface(const Context& ctx, const json& j, const std::string& ptr, std::size_t index) {
  ObjectReader r(ctx, j, ptr);
  SurfaceDesc s;
  s.iso = readNumber(ctx, r.required("iso"), r.at("iso"));
  s.color = surfacePalette(index);
  if (const json* c = r.optional("color")) s.color = readColor(ctx, *c, r.at("color"), true);
  if (const json* o = r.optional("opacity"))
    s.opacity = readNumberIn(ctx, *o, r.at("opacity"), 0, 1, true, false, "must be a number in (0, 1]");
  if (const json* g = r.optional("geometry")) s.geometry = readChoice(ctx, *g, r.at("geometry"), kGeometryNames);
  r.finish();
  return s;
}

MeshDesc readMesh(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  MeshDesc m;
  if (const json* f = r.optional("refine")) m.refine = static_cast<int>(readInt(ctx, *f, r.at("refine"), 1, kMaxMeshRefine));
  if (const json* s = r.optional("snap")) m.snap = readBool(ctx, *s, r.at("snap"));
  if (const json* n = r.optional("normals")) {
    std::string mode = n->is_string() ? n->get<std::string>() : "";
    if (mode != "smooth" && mode != "flat") ctx.fail(r.at("normals"), "must be smooth or flat");
    m.smoothNormals = mode == "smooth";
  }
  r.finish();
  return m;
}

ClipDesc readClip(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  ClipDesc c;
  if (const json* box = r.optional("box")) {
    std::string p = r.at("box");
    readArray(ctx, *box, p, 2, "[[x0, y0, z0], [x1, y1, z1]]");
    std::array<Vec3, 2> b{readVec3(ctx, (*box)[0], p + "/0"), readVec3(ctx, (*box)[1], p + "/1")};
    for (int i = 0; i < 3; ++i)
      if (!(b[0][i] < b[1][i])) ctx.fail(p, "the first corner must be below the second on every axis");
    c.box = b;
  }
  if (const json* planes = r.optional("planes")) {
    std::string p = r.at("planes");
    readArray(ctx, *planes, p, 0, "an array of planes [nx, ny, nz, d]");
    for (std::size_t i = 0; i < planes->size(); ++i) {
      std::string pi = element(p, i);
      readArray(ctx, (*planes)[i], pi, 4, "a plane [nx, ny, nz, d] (keeps n.p + d >= 0)");
      std::array<double, 4> plane{};
      for (int k = 0; k < 4; ++k) plane[k] = readNumber(ctx, (*planes)[i][k], element(pi, k));
      if (plane[0] == 0 && plane[1] == 0 && plane[2] == 0) ctx.fail(pi, "the normal (nx, ny, nz) must not be zero");
      c.planes.push_back(plane);
    }
  }
  r.finish();
  return c;
}

void readFov(ObjectReader& r, CameraDesc& c) {
  if (const json* f = r.optional("fov"))
    c.fov = readNumberIn(r.context(), *f, r.at("fov"), 0, 180, true, true,
                         "must be a number of degrees strictly between 0 and 180");
}

CameraDesc readCamera(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  CameraDesc c;
  if (const json* t = r.optional("type")) c.type = readChoice(ctx, *t, r.at("type"), kCameraTypeNames);
  if (c.type == CameraType::Auto) {
    if (const json* a = r.optional("azimuth")) c.azimuth = readNumber(ctx, *a, r.at("azimuth"));
    if (const json* e = r.optional("elevation"))
      c.elevation = checkElevation(readNumber(ctx, *e, r.at("elevation")), ctx.subject(r.at("elevation")));
    if (const json* z = r.optional("zoom")) c.zoom = readPositive(ctx, *z, r.at("zoom"));
    readFov(r, c);  // an auto camera is a perspective camera placed for you
  } else {
    c.eye = readVec3(ctx, r.required("eye"), r.at("eye"));
    c.lookAt = readVec3(ctx, r.required("look_at"), r.at("look_at"));
    if (const json* u = r.optional("up")) c.up = readNonZeroVec3(ctx, *u, r.at("up"));
    if (c.type == CameraType::Perspective) {
      readFov(r, c);
    } else if (const json* h = r.optional("height")) {
      c.height = readPositive(ctx, *h, r.at("height"));
    }
    Vec3 forward = c.lookAt - c.eye;
    if (length(forward) == 0) ctx.fail(r.at("look_at"), "must differ from eye");
    if (length(cross(normalize(forward), normalize(c.up))) < 1e-9)
      ctx.fail(r.has("up") ? r.at("up") : r.at("look_at"), "the view direction must not be parallel to up");
  }
  r.finish();
  return c;
}

LightDesc readLight(const Context& ctx, const json& j, const std::string& ptr) {
  ObjectReader r(ctx, j, ptr);
  LightDesc l;
  if (const json* t = r.optional("type")) l.type = readChoice(ctx, *t, r.at("type"), kLightTypeNames);
  if (l.type == LightType::Directional)
    l.direction = readNonZeroVec3(ctx, r.required("direction", "a directional light needs it"), r.at("direction"));
  if (const json* c = r.optional("color")) l.color = readColor(ctx, *c, r.at("color"), false);
  if (const json* i = r.optional("intensity"))
    l.intensity = readNumberIn(ctx, *i, r.at("intensity"), 0, HUGE_VAL, false, false, "must be a non-negative number");
  r.finish();
  return l;
}

SceneDesc readScene(const Context& ctx, const json& root) {
  ObjectReader r(ctx, root, "");
  SceneDesc s;
  s.file = ctx.given;
  s.volume = readVolume(ctx, r.required("volume"), r.at("volume"));
  if (const json* rec = r.optional("reconstruction"))
    s.volume.reconstruction = readChoice(ctx, *rec, r.at("reconstruction"), kReconstructionNames);
  if (const json* b = r.optional("boundary")) s.volume.boundary = readChoice(ctx, *b, r.at("boundary"), kBoundaryNames);

  const json& surfaces = r.required("surfaces");
  readArray(ctx, surfaces, r.at("surfaces"), 0, "an array of surfaces [{\"iso\": ...}, ...]");
  if (surfaces.empty()) ctx.fail(r.at("surfaces"), "must list at least one surface");
  s.surfaces.clear();
  for (std::size_t i = 0; i < surfaces.size(); ++i)
    s.surfaces.push_back(readSurface(ctx, surfaces[i], element(r.at("surfaces"), i), i));

  if (const json* m = r.optional("mesh")) s.mesh = readMesh(ctx, *m, r.at("mesh"));
  if (const json* c = r.optional("clip")) s.clip = readClip(ctx, *c, r.at("clip"));
  if (const json* n = r.optional("normals")) s.normals = readChoice(ctx, *n, r.at("normals"), kNormalModeNames);
  if (const json* a = r.optional("accel")) s.accel = readChoice(ctx, *a, r.at("accel"), kAccelNames);
  if (const json* q = r.optional("bvh_quality"))
    s.bvhQuality = readChoice(ctx, *q, r.at("bvh_quality"), kBvhQualityNames);
  if (const json* c = r.optional("camera")) s.camera = readCamera(ctx, *c, r.at("camera"));
  if (const json* lights = r.optional("lights")) {
    readArray(ctx, *lights, r.at("lights"), 0, "an array of lights");
    s.lights.clear();
    for (std::size_t i = 0; i < lights->size(); ++i)
      s.lights.push_back(readLight(ctx, (*lights)[i], element(r.at("lights"), i)));
  }
  if (const json* sh = r.optional("shadows")) s.shadows = readBool(ctx, *sh, r.at("shadows"));
  if (const json* ao = r.optional("ambient_occlusion")) {
    ObjectReader a(ctx, *ao, r.at("ambient_occlusion"));
    if (const json* n = a.optional("samples"))
      s.ambientOcclusion.samples = static_cast<int>(readInt(ctx, *n, a.at("samples"), 0, kMaxAoSamples));
    if (const json* rad = a.optional("radius")) s.ambientOcclusion.radius = readPositive(ctx, *rad, a.at("radius"));
    a.finish();
  }
  if (const json* bg = r.optional("background")) s.background = readColor(ctx, *bg, r.at("background"), true);
  if (const json* im = r.optional("image")) {
    ObjectReader i(ctx, *im, r.at("image"));
    // The limits of checkImageSide and checkSamplesPerPixel, which the --size and --spp options use.
    if (const json* w = i.optional("width")) s.image.width = static_cast<int>(readInt(ctx, *w, i.at("width"), 1, kMaxImageSide));
    if (const json* h = i.optional("height")) s.image.height = static_cast<int>(readInt(ctx, *h, i.at("height"), 1, kMaxImageSide));
    if (const json* n = i.optional("samples_per_pixel"))
      s.image.samplesPerPixel = static_cast<int>(readInt(ctx, *n, i.at("samples_per_pixel"), 1, kMaxSamplesPerPixel));
    i.finish();
  }
  if (const json* out = r.optional("output")) {
    ObjectReader o(ctx, *out, r.at("output"));
    // The output path stays as written: like -o, it is relative to the working folder.
    if (const json* p = o.optional("path")) s.output.path = readString(ctx, *p, o.at("path"));
    if (const json* aovs = o.optional("aovs")) {
      std::string p = o.at("aovs");
      readArray(ctx, *aovs, p, 0, "an array of AOV names (depth, normal, position, cell)");
      for (std::size_t i = 0; i < aovs->size(); ++i) {
        const json& a = (*aovs)[i];
        std::string pi = element(p, i);
        std::string name = a.is_string() ? a.get<std::string>() : "";
        if (std::find(kAovNames.begin(), kAovNames.end(), name) == kAovNames.end())
          ctx.fail(pi, "must be one of depth, normal, position, cell");
        if (std::find(s.output.aovs.begin(), s.output.aovs.end(), name) != s.output.aovs.end())
          ctx.fail(pi, "'" + name + "' is listed twice");
        s.output.aovs.push_back(name);
      }
    }
    o.finish();
  }
  r.finish();
  return s;
}

// nlohmann's parse_error carries a byte offset (1-based: the last byte read); users want
// line:column. Lines and columns count from 1; a column counts bytes, as most editors' "col" for
// ASCII does.
std::pair<std::size_t, std::size_t> lineColumn(const std::string& text, std::size_t byte) {
  std::size_t end = std::min(byte == 0 ? 0 : byte - 1, text.size());
  std::size_t line = 1, lineStart = 0;
  for (std::size_t i = 0; i < end; ++i)
    if (text[i] == '\n') {
      ++line;
      lineStart = i + 1;
    }
  return {line, end - lineStart + 1};
}

// "[json.exception.parse_error.101] parse error at line 1, column 2: syntax error while parsing
// value - invalid literal; last read: 'x'" -> "syntax error while parsing value - invalid ...".
std::string parseErrorReason(const std::string& what) {
  auto colon = what.find(": ", what.find("parse error"));
  return colon == std::string::npos ? what : what.substr(colon + 2);
}

json vec3Json(const Vec3& v) { return json::array({v.x, v.y, v.z}); }

}  // namespace

// ---- public API ---------------------------------------------------------------------------------

SceneDesc parseScene(const std::string& text, const std::string& file) {
  Context ctx{file.empty() ? std::string("scene") : file,
              file.empty() ? fs::current_path() : fs::absolute(fs::path(file)).parent_path(), file};
  json root;
  try {
    root = json::parse(text, nullptr, /*allow_exceptions=*/true, /*ignore_comments=*/true);
  } catch (const json::parse_error& e) {
    auto [line, column] = lineColumn(text, e.byte);
    throw Error(fmt::format("{}:{}:{}", ctx.file, line, column), parseErrorReason(e.what()));
  } catch (const json::out_of_range& e) {
    // A number literal too large for a double (found by the scene fuzzer): nlohmann reports it as
    // out_of_range 406, without a position.
    throw Error(ctx.file, std::string("a number is out of range: ") + e.what());
  }
  return readScene(ctx, root);
}

SceneDesc loadScene(const std::string& path) {
  std::string text;
  if (path == "-") {
    text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
    // Relative paths in a scene from stdin resolve against the working folder.
    return parseScene(text, "");
  }
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error(path, "is a folder, not a scene file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, std::string("cannot open scene file: ") + std::strerror(errno));
  text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(path, "read error");
  return parseScene(text, path);
}

json sceneToJson(const SceneDesc& s) {
  json j;
  json volume;
  if (s.volume.path) {
    volume["path"] = *s.volume.path;
    if (s.volume.load.raw) {
      const RawOptions& raw = *s.volume.load.raw;
      volume["raw"] = {{"dims", {raw.dims[0], raw.dims[1], raw.dims[2]}},
                       {"type", std::string(voxelTypeName(raw.type))},
                       {"endian", raw.bigEndian ? "big" : "little"},
                       {"spacing", vec3Json(raw.spacing)},
                       {"offset", raw.offset}};
    }
    volume["allow_nonfinite"] = s.volume.load.allowNonfinite;
  } else if (s.volume.generator) {
    const GeneratorOptions& g = *s.volume.generator;
    volume["generator"] = g.kind;
    volume["size"] = g.size;
    if (g.kind == "marschner-lobb") {
      volume["alpha"] = g.alpha;
      volume["fM"] = g.fM;
    } else if (g.kind == "sphere") {
      volume["radius"] = g.radius;
    } else if (g.kind == "torus") {
      volume["ring"] = g.ring;
      volume["tube"] = g.tube;
    }
    volume["noise"] = g.noise;
    volume["seed"] = g.seed;
  }
  j["volume"] = volume;
  j["reconstruction"] = std::string(nameOf(kReconstructionNames, s.volume.reconstruction));
  j["boundary"] = std::string(nameOf(kBoundaryNames, s.volume.boundary));

  j["surfaces"] = json::array();
  for (const SurfaceDesc& surface : s.surfaces)
    j["surfaces"].push_back({{"iso", surface.iso},
                             {"color", vec3Json(surface.color)},
                             {"opacity", surface.opacity},
                             {"geometry", std::string(nameOf(kGeometryNames, surface.geometry))}});
  j["mesh"] = {{"refine", s.mesh.refine}, {"snap", s.mesh.snap}, {"normals", s.mesh.smoothNormals ? "smooth" : "flat"}};

  json clip = json::object();
  if (s.clip.box) clip["box"] = {vec3Json((*s.clip.box)[0]), vec3Json((*s.clip.box)[1])};
  clip["planes"] = json::array();
  for (const auto& p : s.clip.planes) clip["planes"].push_back({p[0], p[1], p[2], p[3]});
  j["clip"] = clip;

  j["normals"] = std::string(nameOf(kNormalModeNames, s.normals));
  j["accel"] = std::string(nameOf(kAccelNames, s.accel));
  j["bvh_quality"] = std::string(nameOf(kBvhQualityNames, s.bvhQuality));

  json camera = {{"type", std::string(nameOf(kCameraTypeNames, s.camera.type))}};
  if (s.camera.type == CameraType::Auto) {
    camera["azimuth"] = s.camera.azimuth;
    camera["elevation"] = s.camera.elevation;
    camera["zoom"] = s.camera.zoom;
    camera["fov"] = s.camera.fov;
  } else {
    camera["eye"] = vec3Json(s.camera.eye);
    camera["look_at"] = vec3Json(s.camera.lookAt);
    camera["up"] = vec3Json(s.camera.up);
    if (s.camera.type == CameraType::Perspective) camera["fov"] = s.camera.fov;
    else camera["height"] = s.camera.height;
  }
  j["camera"] = camera;

  j["lights"] = json::array();
  for (const LightDesc& l : s.lights) {
    json light = {{"type", std::string(nameOf(kLightTypeNames, l.type))},
                  {"color", vec3Json(l.color)},
                  {"intensity", l.intensity}};
    if (l.type == LightType::Directional) light["direction"] = vec3Json(l.direction);
    j["lights"].push_back(light);
  }
  j["shadows"] = s.shadows;
  j["ambient_occlusion"] = {{"samples", s.ambientOcclusion.samples}, {"radius", s.ambientOcclusion.radius}};
  j["background"] = vec3Json(s.background);
  j["image"] = {{"width", s.image.width}, {"height", s.image.height}, {"samples_per_pixel", s.image.samplesPerPixel}};
  j["output"] = {{"path", s.output.path}, {"aovs", s.output.aovs}};
  return j;
}

}  // namespace isospline
