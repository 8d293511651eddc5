#include <catch2/catch.hpp>

#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "support/io_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

namespace {

// Built with += because GCC 12 misreports "literal" + std::string as overlapping (-Wrestrict).
std::string numbered(const char* prefix, int k, const char* suffix) {
  std::string name = prefix;
  name += std::to_string(k);
  name += suffix;
  return name;
}

std::vector<int> ramp(int n, int start = 0) {
  std::vector<int> v(n);
  for (int i = 0; i < n; ++i) v[i] = start + i;
  return v;
}

// Geometry is exact for axis-aligned directions; an oblique one goes through |D s| and back.
void requireSameVolume(const Volume& a, const Volume& b, double relative = 0) {
  REQUIRE(a.dims == b.dims);
  CHECK(a.samples == b.samples);
  for (int k = 0; k < 3; ++k) {
    CHECK(a.spacing[k] == Approx(b.spacing[k]).epsilon(relative));
    CHECK(a.origin[k] == b.origin[k]);
    for (int c = 0; c < 3; ++c) CHECK(a.direction.m[k][c] == Approx(b.direction.m[k][c]).margin(1e-15));
  }
}

}  // namespace

TEST_CASE("NRRD header parser reads fields, spellings and geometry", "[nrrd]") {
  const std::string text =
      "NRRD0005\n# a comment\ntype: unsigned short\ndimension: 3\nsizes: 4 5 6\n"
      "space: right-anterior-superior\nspace directions: (0,2,0) (-3, 0, 0) (0,0,1.5)\n"
      "space origin: (10,20,30)\nendian: big\nencoding: gz\nmodality:=CT\n\nDATA";
  NrrdHeader h = parseNrrdHeader(text, "t.nrrd");
  CHECK(h.version == 5);
  CHECK(h.type == NrrdType::UInt16);
  CHECK(h.encoding == NrrdEncoding::Gzip);
  CHECK(h.bigEndian == true);
  CHECK(h.sizes == std::vector<int64_t>{4, 5, 6});
  CHECK(h.space == "right-anterior-superior");
  CHECK(h.keyValues.at("modality") == "CT");
  CHECK(h.dataOffset == text.size() - 4);
  const NrrdGeometry g = nrrdGeometry(h, "t.nrrd");
  CHECK(g.dims == Dims{4, 5, 6});
  CHECK(g.spacing == Vec3{2, 3, 1.5});
  // RAS -> LPS negates x and y of every direction and of the origin.
  CHECK(g.direction.column(0) == Vec3{0, -1, 0});
  CHECK(g.direction.column(1) == Vec3{1, 0, 0});
  CHECK(g.direction.column(2) == Vec3{0, 0, 1});
  CHECK(g.origin == Vec3{-10, -20, 30});

  NrrdHeader lps = parseNrrdHeader(
      "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nspace: LPS\n"
      "space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2,3)\nencoding: raw\n\n", "l");
  CHECK(nrrdGeometry(lps, "l").origin == Vec3{1, 2, 3});

  NrrdHeader left = parseNrrdHeader(
      "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nspace: 3D-left-handed\n"
      "space directions: (1,0,0) (0,1,0) (0,0,2)\nencoding: raw\n\n", "l");
  const NrrdGeometry gl = nrrdGeometry(left, "l");
  CHECK(gl.direction.column(2) == Vec3{0, 0, -1});
  CHECK(gl.spacing.z == 2);

  // spacings only: identity direction and zero origin, with a warning.
  NrrdHeader sp = parseNrrdHeader(
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 3 4 5\nspacings: 3.2 3.2 1.5\nendian: little\n"
      "encoding: raw\nspace: 3D-left-handed\ndata file: q.%d 1 5 1\n", "q.nhdr");
  const NrrdGeometry gs = nrrdGeometry(sp, "q.nhdr");
  CHECK(gs.spacing == Vec3{3.2, 3.2, 1.5});
  CHECK(gs.direction == Mat3::identity());
  CHECK(gs.origin == Vec3{0, 0, 0});
  CHECK(!sp.warnings.empty());
  CHECK(sp.dataFiles == std::vector<std::string>{"q.1", "q.2", "q.3", "q.4", "q.5"});
  CHECK(!sp.sawBlankLine);

  NrrdHeader padded = parseNrrdHeader(
      "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 2 3\nencoding: raw\ndata file: s%03d.raw 10 6 -2 2\n", "p");
  CHECK(padded.dataFiles == std::vector<std::string>{"s010.raw", "s008.raw", "s006.raw"});
  CHECK(padded.dataFileSubdim == 2);

  NrrdHeader list = parseNrrdHeader(
      "NRRD0004\ntype: int8\ndimension: 2\nsizes: 4 2\nencoding: raw\ndata file: LIST\na.raw\nb b.raw\n", "p");
  CHECK(list.dataFiles == std::vector<std::string>{"a.raw", "b b.raw"});
  CHECK(nrrdGeometry(list, "p").dims == Dims{4, 2, 1});
}

TEST_CASE("NRRD header parser refuses malformed headers with the file name", "[nrrd][bad-input]") {
  // Every case names the message of the one rule it breaks, so a broken rule cannot hide behind
  // another rule's error. The base lacks only `type`.
  const std::string base = "NRRD0004\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";
  const std::string f = base + "type: float\n";
  const std::string lps = f + "space: LPS\n";
  struct Case {
    std::string text;
    std::string expected;
  };
  const Case cases[] = {
      {"", "empty file"},
      {"P6\n3 3\n", "not a NRRD file"},
      {base + "type: complex\n\n", "unknown type 'complex'"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2\nencoding: raw\n\n",
       "sizes has 2 entries, dimension is 3"},
      {"NRRD0004\ntype: float\nsizes: 2 2 2\nencoding: raw\n\n",
       "missing required field 'dimension'"},
      {base + "\n", "missing required field 'type'"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\n\n",
       "missing required field 'encoding'"},
      {"NRRD0004\ntype: float\ndimension: 3\nencoding: raw\n\n", "missing required field 'sizes'"},
      {f + "type: float\n\n", "header line 6: field 'type' appears twice"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 -2 2\nencoding: raw\n\n",
       "sizes: -2 is not positive"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 x 2\nencoding: raw\n\n",
       "sizes: 'x' is not an integer"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\n",
       "encoding 'bzip2' is not supported"},
      {f + "endian: middle\n\n", "endian must be little or big"},
      {f + "space: mars\n\n", "unknown space 'mars'"},
      {f + "space directions: (1,0,0) (0,1,0) (0,0,1)\n\n",
       "space directions without a space or space dimension field"},
      {lps + "space directions: (1,0,0) (0,1,0)\n\n",
       "space directions has 2 entries, dimension is 3"},
      {lps + "space directions: (1,0,0) (0,1,0) (1,0,0)\n\n",
       "space directions are linearly dependent"},
      {lps + "space directions: (1,0,0) (0,1,0) none\n\n",
       "space directions: spatial axis 2 is 'none'"},
      // The first ')' closes "(1,0,0 (0,1,0)", whose third component is "0 (0".
      {lps + "space directions: (1,0,0 (0,1,0) (0,0,1)\n\n",
       "space directions: '0 (0' is not a finite number"},
      {lps + "space directions: (1,0,0) (0,nan,0) (0,0,1)\n\n",
       "space directions: axis 1 has zero length"},
      {f + "space origin: (1,2)\n\n", "space origin: need 3 components, got 2"},
      {lps + "space origin: (1,nan,2)\n\n", "space origin is not finite"},
      {f + "data file: x%d%d 1 3 1\n", "data file: 'x%d%d' needs exactly one %d conversion"},
      {f + "data file: x%d 1 3 -1\n", "data file: step -1 does not lead from 1 to 3"},
      {f + "data file: x%d 1 3 0\n", "data file: step is 0"},
      {f + "data file: x%d 0 100000000 1\n", "data file: 100000001 files is too many"},
      {f + "spacings: 1 0 1\n\n", "spacings: axis 1 has spacing 0"},
      {f + "not a field line\n\n", "expected 'field: value' or 'key:=value'"},
      {"NRRD0004\ntype: float\ndimension: 99\nsizes: 2 2 2\nencoding: raw\n\n",
       "dimension 99 is outside 1..16"},
      // Absurd sizes are refused by the geometry step, before anything is allocated: 1e15 floats
      // pass a 64-bit count but not the memory limit; (2^63 - 1) * 2 * 2 overflows the count.
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n",
       "MiB limit"},
      {"NRRD0004\ntype: float\ndimension: 3\nsizes: 9223372036854775807 2 2\nencoding: raw\n\n",
       "dimensions overflow a 64-bit voxel count"},
  };
  for (const Case& c : cases) {
    INFO(c.text);
    const std::string msg = errorOf([&] {
      NrrdHeader h = parseNrrdHeader(c.text, "bad.nrrd");
      nrrdGeometry(h, "bad.nrrd");
    });
    CHECK(msg.rfind("bad.nrrd: ", 0) == 0);
    CHECK(msg.find(c.expected) != std::string::npos);
  }
}

TEST_CASE("NRRD reader: attached raw and gzip, both byte orders, skips", "[nrrd]") {
  TempDir dir;
  const std::vector<int> values = {-300, -2, -1, 0, 1, 2, 255, 256, 1000, 32767, -32768, 7};
  const std::string header = "NRRD0004\ntype: short\ndimension: 3\nsizes: 3 2 2\nspacings: 1 2 3\n";
  for (bool big : {false, true}) {
    for (bool gz : {false, true}) {
      DYNAMIC_SECTION("big " << big << " gzip " << gz) {
        std::string bytes = int16Bytes(values, big);
        if (gz) bytes = gzipped(bytes, dir);
        const std::string path = dir.write("a.nrrd", header + "endian: " + (big ? "big" : "little") +
                                                          "\nencoding: " + (gz ? "gzip" : "raw") + "\n\n" + bytes);
        const Volume v = loadVolume(path);
        REQUIRE(v.dims == Dims{3, 2, 2});
        for (std::size_t i = 0; i < values.size(); ++i) CHECK(v.samples[i] == float(values[i]));
        CHECK(v.sourceType == VoxelType::Int16);
        CHECK(v.spacing == Vec3{1, 2, 3});
        CHECK(v.format == "nrrd");
      }
    }
  }
  SECTION("detached with line skip and byte skip") {
    dir.write("d.raw", "two header\nlines\nXXXX" + int16Bytes(values, false));
    const Volume v = loadVolume(dir.write("d.nhdr", header + "endian: little\nencoding: raw\nline skip: 2\n"
                                                                  "byte skip: 4\ndata file: d.raw\n"));
    for (std::size_t i = 0; i < values.size(); ++i) CHECK(v.samples[i] == float(values[i]));
  }
  SECTION("byte skip -1 takes the data from the end of the file") {
    dir.write("e.raw", std::string(37, 'z') + int16Bytes(values, true));
    const Volume v = loadVolume(dir.write("e.nhdr", header + "endian: big\nencoding: raw\n"
                                                                  "byte skip: -1\ndata file: ./e.raw\n"));
    for (std::size_t i = 0; i < values.size(); ++i) CHECK(v.samples[i] == float(values[i]));
  }
  SECTION("data file pattern and LIST, one slice per file") {
    for (int k = 0; k < 2; ++k) {
      const std::vector<int> slice(values.begin() + 6 * k, values.begin() + 6 * k + 6);
      dir.write(numbered("s", k + 1, ".raw"), int16Bytes(slice, false));
      dir.write(numbered("z", k, ".gz"), gzipped(int16Bytes(slice, false), dir));
    }
    const Volume p = loadVolume(dir.write("p.nhdr", header + "endian: little\nencoding: raw\ndata file: s%d.raw 1 2 1\n"));
    const Volume l = loadVolume(dir.write("l.nhdr", header + "endian: little\nencoding: gzip\ndata file: LIST 2\nz0.gz\nz1.gz\n"));
    for (std::size_t i = 0; i < values.size(); ++i) {
      CHECK(p.samples[i] == float(values[i]));
      CHECK(l.samples[i] == float(values[i]));
    }
  }
  SECTION("ASCII encoding and every scalar type") {
    const Volume a = loadVolume(dir.write("t.nrrd", "NRRD0001\ntype: double\ndimension: 1\nsizes: 4\nencoding: ascii\n\n1.5 -2\n3e2 4\n"));
    CHECK(a.samples == SampleVector{1.5f, -2.0f, 300.0f, 4.0f});
    CHECK(a.dims == Dims{4, 1, 1});
    const std::string be = {char(0x40), char(0x49), char(0x0f), char(0xdb)};  // pi as big-endian float
    const Volume f = loadVolume(dir.write("f.nrrd", "NRRD0004\ntype: float\ndimension: 1\nsizes: 1\nendian: big\nencoding: raw\n\n" + be));
    CHECK(f.samples[0] == Approx(3.14159265f));
    const std::string u32 = {char(0xff), char(0xff), char(0xff), char(0x7f)};
    const Volume i32 = loadVolume(dir.write("i.nrrd", "NRRD0004\ntype: int\ndimension: 1\nsizes: 1\nendian: little\nencoding: raw\n\n" + u32));
    CHECK(i32.samples[0] == 2147483647.0f);
    const Volume s8 = loadVolume(dir.write("c.nrrd", "NRRD0004\ntype: signed char\ndimension: 1\nsizes: 2\nencoding: raw\n\n\xff\x05"));
    CHECK(s8.samples == SampleVector{-1.0f, 5.0f});
    const std::string i64 = {char(0xfe), char(0xff), char(0xff), char(0xff), char(0xff), char(0xff), char(0xff), char(0xff)};
    const Volume l64 = loadVolume(dir.write("q.nrrd", "NRRD0004\ntype: int64\ndimension: 1\nsizes: 1\nendian: little\nencoding: raw\n\n" + i64));
    CHECK(l64.samples[0] == -2.0f);
    CHECK(l64.sourceType == VoxelType::Float64);
  }
}

TEST_CASE("NRRD reader: a volume of many read blocks decodes every sample in place", "[nrrd]") {
  // More samples than several of the parallel reader's blocks (2^21 samples), with a partial
  // block at the end and an odd offset, in both byte orders: each sample is its own index's
  // pattern, so a block read to the wrong place or left unwritten shows.
  TempDir dir;
  const Dims dims{257, 129, 200};  // 6.6 M samples
  const std::size_t n = std::size_t(dims[0] * dims[1] * dims[2]);
  std::vector<int> values(n);
  for (std::size_t i = 0; i < n; ++i) values[i] = int((i * 7919) % 65536) - 32768;
  for (bool big : {false, true}) {
    DYNAMIC_SECTION("big " << big) {
      const std::string path = dir.write("big.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 257 129 200\nendian: " +
                                                         std::string(big ? "big" : "little") + "\nencoding: raw\n\n" +
                                                         int16Bytes(values, big));
      const Volume v = loadVolume(path);
      REQUIRE(v.samples.size() == n);
      std::size_t wrong = 0;
      for (std::size_t i = 0; i < n; ++i) wrong += v.samples[i] != float(values[i]);
      CHECK(wrong == 0);
    }
  }
}

TEST_CASE("NRRD reader refuses bad data with the file name", "[nrrd][bad-input]") {
  TempDir dir;
  const std::string header = "NRRD0004\ntype: short\ndimension: 3\nsizes: 3 2 2\nendian: little\n";
  auto loadError = [](const std::string& path) { return errorOf([&] { loadVolume(path); }); };
  const std::string truncated = dir.write("t.nrrd", header + "encoding: raw\n\n" + int16Bytes(ramp(11), false));
  CHECK(loadError(truncated).find("truncated") != std::string::npos);
  CHECK(loadError(truncated).find("t.nrrd") != std::string::npos);
  std::string gz = gzipped(int16Bytes(ramp(12), false), dir);
  const std::string shortGz = dir.write("g.nrrd", header + "encoding: gzip\n\n" + gz.substr(0, gz.size() / 2));
  CHECK(loadError(shortGz).find("g.nrrd") != std::string::npos);
  std::string corrupt = gz;
  for (std::size_t i = 12; i < corrupt.size() - 8; ++i) corrupt[i] = char(0x55);
  CHECK(loadError(dir.write("c.nrrd", header + "encoding: gzip\n\n" + corrupt)).find("c.nrrd") != std::string::npos);
  const std::string missing = loadError(dir.write("m.nhdr", header + "encoding: raw\ndata file: nowhere.raw\n"));
  CHECK(missing.find("nowhere.raw") != std::string::npos);
  CHECK(missing.find("does not exist") != std::string::npos);
  CHECK(loadError(dir.write("n.nhdr", header + "encoding: raw\ndata file: s%d.raw 1 2 1\n")).find("s1.raw") != std::string::npos);
  CHECK(loadError(dir.write("u.nrrd", "NRRD0004\ntype: quaternion\ndimension: 1\nsizes: 1\nencoding: raw\n\nxxxx"))
            .find("unknown type") != std::string::npos);
  CHECK(loadError(dir.write("h.nrrd", header + "encoding: raw\n")).find("no data") != std::string::npos);
  // Three files cannot hold two slices of samples.
  for (int k = 1; k <= 3; ++k) dir.write(numbered("x", k, ""), int16Bytes(ramp(6), false));
  CHECK(loadError(dir.write("x.nhdr", header + "encoding: raw\ndata file: x%d 1 3 1\n")).find("x.nhdr") != std::string::npos);
  CHECK(!loadError(dir.write("big.nrrd", "NRRD0004\ntype: float\ndimension: 3\nsizes: 4096 4096 4096\n"
                                          "endian: little\nencoding: raw\n\n1234")).empty());
}

TEST_CASE("NRRD round trip keeps samples and geometry exactly", "[nrrd]") {
  TempDir dir;
  GeneratorOptions options;
  options.size = 9;
  options.noise = 0.01;
  Volume v = generateVolume(options);
  SECTION("generated volume, attached and detached, raw and gzip") {
    for (const char* name : {"r.nrrd", "r.nhdr"})
      for (bool gzip : {false, true}) {
        writeNrrd(v, dir.file(name), gzip);
        requireSameVolume(loadVolume(dir.file(name)), v);
      }
  }
  SECTION("oblique, anisotropic geometry and an integer source type") {
    Volume w;
    w.dims = {5, 4, 3};
    w.spacing = {0.7, 1.3, 2.9};
    w.origin = {-12.25, 3.0e-3, 101.5};
    const double c = std::cos(0.3), s = std::sin(0.3);
    w.direction = Mat3::fromColumns({c, s, 0}, {-s, c, 0}, {0, 0, -1});
    w.sourceType = VoxelType::Int16;
    w.samples.resize(60);
    for (int i = 0; i < 60; ++i) w.samples[i] = float(i * 37 - 1000);
    writeNrrd(w, dir.file("o.nrrd"), true);
    const Volume back = loadVolume(dir.file("o.nrrd"));
    requireSameVolume(back, w, 1e-15);
    CHECK(back.sourceType == VoxelType::Int16);
    CHECK(std::filesystem::file_size(dir.file("o.nrrd")) < 60 * 4 + 600);
    w.samples[3] = 0.5f;  // no longer integral: written as float
    writeNrrd(w, dir.file("o2.nrrd"), false);
    CHECK(loadVolume(dir.file("o2.nrrd")).sourceType == VoxelType::Float32);
    requireSameVolume(loadVolume(dir.file("o2.nrrd")), w, 1e-15);
  }
  SECTION("a name other than .nrrd or .nhdr is refused before anything is written") {
    for (const char* name : {"v.png", "v.raw", "v.nrrd.gz"}) {
      CHECK_THROWS_WITH(writeNrrd(v, dir.file(name)),
                        Catch::Contains(name) && Catch::Contains("output must be a .nrrd or .nhdr"));
      CHECK(!std::filesystem::exists(dir.file(name)));
    }
  }
}

TEST_CASE("VTK headsq quarter (detached NRRD, %d data files) loads as the catalog says", "[nrrd][data]") {
  const std::string path = std::string(ISOSPLINE_SHARED_DATA) + "/vtk-headsq-quarter/quarter.nhdr";
  if (!std::filesystem::exists(path)) {
    WARN("shared data absent: " << path);
    return;
  }
  const Volume v = loadVolume(path);
  CHECK(v.dims == Dims{64, 64, 93});
  CHECK(v.spacing.x == Approx(3.2));
  CHECK(v.spacing.y == Approx(3.2));
  CHECK(v.spacing.z == Approx(1.5));
  CHECK(v.origin == Vec3{0, 0, 0});
  CHECK(v.sourceType == VoxelType::Int16);
  const auto [lo, hi] = v.valueRange();
  CHECK(lo == 0.0f);
  CHECK(hi == 3926.0f);
}

}  // namespace isospline::test
