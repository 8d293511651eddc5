// Helpers shared by the volume-reader tests (nrrd, raw/NIfTI-2, ITK): the message of the Error a
// call throws, and gzip-compressed bytes for building .gz inputs by hand.
#pragma once

#include <zlib.h>

#include <fstream>
#include <functional>
#include <iterator>
#include <string>

#include "isospline/error.h"
#include "temp_dir.h"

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

}  // namespace isospline::test
