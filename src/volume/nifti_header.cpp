// NIfTI-1 (https://nifti.nimh.nih.gov/pub/dist/src/niftilib/nifti1.h) and NIfTI-2
// (https://nifti.nimh.nih.gov/pub/dist/doc/nifti2.h) headers: parsing and checks, no IO.
#include "isospline/volume/nifti_header.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "isospline/core/error.h"

namespace isospline {

namespace {

struct Bytes {
  const unsigned char* data;
  bool swap;
  template <typename T>
  T get(std::size_t offset) const {
    unsigned char b[sizeof(T)];
    std::memcpy(b, data + offset, sizeof(T));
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

// Field offsets of the two layouts; NIfTI-1 stores float32/int16 where NIfTI-2 has 64 bits.
struct Layout {
  std::size_t size, magic, datatype, dim, pixdim, voxOffset, sclSlope, sclInter, qformCode, sformCode, quatern, srow;
  bool wide;  // NIfTI-2: int64 dims, double floats, int32 codes
};
constexpr Layout kNifti1{348, 344, 70, 40, 76, 108, 112, 116, 252, 254, 256, 280, false};
constexpr Layout kNifti2{540, 4, 12, 16, 104, 168, 176, 184, 344, 348, 352, 400, true};

struct Fields {
  Bytes b;
  Layout l;
  double real(std::size_t at, int i = 0) const {
    return l.wide ? b.get<double>(at + 8 * std::size_t(i)) : double(b.get<float>(at + 4 * std::size_t(i)));
  }
  int64_t dim(int i) const { return l.wide ? b.get<int64_t>(l.dim + 8 * std::size_t(i)) : b.get<int16_t>(l.dim + 2 * std::size_t(i)); }
  int32_t code(std::size_t at) const { return l.wide ? b.get<int32_t>(at) : b.get<int16_t>(at); }
};

std::string num(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

}  // namespace

NiftiHeader parseNiftiHeader(const unsigned char* bytes, std::size_t size, const std::string& file) {
  if (size < 4) throw Error(file, "truncated: shorter than a NIfTI header");
  int32_t sizeofHdr;
  std::memcpy(&sizeofHdr, bytes, 4);
  const int32_t swappedSize = int32_t(__builtin_bswap32(uint32_t(sizeofHdr)));
  NiftiHeader h;
  Layout layout;
  if (sizeofHdr == 348 || swappedSize == 348) layout = kNifti1, h.version = 1;
  else if (sizeofHdr == 540 || swappedSize == 540) layout = kNifti2, h.version = 2;
  else throw Error(file, "not a NIfTI file (sizeof_hdr is " + std::to_string(sizeofHdr) + ", not 348 or 540)");
  h.swapped = sizeofHdr != static_cast<int32_t>(layout.size);
  const std::string name = h.version == 1 ? "NIfTI-1" : "NIfTI-2";
  if (size < layout.size)
    throw Error(file, "truncated: " + std::to_string(size) + " bytes, shorter than the " + std::to_string(layout.size) +
                          "-byte " + name + " header");
  const Fields f{{bytes, h.swapped}, layout};

  const unsigned char* magic = bytes + layout.magic;
  const char* single = h.version == 1 ? "n+1" : "n+2";
  const char* pair = h.version == 1 ? "ni1" : "ni2";
  if (std::memcmp(magic, pair, 4) == 0) h.twoFile = true;
  else if (std::memcmp(magic, single, 4) != 0)
    throw Error(file, "not a " + name + " file (bad magic at byte " + std::to_string(layout.magic) +
                          (h.version == 1 ? "); Analyze 7.5 headers are refused: they carry no orientation"
                                          : ")"));
  if (h.version == 2 && h.twoFile) throw Error(file, "two-file NIfTI-2 (.hdr + .img) is not supported; use a single .nii");

  h.datatype = f.b.get<int16_t>(layout.datatype);
  const auto type = typeOfDatatype(h.datatype);
  if (!type) throw Error(file, "unsupported NIfTI datatype " + std::to_string(h.datatype));
  h.type = *type;

  h.ndim = f.dim(0);
  if (h.ndim < 1 || h.ndim > 7) throw Error(file, "dim[0] is " + std::to_string(h.ndim) + ", must be 1..7");
  for (int a = 1; a <= h.ndim; ++a) {
    const int64_t n = f.dim(a);
    if (n < 1) throw Error(file, "dim[" + std::to_string(a) + "] is " + std::to_string(n) + ", must be positive");
    if (a <= 3) h.dims[std::size_t(a - 1)] = n;
    else if (n > 1) throw Error(file, "a " + std::to_string(h.ndim) + "-D image (a time series?); only 3-D volumes are supported");
  }
  checkedVoxelCount(h.dims, nrrdTypeSize(h.type), file);

  for (int a = 0; a < 8; ++a) h.pixdim[a] = f.real(layout.pixdim, a);
  for (int a = 1; a <= std::min<int64_t>(h.ndim, 3); ++a)
    if (!std::isfinite(h.pixdim[a])) throw Error(file, "pixdim[" + std::to_string(a) + "] is not finite");

  const double voxOffset = layout.wide ? double(f.b.get<int64_t>(layout.voxOffset)) : f.real(layout.voxOffset);
  if (!std::isfinite(voxOffset) || voxOffset < 0 || voxOffset > 0x1p53)
    throw Error(file, "vox_offset " + num(voxOffset) + " is not a byte offset");
  h.voxOffset = static_cast<int64_t>(voxOffset);
  if (!h.twoFile && h.voxOffset < static_cast<int64_t>(layout.size))
    throw Error(file, "vox_offset " + std::to_string(h.voxOffset) + " lies inside the header");

  h.sclSlope = f.real(layout.sclSlope);
  h.sclInter = f.real(layout.sclInter);
  if (h.sclSlope != 0 && (!std::isfinite(h.sclSlope) || !std::isfinite(h.sclInter)))
    throw Error(file, "scl_slope/scl_inter (" + num(h.sclSlope) + ", " + num(h.sclInter) + ") are not finite");

  h.qformCode = f.code(layout.qformCode);
  h.sformCode = f.code(layout.sformCode);
  for (int k = 0; k < 3; ++k) {
    h.quatern[k] = f.real(layout.quatern, k);
    h.qoffset[k] = f.real(layout.quatern, 3 + k);
    for (int c = 0; c < 4; ++c) h.srow[k][c] = f.real(layout.srow, 4 * k + c);
  }
  // Checked here, with the geometry each transform implies, so neither ITK nor we ever use one
  // that is not finite or singular (Volume::checkGeometry repeats the common rule on the result).
  auto singular = [](const Mat3& m) {
    double lengths = 1;
    for (int c = 0; c < 3; ++c) lengths *= length(m.column(c));
    const double det = m.determinant();
    return !std::isfinite(det) || !(lengths > 0) || std::abs(det) < 1e-9 * lengths;
  };
  if (h.sformCode > 0) {
    Mat3 m;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c)
        if (!std::isfinite(h.srow[r][c])) throw Error(file, "the sform (srow_" + std::string(1, "xyz"[r]) + ") is not finite");
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m.m[std::size_t(r)][std::size_t(c)] = h.srow[r][c];
    if (singular(m)) throw Error(file, "the sform is singular (an axis of zero length or two parallel axes)");
  }
  const bool usesPixdim = h.qformCode > 0 || h.sformCode <= 0;
  if (h.qformCode > 0) {
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(h.quatern[k]) || !std::isfinite(h.qoffset[k])) throw Error(file, "the qform is not finite");
    const double q = h.quatern[0] * h.quatern[0] + h.quatern[1] * h.quatern[1] + h.quatern[2] * h.quatern[2];
    if (q > 1 + 1e-4) throw Error(file, "the qform quaternion (b, c, d) is longer than 1");
  }
  if (usesPixdim)
    for (int a = 1; a <= 3; ++a)
      if (a <= h.ndim && h.pixdim[a] == 0)
        throw Error(file, "pixdim[" + std::to_string(a) + "] is 0 (a voxel of zero size)" +
                              (h.qformCode > 0 ? std::string(" and the qform uses it") : std::string()));
  return h;
}

NiftiGeometry niftiGeometry(const NiftiHeader& h, const std::string& file) {
  NiftiGeometry g;
  Mat3 linear = Mat3::identity();  // RAS from index
  Vec3 offset{0, 0, 0};
  auto pix = [&](int a) { return a <= h.ndim && std::abs(h.pixdim[a]) > 0 ? std::abs(h.pixdim[a]) : 1.0; };
  if (h.sformCode > 0) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) linear.m[std::size_t(r)][std::size_t(c)] = h.srow[r][c];
      offset[r] = h.srow[r][3];
    }
  } else if (h.qformCode > 0) {
    // Quaternion (b, c, d) with a = sqrt(1 - b^2 - c^2 - d^2); qfac = pixdim[0] flips the k axis.
    const double b = h.quatern[0], c = h.quatern[1], d = h.quatern[2];
    const double a = std::sqrt(std::max(0.0, 1 - (b * b + c * c + d * d)));
    const double qfac = h.pixdim[0] < 0 ? -1 : 1;
    const Mat3 rot = Mat3::fromRows({a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
                                    {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
                                    {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b});
    linear = rot * Mat3::diagonal({pix(1), pix(2), qfac * pix(3)});
    for (int k = 0; k < 3; ++k) offset[k] = h.qoffset[k];
  } else {
    linear = Mat3::diagonal({pix(1), pix(2), pix(3)});
    g.fromXform = false;
  }
  if (g.fromXform) {  // RAS -> LPS: negate the x and y rows
    const Mat3 lpsFromRas = Mat3::diagonal({-1, -1, 1});
    linear = lpsFromRas * linear;
    offset = lpsFromRas * offset;
  }
  Vec3 columns[3];
  for (int c = 0; c < 3; ++c) {
    const double len = length(linear.column(c));
    if (!(len > 0) || !std::isfinite(len)) throw Error(file, "the sform/qform has a zero or non-finite axis");
    g.spacing[c] = len;
    columns[c] = linear.column(c) / len;
  }
  g.direction = Mat3::fromColumns(columns[0], columns[1], columns[2]);
  g.origin = offset;
  return g;
}

}  // namespace isospline
