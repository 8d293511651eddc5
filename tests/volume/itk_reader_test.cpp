#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/itk/itk_reader.h"
#include "isospline/volume/volume_io.h"
#include "support/io_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

namespace {

// The ITK readers are installed once for the whole test binary (this TU is linked directly, so
// its initializer runs, unlike one inside the static library). Without them every load below
// fails with "needs the ITK readers", so no test checks the flag itself.
[[maybe_unused]] const bool itkReadersRegistered = (registerItkReaders(), true);

template <typename T>
void put(std::string& bytes, std::size_t offset, T value) {
  std::memcpy(bytes.data() + offset, &value, sizeof value);
}

// A NIfTI-1 single-file header (little-endian host), 3-D int16, followed by `samples`.
std::string nifti1(const std::vector<int16_t>& samples, const int16_t dims[3], const float pixdim[4],
                   float slope, float inter, int16_t qformCode, int16_t sformCode, const float quatern[6],
                   const float srow[12]) {
  std::string b(352, '\0');
  put<int32_t>(b, 0, 348);
  const int16_t dim[8] = {3, dims[0], dims[1], dims[2], 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<int16_t>(b, 40 + 2 * i, dim[i]);
  put<int16_t>(b, 70, 4);   // DT_INT16
  put<int16_t>(b, 72, 16);  // bitpix
  for (int i = 0; i < 4; ++i) put<float>(b, 76 + 4 * i, pixdim[i]);  // pixdim[0] is qfac
  put<float>(b, 108, 352.0f);
  put<float>(b, 112, slope);
  put<float>(b, 116, inter);
  b[123] = 2;  // xyzt_units: mm
  put<int16_t>(b, 252, qformCode);
  put<int16_t>(b, 254, sformCode);
  for (int i = 0; i < 6; ++i) put<float>(b, 256 + 4 * i, quatern[i]);
  for (int i = 0; i < 12; ++i) put<float>(b, 280 + 4 * i, srow[i]);
  std::memcpy(b.data() + 344, "n+1\0", 4);
  for (int16_t s : samples) b.append(reinterpret_cast<const char*>(&s), 2);
  return b;
}

}  // namespace

TEST_CASE("NIfTI-1: scl_slope/scl_inter applied, RAS sform and flipped qform become LPS", "[itk][nifti]") {
  TempDir dir;
  std::vector<int16_t> samples(24);
  for (int i = 0; i < 24; ++i) samples[i] = static_cast<int16_t>(i * 10 - 50);
  const int16_t dims[3] = {2, 3, 4};
  const float pixdim[4] = {1, 1.5f, 2, 3};
  const float noQuatern[6] = {0, 0, 0, 0, 0, 0};
  // sform (RAS): x = -2 j + 10, y = 1.5 i + 20, z = 3 k + 30 (an axis swap with a flip).
  const float srow[12] = {0, -2, 0, 10, 1.5f, 0, 0, 20, 0, 0, 3, 30};
  const std::string path = dir.write("s.nii", nifti1(samples, dims, pixdim, 2.0f, -5.0f, 0, 1, noQuatern, srow));
  const Volume v = loadVolume(path);
  CHECK(v.format == "nifti");
  REQUIRE(v.dims == Dims{2, 3, 4});
  for (int i = 0; i < 24; ++i) CHECK(v.samples[i] == Approx(2.0 * (i * 10 - 50) - 5.0));
  // LPS = (-x, -y, z): index (i,j,k) -> (2 j - 10, -1.5 i - 20, 3 k + 30).
  const Affine w = v.worldFromIndex();
  for (const Vec3& idx : {Vec3{0, 0, 0}, Vec3{1, 2, 3}, Vec3{1, 0, 2}}) {
    const Vec3 p = w.point(idx);
    CHECK(p.x == Approx(2 * idx.y - 10));
    CHECK(p.y == Approx(-1.5 * idx.x - 20));
    CHECK(p.z == Approx(3 * idx.z + 30));
  }

  // qform only, identity rotation with qfac = -1: the k axis runs along -z (RAS and LPS agree on z).
  const float flipPixdim[4] = {-1, 1, 1, 2};
  const float quatern[6] = {0, 0, 0, 1, 2, 3};
  const float noSrow[12] = {};
  const Volume q = loadVolume(dir.write("q.nii", nifti1(samples, dims, flipPixdim, 1, 0, 1, 0, quatern, noSrow)));
  const Vec3 p = q.worldFromIndex().point({1, 1, 1});
  CHECK(p.x == Approx(-1 - 1));
  CHECK(p.y == Approx(-2 - 1));
  CHECK(p.z == Approx(3 - 2));
  CHECK(q.samples[5] == float(samples[5]));
  CHECK(q.sourceType == VoxelType::Int16);
}

TEST_CASE("MetaImage .mhd + raw and .mha with local data", "[itk][metaimage]") {
  TempDir dir;
  std::vector<int> values;
  for (int i = 0; i < 12; ++i) values.push_back(i * 100 - 300);
  const std::string data = int16Bytes(values, true);  // big-endian (ElementByteOrderMSB = True)
  const std::string header =
      "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n"
      "ElementByteOrderMSB = True\nTransformMatrix = -1 0 0 0 1 0 0 0 1\nOffset = 5 6 7\n"
      "ElementSpacing = 0.5 1 2\nDimSize = 3 2 2\nElementType = MET_SHORT\n";
  dir.write("m.raw", data);
  for (const std::string& path : {dir.write("m.mhd", header + "ElementDataFile = m.raw\n"),
                                  dir.write("m.mha", header + "ElementDataFile = LOCAL\n" + data)}) {
    const Volume v = loadVolume(path);
    CHECK(v.format == "metaimage");
    REQUIRE(v.dims == Dims{3, 2, 2});
    for (int i = 0; i < 12; ++i) CHECK(v.samples[i] == float(i * 100 - 300));
    CHECK(v.spacing == Vec3{0.5, 1, 2});
    CHECK(v.origin == Vec3{5, 6, 7});
    CHECK(v.worldFromIndex().point({2, 0, 0}).x == Approx(5 - 1.0));
    CHECK(v.sourceType == VoxelType::Int16);
  }
  const std::string missing = errorOf([&] { loadVolume(dir.write("n.mhd", header + "ElementDataFile = gone.raw\n")); });
  CHECK(missing.find("n.mhd") != std::string::npos);
  dir.write("short.raw", data.substr(0, 10));
  CHECK(errorOf([&] { loadVolume(dir.write("t.mhd", header + "ElementDataFile = short.raw\n")); }).find("t.mhd") !=
        std::string::npos);
}

TEST_CASE("DICOM: a directory without DICOM files is an error naming it", "[itk][dicom][bad-input]") {
  TempDir dir;
  const std::string empty = errorOf([&] { loadVolume(dir.path().string()); });
  CHECK(empty.find(dir.path().string()) != std::string::npos);
  CHECK(empty.find("no DICOM") != std::string::npos);
  dir.write("notes.txt", "not an image\n");
  dir.write("fake.dcm", std::string(200, 'x'));
  CHECK(errorOf([&] { loadVolume(dir.path().string()); }).find("no DICOM") != std::string::npos);
}

namespace {
std::string sharedData(const std::string& rel) { return std::string(ISOSPLINE_SHARED_DATA) + "/" + rel; }
}  // namespace

TEST_CASE("shared NIfTI volumes load with the catalog's geometry and values", "[itk][nifti][data]") {
  struct Expected {
    const char* file;
    Dims dims;
    Vec3 spacing;
    Vec3 rasOrigin;  // as nibabel prints it; LPS negates x and y
    double lo, hi;
    VoxelType type;
  };
  const Expected cases[] = {
      {"totalsegmentator-example-ct/example_ct.nii.gz", {122, 101, 112}, {3, 3, 3}, {-177.95632934570312, 11.319000244140625, 94.3017578125}, -1207, 3382, VoxelType::Int32},
      {"totalsegmentator-example-ct/example_ct_sm.nii.gz", {122, 101, 30}, {3, 3, 3}, {-177.95632934570312, 11.319000244140625, 94.3017578125}, -1100, 1207, VoxelType::Int16},
      // scl_slope 2.208627462387085 (float32 in the header) times the stored maximum 255.
      {"niivue-ct-avm/CT_AVM.nii.gz", {256, 242, 154}, {0.719942569732666, 0.7209135890007019, 1.0}, {-73.39768981933594, -69.69419860839844, -64.11000061035156}, 0, 255 * 2.208627462387085, VoxelType::Float32},
      {"scivis-engine/engine.nii.gz", {256, 256, 128}, {1, 1, 1}, {-127, -127, -64}, 0, 255, VoxelType::UInt8},
      {"scivis-fuel/fuel.nii.gz", {64, 33, 32}, {1, 1, 1}, {-31, -16, -16}, 0, 255, VoxelType::UInt8},
  };
  for (const Expected& e : cases) {
    const std::string path = sharedData(e.file);
    if (!std::filesystem::exists(path)) {
      WARN("shared data absent: " << path);
      continue;
    }
    INFO(e.file);
    const Volume v = loadVolume(path);
    CHECK(v.dims == e.dims);
    for (int a = 0; a < 3; ++a) CHECK(v.spacing[a] == Approx(e.spacing[a]).epsilon(1e-6));
    CHECK(v.origin.x == Approx(-e.rasOrigin.x).epsilon(1e-6));
    CHECK(v.origin.y == Approx(-e.rasOrigin.y).epsilon(1e-6));
    CHECK(v.origin.z == Approx(e.rasOrigin.z).epsilon(1e-6));
    // Axis-aligned RAS: in LPS the i and j axes point along -x and -y.
    CHECK(v.direction.column(0).x == Approx(-1));
    CHECK(v.direction.column(1).y == Approx(-1));
    CHECK(v.direction.column(2).z == Approx(1));
    const auto [lo, hi] = v.valueRange();
    CHECK(lo == Approx(e.lo).epsilon(1e-6));
    CHECK(hi == Approx(e.hi).epsilon(1e-6));
    if (e.type != VoxelType::Float32) CHECK(v.sourceType == e.type);
  }
}

TEST_CASE("shared DICOM series loads sorted by position with HU values", "[itk][dicom][data]") {
  const std::string path = sharedData("itkelastix-ct-dicom");
  if (!std::filesystem::exists(path)) {
    WARN("shared data absent: " << path);
    return;
  }
  const Volume v = loadVolume(path);
  CHECK(v.format == "dicom");
  CHECK(v.dims == Dims{512, 512, 10});
  CHECK(v.spacing.x == Approx(0.9765625));
  CHECK(v.spacing.y == Approx(0.9765625));
  CHECK(v.spacing.z == Approx(2.0));
  // z runs 97.5 .. 115.5; sorted along the normal (0,0,1) the first slice is the lowest.
  CHECK(v.origin.z == Approx(97.5));
  CHECK(v.worldFromIndex().point({0, 0, 9}).z == Approx(115.5));
  CHECK(v.direction == Mat3::identity());
  const auto [lo, hi] = v.valueRange();
  CHECK(lo == -1024.0f);
  CHECK(hi == 1530.0f);
  CHECK(v.units == "HU");
}

TEST_CASE("DICOM slices are ordered by position, not by file name", "[itk][dicom][data]") {
  const std::string source = sharedData("itkelastix-ct-dicom");
  if (!std::filesystem::exists(source)) {
    WARN("shared data absent: " << source);
    return;
  }
  TempDir dir;
  // Reverse the names: slice000 (InstanceNumber 1, z 115.5) becomes the last name.
  for (int k = 0; k < 10; ++k) {
    char from[32], to[32];
    std::snprintf(from, sizeof from, "00-slice%03d.dcm", k);
    std::snprintf(to, sizeof to, "img%02d.dcm", 9 - k);
    std::filesystem::copy_file(std::filesystem::path(source) / from, dir.path() / to);
  }
  dir.write("README.txt", "not DICOM; ignored\n");
  const Volume original = loadVolume(source);
  const Volume renamed = loadVolume(dir.path().string());
  CHECK(renamed.dims == original.dims);
  CHECK(renamed.origin == original.origin);
  CHECK(renamed.spacing == original.spacing);
  CHECK(renamed.samples == original.samples);
}

// ---- Generated DICOM series: several series, mixed sizes, compressed syntaxes, ACR-NEMA ----

namespace {

constexpr int kDicomNx = 16, kDicomNy = 16;

// A voxel pattern that spans negative and positive int16 values and differs in every voxel of a
// slice, so a lossy codec, a slice out of order or a transposed axis all change some sample.
int16_t dicomTestValue(int i, int j, int k) {
  return static_cast<int16_t>((i * 37 + j * 101 + k * 523 + i * j * 7) % 4096 - 1024);
}

DicomTestSlice dicomTestSlice(const std::string& uid, int k, int nx = kDicomNx, int ny = kDicomNy) {
  DicomTestSlice s;
  s.nx = nx;
  s.ny = ny;
  s.seriesUid = uid;
  s.position = Vec3{-5.0, 7.0, 10.0 + 2.5 * k};
  s.pixelSpacing = 0.75;
  s.instanceNumber = k + 1;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) s.pixels.push_back(dicomTestValue(i, j, k));
  return s;
}

// Writes NZ slices of series UID into DIR; file names run against the slice order, so a reader
// that sorted by name would come out reversed.
void writeDicomTestSeries(const TempDir& dir, const std::string& prefix, const std::string& uid, int nz,
                          DicomTestEncoding encoding) {
  for (int k = 0; k < nz; ++k)
    writeDicomSliceForTests(dir.file(prefix + std::to_string(nz - 1 - k) + ".dcm"), dicomTestSlice(uid, k), encoding);
}

void checkDicomTestVolume(const Volume& v, int nz) {
  CHECK(v.format == "dicom");
  REQUIRE(v.dims == Dims{kDicomNx, kDicomNy, nz});
  CHECK(v.spacing.x == Approx(0.75));
  CHECK(v.spacing.y == Approx(0.75));
  if (nz > 1) CHECK(v.spacing.z == Approx(2.5));
  CHECK(v.origin.x == Approx(-5.0));
  CHECK(v.origin.y == Approx(7.0));
  CHECK(v.origin.z == Approx(10.0));
  CHECK(v.direction == Mat3::identity());
  CHECK(v.sourceType == VoxelType::Int16);
  int mismatches = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < kDicomNy; ++j)
      for (int i = 0; i < kDicomNx; ++i)
        if (v.samples[static_cast<std::size_t>((k * kDicomNy + j) * kDicomNx + i)] != float(dicomTestValue(i, j, k)))
          ++mismatches;
  CHECK(mismatches == 0);
}

// Collects what warn() prints to std::cerr while it lives.
class CerrCapture {
 public:
  CerrCapture() : old_(std::cerr.rdbuf(buffer_.rdbuf())) {}
  ~CerrCapture() { std::cerr.rdbuf(old_); }
  CerrCapture(const CerrCapture&) = delete;
  CerrCapture& operator=(const CerrCapture&) = delete;
  std::string text() const { return buffer_.str(); }

 private:
  std::ostringstream buffer_;
  std::streambuf* old_;
};

const std::string kSeriesA = "1.2.826.0.1.3680043.2.1125.99.10";
const std::string kSeriesB = "1.2.826.0.1.3680043.2.1125.99.20";

}  // namespace

TEST_CASE("DICOM: generated uncompressed series loads sorted by position", "[itk][dicom]") {
  TempDir dir;
  writeDicomTestSeries(dir, "s", kSeriesA, 4, DicomTestEncoding::Uncompressed);
  CHECK(dicomTransferSyntaxForTests(dir.file("s0.dcm")) == "1.2.840.10008.1.2");
  checkDicomTestVolume(loadVolume(dir.path().string()), 4);
}

TEST_CASE("DICOM: several series in one folder: the one with most slices, with a warning", "[itk][dicom]") {
  TempDir dir;
  writeDicomTestSeries(dir, "b", kSeriesB, 2, DicomTestEncoding::Uncompressed);
  writeDicomTestSeries(dir, "a", kSeriesA, 4, DicomTestEncoding::Uncompressed);
  CerrCapture capture;
  const Volume v = loadVolume(dir.path().string());
  const std::string warning = capture.text();
  checkDicomTestVolume(v, 4);
  INFO(warning);
  CHECK(warning.find("warning") != std::string::npos);
  CHECK(warning.find(dir.path().string()) != std::string::npos);
  CHECK(warning.find("2 DICOM series") != std::string::npos);
  CHECK(warning.find(kSeriesA) != std::string::npos);
  CHECK(warning.find("4 slices") != std::string::npos);
}

TEST_CASE("DICOM: slice positions within 1% of even load, a gap is an error naming the slices", "[itk][dicom]") {
  // Positions rounded by the scanner (here 0.4% of the 2.5 mm step off) are a uniform series; ITK
  // alone warns from 0.01%, and an ITK warning is an error. A missing slice is not uniform.
  TempDir dir;
  for (int k = 0; k < 5; ++k) {
    DicomTestSlice s = dicomTestSlice(kSeriesA, k);
    if (k == 2) s.position.z += 0.01;
    std::string name = "j";
    name.append(std::to_string(k)).append(".dcm");
    writeDicomSliceForTests(dir.file(name), s, DicomTestEncoding::Uncompressed);
  }
  const Volume v = loadVolume(dir.path().string());
  CHECK(v.dims[2] == 5);
  CHECK(v.spacing.z == Approx(2.5));
  std::filesystem::remove(dir.file("j3.dcm"));
  const std::string message = errorOf([&] { loadVolume(dir.path().string()); });
  INFO(message);
  CHECK(message.find("not uniform") != std::string::npos);
  CHECK(message.find("j2.dcm") != std::string::npos);
  CHECK(message.find("j4.dcm") != std::string::npos);
}

TEST_CASE("DICOM: slices of different sizes in one series are an error naming the file", "[itk][dicom][bad-input]") {
  TempDir dir;
  for (const int k : {0, 1, 2}) {
    // (Built with append: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string here.)
    std::string name = "s";
    name.append(std::to_string(k)).append(".dcm");
    writeDicomSliceForTests(dir.file(name), dicomTestSlice(kSeriesA, k), DicomTestEncoding::Uncompressed);
  }
  writeDicomSliceForTests(dir.file("small.dcm"), dicomTestSlice(kSeriesA, 3, 8, 8), DicomTestEncoding::Uncompressed);
  const std::string message = errorOf([&] { loadVolume(dir.path().string()); });
  INFO(message);
  CHECK(message.find(dir.path().string()) != std::string::npos);
  CHECK(message.find("8x8") != std::string::npos);
  CHECK(message.find("16x16") != std::string::npos);
  // Whichever slice GDCM lists first sets the series size; the odd one out is named.
  CHECK((message.find("small.dcm") != std::string::npos || message.find("s0.dcm") != std::string::npos));
}

TEST_CASE("DICOM: JPEG lossless, JPEG 2000, JPEG-LS and RLE lossless slices decode to the exact input", "[itk][dicom]") {
  const std::pair<DicomTestEncoding, const char*> codecs[] = {
      {DicomTestEncoding::JpegLossless, "1.2.840.10008.1.2.4.70"},
      {DicomTestEncoding::Jpeg2000Lossless, "1.2.840.10008.1.2.4.90"},
      {DicomTestEncoding::JpegLsLossless, "1.2.840.10008.1.2.4.80"},
      {DicomTestEncoding::RleLossless, "1.2.840.10008.1.2.5"},
  };
  for (const auto& [encoding, syntax] : codecs) {
    INFO(syntax);
    TempDir dir;
    writeDicomTestSeries(dir, "c", kSeriesA, 4, encoding);
    CHECK(dicomTransferSyntaxForTests(dir.file("c0.dcm")) == syntax);
    checkDicomTestVolume(loadVolume(dir.path().string()), 4);
    // One compressed file on its own loads as a single slice.
    checkDicomTestVolume(loadVolume(dir.file("c3.dcm")), 1);
  }
}

TEST_CASE("DICOM: ACR-NEMA style files without preamble, DICM or meta header load", "[itk][dicom]") {
  TempDir dir;
  writeDicomTestSeries(dir, "n", kSeriesA, 4, DicomTestEncoding::AcrNema);
  std::ifstream in(dir.file("n0.dcm"), std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  REQUIRE(bytes.size() > 132 + kDicomNx * kDicomNy * 2);
  CHECK(bytes.compare(128, 4, "DICM") != 0);
  CHECK(bytes.find("DICM") == std::string::npos);
  // The first element is of group 0008 (little endian), not the preamble or group 0002.
  CHECK(static_cast<unsigned char>(bytes[0]) == 0x08);
  CHECK(bytes[1] == 0x00);
  CHECK(dicomTransferSyntaxForTests(dir.file("n0.dcm")).empty());
  checkDicomTestVolume(loadVolume(dir.path().string()), 4);
  checkDicomTestVolume(loadVolume(dir.file("n3.dcm")), 1);
  // Without an extension the data set's opening group-0008 elements identify it.
  std::filesystem::copy_file(dir.file("n3.dcm"), dir.file("IM0003"));
  CHECK(detectVolumeFormat(dir.file("IM0003")) == "dicom");
  checkDicomTestVolume(loadVolume(dir.file("IM0003")), 1);
  // One chance 08 00 at the start of some other file is not enough.
  std::string other(600, '\x11');
  other[0] = 0x08, other[1] = 0x00;
  std::ofstream(dir.file("other"), std::ios::binary).write(other.data(), std::streamsize(other.size()));
  CHECK(detectVolumeFormat(dir.file("other")).empty());
}

}  // namespace isospline::test
