// Helpers shared by the volume-reader tests (nrrd, raw/NIfTI-2, ITK): the message of the Error a
// call throws, gzip-compressed bytes for building .gz inputs by hand, and 16-bit samples in a
// chosen byte order.
#pragma once

#include <zlib.h>

#include <cstdint>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "support/temp_dir.h"

namespace isospline::test {

// The message of the isospline::Error `f` throws, or "" when it throws none.
inline std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// `raw` compressed by zlib's gzip writer (through a scratch file in `dir`).
inline std::string gzipped(const std::string& raw, const TempDir& dir) {
  const std::string path = dir.file("tmp.gz");
  gzFile gz = gzopen(path.c_str(), "wb");
  gzwrite(gz, raw.data(), static_cast<unsigned>(raw.size()));
  gzclose(gz);
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Bytes of 16-bit values in the requested byte order, independent of the host's.
inline std::string int16Bytes(const std::vector<int>& values, bool bigEndian) {
  std::string out;
  for (int v : values) {
    const auto u = static_cast<uint16_t>(static_cast<int16_t>(v));
    const char lo = static_cast<char>(u & 0xff), hi = static_cast<char>(u >> 8);
    if (bigEndian) {
      out += hi;
      out += lo;
    } else {
      out += lo;
      out += hi;
    }
  }
  return out;
}

}  // namespace isospline::test
