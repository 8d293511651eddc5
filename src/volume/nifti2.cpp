// NIfTI-2 (https://nifti.nimh.nih.gov/pub/dist/doc/nifti2.h): read natively because ITK 5.2 only
// bundles NIfTI-1, and Debian's libnifti2 exports the same symbol names as ITK's bundled
// niftiio (one process cannot hold both). NIfTI-1 goes through ITK (src/volume/itk/).
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/volume_io.h"
#include "sample_codec.h"

namespace isospline {

namespace {

// Header byte offsets from nifti2.h (struct nifti_2_header, 540 bytes, packed).
constexpr std::size_t kHeaderSize = 540;
constexpr std::size_t kMagic = 4, kDatatype = 12, kDim = 16, kPixdim = 104, kVoxOffset = 168,
                      kSclSlope = 176, kSclInter = 184, kQformCode = 344, kSformCode = 348, kQuatern = 352,
                      kSrow = 400;

struct Reader {
  const unsigned char* bytes;
  bool swap;
  template <typename T>
  T get(std::size_t offset) const {
    unsigned char b[sizeof(T)];
    std::memcpy(b, bytes + offset, sizeof(T));
    if (swap)
      for (std::size_t k = 0; k < sizeof(T) / 2; ++k) std::swap(b[k], b[sizeof(T) - 1 - k]);
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
};

std::optional<NrrdType> typeOfDatatype(int16_t code) {
  switch (code) {
    case 2: return NrrdType::UInt8;
    case 4: return NrrdType::Int16;
    case 8: return NrrdType::Int32;
    case 16: return NrrdType::Float;
    case 64: return NrrdType::Double;
    case 256: return NrrdType::Int8;
    case 512: return NrrdType::UInt16;
    case 768: return NrrdType::UInt32;
    case 1024: return NrrdType::Int64;
    case 1280: return NrrdType::UInt64;
    default: return std::nullopt;  // complex, RGB, float128, ...
  }
}

}  // namespace

Volume readNifti2(const std::string& path) {
  // gzopen reads uncompressed files transparently too.
  std::unique_ptr<gzFile_s, int (*)(gzFile)> gz(gzopen(path.c_str(), "rb"), gzclose);
  if (!gz) throw Error(path, "cannot open");
  unsigned char header[kHeaderSize];
  if (gzread(gz.get(), header, kHeaderSize) != static_cast<int>(kHeaderSize))
    throw Error(path, "truncated: shorter than the 540-byte NIfTI-2 header");
  int32_t sizeofHdr;
  std::memcpy(&sizeofHdr, header, 4);
  Reader r{header, false};
  if (sizeofHdr != 540) {
    r.swap = true;
    if (r.get<int32_t>(0) != 540) throw Error(path, "not a NIfTI-2 file (sizeof_hdr is not 540)");
  }
  if (std::memcmp(header + kMagic, "ni2\0", 4) == 0)
    throw Error(path, "two-file NIfTI-2 (.hdr + .img) is not supported; use a single .nii");
  if (std::memcmp(header + kMagic, "n+2\0", 4) != 0) throw Error(path, "not a NIfTI-2 file (bad magic)");
  const auto type = typeOfDatatype(r.get<int16_t>(kDatatype));
  if (!type) throw Error(path, "unsupported NIfTI datatype " + std::to_string(r.get<int16_t>(kDatatype)));

  const int64_t ndim = r.get<int64_t>(kDim);
  if (ndim < 1 || ndim > 7) throw Error(path, "dim[0] is " + std::to_string(ndim) + ", must be 1..7");
  Dims dims{1, 1, 1};
  for (int64_t a = 1; a <= ndim; ++a) {
    const int64_t n = r.get<int64_t>(kDim + 8 * static_cast<std::size_t>(a));
    if (n < 1) throw Error(path, "dim[" + std::to_string(a) + "] is " + std::to_string(n));
    if (a <= 3) dims[a - 1] = n;
    else if (n > 1) throw Error(path, "a " + std::to_string(ndim) + "-D image (a time series?); only 3-D volumes are supported");
  }
  const std::size_t typeSize = nrrdTypeSize(*type);
  const int64_t count = checkedVoxelCount(dims, typeSize, path);

  double pixdim[4];
  for (int a = 0; a < 4; ++a) pixdim[a] = r.get<double>(kPixdim + 8 * static_cast<std::size_t>(a));
  Volume v;
  v.format = "nifti";
  v.source = path;
  const int32_t qformCode = r.get<int32_t>(kQformCode), sformCode = r.get<int32_t>(kSformCode);
  Mat3 linear = Mat3::identity();  // RAS from index
  Vec3 offset{0, 0, 0};
  if (sformCode > 0) {
    for (int row = 0; row < 3; ++row) {
      for (int c = 0; c < 3; ++c) linear.m[row][c] = r.get<double>(kSrow + 32 * static_cast<std::size_t>(row) + 8 * static_cast<std::size_t>(c));
      offset[row] = r.get<double>(kSrow + 32 * static_cast<std::size_t>(row) + 24);
    }
  } else if (qformCode > 0) {
    // Quaternion (b, c, d) with a = sqrt(1 - b^2 - c^2 - d^2); qfac = pixdim[0] flips the k axis.
    const double b = r.get<double>(kQuatern), c = r.get<double>(kQuatern + 8), d = r.get<double>(kQuatern + 16);
    const double a = std::sqrt(std::max(0.0, 1 - (b * b + c * c + d * d)));
    const double qfac = pixdim[0] < 0 ? -1 : 1;
    const Mat3 rot = Mat3::fromRows({a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
                                    {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
                                    {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b});
    linear = rot * Mat3::diagonal({std::abs(pixdim[1]), std::abs(pixdim[2]), qfac * std::abs(pixdim[3])});
    for (int k = 0; k < 3; ++k) offset[k] = r.get<double>(kQuatern + 24 + 8 * static_cast<std::size_t>(k));
  } else {
    linear = Mat3::diagonal({std::abs(pixdim[1]) > 0 ? std::abs(pixdim[1]) : 1.0,
                             std::abs(pixdim[2]) > 0 ? std::abs(pixdim[2]) : 1.0,
                             std::abs(pixdim[3]) > 0 ? std::abs(pixdim[3]) : 1.0});
    warn(path + ": no qform or sform; direction is the identity and the origin 0");
  }
  // RAS -> LPS: negate the x and y rows.
  const Mat3 lpsFromRas = Mat3::diagonal({-1, -1, 1});
  if (sformCode > 0 || qformCode > 0) {
    linear = lpsFromRas * linear;
    offset = lpsFromRas * offset;
  }
  Vec3 columns[3];
  for (int c = 0; c < 3; ++c) {
    const double len = length(linear.column(c));
    if (!(len > 0) || !std::isfinite(len)) throw Error(path, "the sform/qform has a zero or non-finite axis");
    v.spacing[c] = len;
    columns[c] = linear.column(c) / len;
  }
  v.direction = Mat3::fromColumns(columns[0], columns[1], columns[2]);
  v.origin = offset;

  const int64_t voxOffset = r.get<int64_t>(kVoxOffset);
  if (voxOffset < static_cast<int64_t>(kHeaderSize)) throw Error(path, "vox_offset " + std::to_string(voxOffset) + " lies inside the header");
  if (gzseek(gz.get(), static_cast<z_off_t>(voxOffset), SEEK_SET) != static_cast<z_off_t>(voxOffset))
    throw Error(path, "truncated: ends before vox_offset " + std::to_string(voxOffset));
  v.allocate(dims, path);
  const uint64_t need = static_cast<uint64_t>(count) * typeSize;
  std::vector<unsigned char> bytes(std::size_t{1} << 20);
  uint64_t done = 0;
  while (done < need) {
    const auto chunk = static_cast<unsigned>(std::min<uint64_t>(bytes.size() / typeSize * typeSize, need - done));
    const int got = gzread(gz.get(), bytes.data(), chunk);
    if (got != static_cast<int>(chunk))
      throw Error(path, "truncated: " + std::to_string(done + (got > 0 ? got : 0)) + " of " + std::to_string(need) + " data bytes");
    detail::decodeSamples(bytes.data(), chunk / typeSize, *type, (std::endian::native == std::endian::big) != r.swap,
                          v.samples.data() + done / typeSize);
    done += chunk;
  }
  // scl_slope 0 (or non-finite) means "no scaling" (nifti2.h).
  const double slope = r.get<double>(kSclSlope), inter = r.get<double>(kSclInter);
  v.sourceType = voxelTypeOf(*type);
  if (std::isfinite(slope) && slope != 0 && (slope != 1 || (std::isfinite(inter) && inter != 0))) {
    for (float& s : v.samples) s = static_cast<float>(s * slope + (std::isfinite(inter) ? inter : 0.0));
    v.sourceType = VoxelType::Float32;  // as ITK reports scaled NIfTI-1
  }
  return v;
}

}  // namespace isospline
