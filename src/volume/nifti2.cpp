// NIfTI-2 (https://nifti.nimh.nih.gov/pub/dist/doc/nifti2.h): read natively because ITK 5.2 only
// bundles NIfTI-1, and Debian's libnifti2 exports the same symbol names as ITK's bundled
// niftiio (one process cannot hold both). NIfTI-1 goes through ITK (src/volume/itk/).
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/nifti_header.h"
#include "isospline/volume/volume_io.h"
#include "sample_codec.h"

namespace isospline {

namespace {

bool isGzip(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char magic[2] = {0, 0};
  in.read(reinterpret_cast<char*>(magic), 2);
  return in.gcount() == 2 && magic[0] == 0x1f && magic[1] == 0x8b;
}

// The .img beside a two-file header: a.hdr -> a.img, a.hdr.gz -> a.img.gz (either case).
std::string imageFileOf(const std::string& header) {
  std::string img = header;
  const std::size_t at = img.rfind(".hdr") != std::string::npos ? img.rfind(".hdr") : img.rfind(".HDR");
  if (at == std::string::npos) throw Error(header, "a two-file NIfTI header (magic ni1) must be named .hdr");
  img.replace(at, 4, img.compare(at, 4, ".hdr") == 0 ? ".img" : ".IMG");
  return img;
}

}  // namespace

NiftiHeader checkNiftiFile(const std::string& path) {
  const uint64_t fileBytes = requireRegularFile(path);
  // gzopen reads uncompressed files transparently too.
  std::unique_ptr<gzFile_s, int (*)(gzFile)> gz(gzopen(path.c_str(), "rb"), gzclose);
  if (!gz) throw Error(path, "cannot open");
  unsigned char header[kNifti2HeaderSize];
  const int got = gzread(gz.get(), header, kNifti2HeaderSize);
  if (got < 0) {
    int code = 0;
    const char* why = gzerror(gz.get(), &code);
    throw Error(path, std::string("corrupt compressed data: ") + (why ? why : "zlib error"));
  }
  gz.reset();
  const NiftiHeader h = parseNiftiHeader(header, got > 0 ? std::size_t(got) : 0, path);
  const uint64_t need = uint64_t(h.dims[0] * h.dims[1] * h.dims[2]) * nrrdTypeSize(h.type);
  const std::string data = h.twoFile ? imageFileOf(path) : path;
  const uint64_t dataBytes = h.twoFile ? requireRegularFile(data, path) : fileBytes;
  const uint64_t offset = uint64_t(h.voxOffset);
  if (!isGzip(data)) {
    if (dataBytes < offset || dataBytes - offset < need)
      throw Error(data, "truncated: " + std::to_string(dataBytes > offset ? dataBytes - offset : 0) +
                            " bytes of data after vox_offset " + std::to_string(offset) + ", the header needs " +
                            std::to_string(need));
    if (dataBytes - offset > need && !h.twoFile)
      warn(data + ": " + std::to_string(dataBytes - offset - need) + " bytes after the image data are ignored");
    return h;
  }
  checkDataFits(data, dataBytes, offset + need, DataEncoding::Deflate);
  std::ifstream in(data, std::ios::binary);
  inflateBounded(in, offset, nullptr, need, data);  // throws when short, corrupt or failing its CRC
  return h;
}

void restoreNiftiNonfinite(const std::string& path, const NiftiHeader& h, Volume& volume) {
  if (h.type != NrrdType::Float && h.type != NrrdType::Double) return;
  const std::string data = h.twoFile ? imageFileOf(path) : path;
  std::unique_ptr<gzFile_s, int (*)(gzFile)> gz(gzopen(data.c_str(), "rb"), gzclose);
  if (!gz || gzseek(gz.get(), static_cast<z_off_t>(h.voxOffset), SEEK_SET) != static_cast<z_off_t>(h.voxOffset))
    throw Error(data, "cannot reread the image data");
  const std::size_t typeSize = nrrdTypeSize(h.type);
  const uint64_t count = volume.samples.size();
  std::vector<unsigned char> bytes(std::size_t{1} << 20);
  std::vector<float> decoded(bytes.size() / typeSize);
  for (uint64_t done = 0; done < count;) {
    const auto n = static_cast<std::size_t>(std::min<uint64_t>(decoded.size(), count - done));
    if (gzread(gz.get(), bytes.data(), static_cast<unsigned>(n * typeSize)) != static_cast<int>(n * typeSize))
      throw Error(data, "truncated while rereading the image data");
    detail::decodeSamples(bytes.data(), n, h.type, (std::endian::native == std::endian::big) != h.swapped, decoded.data());
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(decoded[i])) volume.samples[done + i] = decoded[i];
    done += n;
  }
}

Volume readNifti2(const std::string& path) {
  const NiftiHeader h = checkNiftiFile(path);
  if (h.version != 2) throw Error(path, "not a NIfTI-2 file (sizeof_hdr is not 540)");
  const NiftiGeometry g = niftiGeometry(h, path);
  if (!g.fromXform) warn(path + ": no qform or sform; direction is the identity and the origin 0");
  Volume v;
  v.format = "nifti";
  v.source = path;
  v.spacing = g.spacing;
  v.direction = g.direction;
  v.origin = g.origin;

  std::unique_ptr<gzFile_s, int (*)(gzFile)> gz(gzopen(path.c_str(), "rb"), gzclose);
  if (!gz) throw Error(path, "cannot open");
  if (gzseek(gz.get(), static_cast<z_off_t>(h.voxOffset), SEEK_SET) != static_cast<z_off_t>(h.voxOffset))
    throw Error(path, "truncated: ends before vox_offset " + std::to_string(h.voxOffset));
  v.allocate(h.dims, path);
  const std::size_t typeSize = nrrdTypeSize(h.type);
  const uint64_t need = static_cast<uint64_t>(v.voxelCount()) * typeSize;
  std::vector<unsigned char> bytes(std::size_t{1} << 20);
  uint64_t done = 0;
  while (done < need) {
    const auto chunk = static_cast<unsigned>(std::min<uint64_t>(bytes.size() / typeSize * typeSize, need - done));
    const int got = gzread(gz.get(), bytes.data(), chunk);
    if (got != static_cast<int>(chunk))
      throw Error(path, "truncated: " + std::to_string(done + (got > 0 ? got : 0)) + " of " + std::to_string(need) + " data bytes");
    detail::decodeSamples(bytes.data(), chunk / typeSize, h.type, (std::endian::native == std::endian::big) != h.swapped,
                          v.samples.data() + done / typeSize);
    done += chunk;
  }
  // scl_slope 0 means "no scaling" (nifti2.h).
  const double slope = h.sclSlope, inter = h.sclInter;
  v.sourceType = voxelTypeOf(h.type);
  if (slope != 0 && (slope != 1 || inter != 0)) {
    for (float& s : v.samples) s = static_cast<float>(s * slope + inter);
    v.sourceType = VoxelType::Float32;  // as ITK reports scaled NIfTI-1
  }
  return v;
}

}  // namespace isospline
