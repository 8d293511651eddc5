#include "isospline/volume/input_checks.h"

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <istream>
#include <memory>
#include <vector>

#include "isospline/core/error.h"

namespace isospline {

uint64_t requireRegularFile(const std::string& path, const std::string& namedBy) {
  const std::string by = namedBy.empty() ? std::string() : " (named by " + namedBy + ")";
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) throw Error(path, "does not exist" + by);
    throw Error(path, std::string("cannot read: ") + std::strerror(errno) + by);
  }
  const char* kind = S_ISDIR(st.st_mode)    ? "a directory"
                     : S_ISFIFO(st.st_mode) ? "a FIFO (named pipe)"
                     : S_ISCHR(st.st_mode)  ? "a character device"
                     : S_ISBLK(st.st_mode)  ? "a block device"
                     : S_ISSOCK(st.st_mode) ? "a socket"
                                            : nullptr;
  if (kind) throw Error(path, std::string("is ") + kind + ", not a regular file" + by);
  if (!S_ISREG(st.st_mode)) throw Error(path, "is not a regular file" + by);
  return static_cast<uint64_t>(st.st_size);
}

std::string byteCountText(uint64_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + " bytes";
  const char* units[] = {"KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  double v = double(bytes);
  int u = -1;
  while (v >= 1024 && u < 5) {
    v /= 1024;
    ++u;
  }
  char text[32];
  std::snprintf(text, sizeof text, "%.1f %s", v, units[u]);
  return text;
}

void checkDataFits(const std::string& file, uint64_t haveBytes, uint64_t needBytes, DataEncoding encoding,
                   const std::string& namedBy) {
  const std::string by = namedBy.empty() ? std::string() : " (named by " + namedBy + ")";
  switch (encoding) {
    case DataEncoding::Raw:
      if (haveBytes < needBytes)
        throw Error(file, "truncated: " + std::to_string(haveBytes) + " bytes of data, the header needs " +
                              std::to_string(needBytes) + by);
      return;
    case DataEncoding::Deflate:
      // Compare without overflow: have * ratio < need.
      if (haveBytes < needBytes / kMaxDeflateRatio)
        throw Error(file, "truncated: " + std::to_string(haveBytes) + " bytes of compressed data cannot hold the " +
                              byteCountText(needBytes) + " the header declares (deflate expands at most " +
                              std::to_string(kMaxDeflateRatio) + "x)" + by);
      return;
    case DataEncoding::Ascii:
      if (needBytes > 0 && haveBytes < 2 * needBytes - 1)
        throw Error(file, "truncated: " + std::to_string(haveBytes) + " bytes of text cannot hold the " +
                              std::to_string(needBytes) + " values the header declares" + by);
      return;
  }
}

bool inflateBounded(std::istream& in, uint64_t skip, unsigned char* out, uint64_t want, const std::string& file) {
  z_stream zs{};
  if (inflateInit2(&zs, 15 + 32) != Z_OK) throw Error(file, "zlib initialisation failed");
  std::unique_ptr<z_stream, int (*)(z_stream*)> guard(&zs, inflateEnd);
  std::vector<unsigned char> input(1 << 16);
  std::vector<unsigned char> scratch(1 << 16);
  constexpr uint64_t kLookAhead = uint64_t{1} << 20;
  const uint64_t total = skip + want;
  uint64_t produced = 0;  // decoded bytes, skipped ones included
  bool ended = false;
  auto corrupt = [&](int rc) {
    return Error(file, std::string("corrupt compressed data: ") + (zs.msg ? zs.msg : "zlib error " + std::to_string(rc)));
  };
  while (produced < total + kLookAhead) {
    if (zs.avail_in == 0) {
      in.read(reinterpret_cast<char*>(input.data()), static_cast<std::streamsize>(input.size()));
      zs.avail_in = static_cast<uInt>(in.gcount());
      zs.next_in = input.data();
      if (zs.avail_in == 0) break;
    }
    const bool intoOut = out && produced >= skip && produced < total;
    if (intoOut) {
      zs.next_out = out + (produced - skip);
      zs.avail_out = static_cast<uInt>(std::min<uint64_t>(total - produced, 1u << 30));
    } else {
      // Skipped bytes, counted-only bytes, or the look-ahead after the declared data.
      const uint64_t limit = produced < skip ? skip - produced : produced < total ? total - produced : scratch.size();
      zs.next_out = scratch.data();
      zs.avail_out = static_cast<uInt>(std::min<uint64_t>(limit, scratch.size()));
    }
    const uInt before = zs.avail_out;
    const int rc = inflate(&zs, Z_NO_FLUSH);
    produced += before - zs.avail_out;
    if (rc == Z_STREAM_END) {
      // Concatenated gzip members (pigz, cat a.gz b.gz) continue the data.
      if (zs.avail_in == 0 && in.peek() == std::char_traits<char>::eof()) {
        ended = true;
        break;
      }
      if (inflateReset(&zs) != Z_OK) throw Error(file, "zlib reset failed");
      continue;
    }
    if (rc == Z_NEED_DICT || rc == Z_DATA_ERROR || rc == Z_MEM_ERROR || rc == Z_STREAM_ERROR) throw corrupt(rc);
    if (rc == Z_BUF_ERROR && zs.avail_in != 0 && zs.avail_out != 0) throw corrupt(rc);
  }
  if (produced < total)
    throw Error(file, "truncated: the compressed data ends after " + std::to_string(produced > skip ? produced - skip : 0) +
                          " of " + std::to_string(want) + " bytes");
  if (!ended && produced < total + kLookAhead)  // the input ran out inside the stream
    throw Error(file, "truncated: the compressed stream ends without its end marker and checksum");
  return produced == total;
}

}  // namespace isospline
