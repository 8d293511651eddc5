// MetaImage headers (https://itk.org/Wiki/ITK/MetaIO/Documentation): parsing, checks, and the
// data-size checks ITK's MetaIO does not make.
#include "isospline/volume/metaimage_header.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/nrrd.h"

namespace isospline {

namespace {

namespace fs = std::filesystem;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string> words(std::string_view s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    auto space = [&](std::size_t k) { return s[k] == ' ' || s[k] == '\t' || s[k] == '\r' || s[k] == '\n'; };
    while (i < s.size() && space(i)) ++i;
    std::size_t j = i;
    while (j < s.size() && !space(j)) ++j;
    if (j > i) out.emplace_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

std::vector<double> numbers(std::string_view value, const std::string& key, const std::string& file) {
  std::vector<double> out;
  for (const std::string& w : words(value)) {
    double v = 0;
    const auto [ptr, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
    if (ec != std::errc() || ptr != w.data() + w.size())
      throw Error(file, key + ": '" + w.substr(0, 30) + "' is not a number");
    if (!std::isfinite(v)) throw Error(file, key + " is not finite");
    out.push_back(v);
  }
  return out;
}

int64_t integer(std::string_view value, const std::string& key, const std::string& file) {
  const auto v = numbers(value, key, file);
  if (v.size() != 1 || v[0] != std::floor(v[0]) || std::abs(v[0]) > 0x1p53)
    throw Error(file, key + " must be one integer");
  return static_cast<int64_t>(v[0]);
}

uint64_t elementSizeOf(std::string_view type) {
  static const std::pair<std::string_view, uint64_t> sizes[] = {
      {"MET_CHAR", 1}, {"MET_UCHAR", 1}, {"MET_SHORT", 2}, {"MET_USHORT", 2}, {"MET_INT", 4}, {"MET_UINT", 4},
      {"MET_LONG", 4}, {"MET_ULONG", 4}, {"MET_LONG_LONG", 8}, {"MET_ULONG_LONG", 8}, {"MET_FLOAT", 4},
      {"MET_DOUBLE", 8}};
  for (const auto& [name, size] : sizes)
    if (type == name) return size;
  return 0;
}

}  // namespace

MetaImageHeader parseMetaImageHeader(std::string_view text, const std::string& file) {
  MetaImageHeader h;
  std::vector<double> spacing, origin, matrix;
  std::vector<int64_t> dimSize;
  int64_t channels = 1;
  std::size_t pos = 0;
  bool sawDataFile = false;
  while (pos < text.size() && !sawDataFile) {
    std::size_t end = text.find('\n', pos);
    const std::size_t next = end == std::string_view::npos ? text.size() : end + 1;
    const std::string_view line = text.substr(pos, next - pos - (end == std::string_view::npos ? 0 : 1));
    pos = next;
    const std::size_t eq = line.find('=');
    if (eq == std::string_view::npos) {
      if (!trim(line).empty()) throw Error(file, "header line '" + std::string(trim(line).substr(0, 40)) + "' has no '='");
      continue;
    }
    const std::string key(trim(line.substr(0, eq)));
    const std::string_view value = trim(line.substr(eq + 1));
    if (key == "NDims") {
      const int64_t n = integer(value, key, file);
      if (n < 1 || n > 16) throw Error(file, "NDims is " + std::to_string(n) + ", must be 1..16");
      h.ndims = int(n);
    } else if (key == "DimSize") {
      for (double d : numbers(value, key, file)) {
        if (d < 1 || d != std::floor(d) || d > 0x1p53) throw Error(file, "DimSize entries must be positive integers");
        dimSize.push_back(static_cast<int64_t>(d));
      }
    } else if (key == "ElementType") {
      h.elementSize = elementSizeOf(value);
      if (h.elementSize == 0) throw Error(file, "unsupported ElementType '" + std::string(value.substr(0, 30)) + "'");
    } else if (key == "ElementNumberOfChannels") {
      channels = integer(value, key, file);
    } else if (key == "CompressedData") {
      h.compressed = value == "True" || value == "true" || value == "TRUE" || value == "1";
    } else if (key == "CompressedDataSize") {
      h.compressedSize = integer(value, key, file);
    } else if (key == "HeaderSize") {
      h.headerSize = integer(value, key, file);
      if (h.headerSize < -1) throw Error(file, "HeaderSize must be -1 or a byte count");
    } else if (key == "ElementSpacing" || (key == "ElementSize" && spacing.empty())) {
      spacing = numbers(value, key, file);
    } else if (key == "Offset" || key == "Origin" || key == "Position") {
      origin = numbers(value, key, file);
    } else if (key == "TransformMatrix" || key == "Rotation" || key == "Orientation") {
      matrix = numbers(value, key, file);
    } else if (key == "ElementDataFile") {
      const auto w = words(value);
      if (w.empty()) throw Error(file, "ElementDataFile is empty");
      h.dataFile = w[0];
      h.dataFileArgs.assign(w.begin() + 1, w.end());
      h.dataOffset = pos;
      sawDataFile = true;
    }
  }
  if (h.ndims == 0) throw Error(file, "no NDims");
  if (dimSize.size() != std::size_t(h.ndims))
    throw Error(file, "DimSize has " + std::to_string(dimSize.size()) + " entries, NDims is " + std::to_string(h.ndims));
  for (int a = 0; a < h.ndims; ++a) {
    if (a < 3) h.dims[std::size_t(a)] = dimSize[std::size_t(a)];
    else if (dimSize[std::size_t(a)] > 1)
      throw Error(file, "a " + std::to_string(h.ndims) + "-D image; only 3-D volumes are supported");
  }
  if (h.elementSize == 0) throw Error(file, "no ElementType");
  if (channels != 1) throw Error(file, "has " + std::to_string(channels) + " channels per voxel; only scalar volumes are supported");
  if (!sawDataFile) throw Error(file, "no ElementDataFile (it must end the header)");
  checkedVoxelCount(h.dims, h.elementSize, file);
  const std::size_t n = std::size_t(h.ndims);
  if (!spacing.empty()) {
    if (spacing.size() != n) throw Error(file, "ElementSpacing needs " + std::to_string(n) + " values");
    for (double s : spacing)
      if (s == 0) throw Error(file, "ElementSpacing has a zero spacing");
  }
  if (!origin.empty() && origin.size() != n) throw Error(file, "Offset needs " + std::to_string(n) + " values");
  if (!matrix.empty()) {
    if (matrix.size() != n * n) throw Error(file, "TransformMatrix needs " + std::to_string(n * n) + " values");
    if (n == 3) {
      Mat3 m;
      for (std::size_t r = 0; r < 3; ++r)
        for (std::size_t c = 0; c < 3; ++c) m.m[r][c] = matrix[3 * r + c];
      double lengths = 1;
      for (int c = 0; c < 3; ++c) lengths *= length(m.column(c));
      if (!(lengths > 0) || std::abs(m.determinant()) < 1e-9 * lengths) throw Error(file, "TransformMatrix is singular");
    }
  }
  if (h.dataFile == "LIST") {
    // The remaining lines name the files, one or more per line.
    h.listFiles = words(text.substr(pos));
  }
  return h;
}

MetaImageHeader checkMetaImageFile(const std::string& path) {
  const uint64_t headerFileBytes = requireRegularFile(path);
  std::string text(std::min<uint64_t>(headerFileBytes, uint64_t{1} << 20), '\0');
  {
    std::ifstream in(path, std::ios::binary);
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<std::size_t>(in.gcount()));
  }
  const bool local = [&] {
    // Parse only through the ElementDataFile line for LOCAL data: the rest is binary.
    const std::size_t at = text.find("ElementDataFile");
    if (at == std::string::npos) return false;
    const std::size_t end = text.find('\n', at);
    return text.substr(at, end == std::string::npos ? std::string::npos : end - at).find("LOCAL") != std::string::npos;
  }();
  if (local) {
    const std::size_t at = text.find("ElementDataFile");
    const std::size_t end = text.find('\n', at);
    text.resize(end == std::string::npos ? text.size() : end + 1);
  }
  MetaImageHeader h = parseMetaImageHeader(text, path);
  const uint64_t need = uint64_t(h.dims[0] * h.dims[1] * h.dims[2]) * h.elementSize;

  struct Piece {
    std::string file;
    uint64_t size, start;
  };
  std::vector<Piece> pieces;
  const fs::path dir = fs::path(path).parent_path();
  auto named = [&](const std::string& name) {
    const fs::path p(name);
    const std::string file = (p.is_absolute() ? p : dir / p).string();
    const uint64_t size = requireRegularFile(file, path);
    pieces.push_back({file, size, 0});
  };
  int sliceDims = h.ndims - 1;  // LIST and patterns: each file holds one slice unless told
  if (h.dataFile == "LOCAL") {
    pieces.push_back({path, headerFileBytes, h.dataOffset});
  } else if (h.dataFile == "LIST") {
    if (!h.dataFileArgs.empty()) sliceDims = int(integer(h.dataFileArgs[0], "ElementDataFile LIST", path));
    for (const std::string& f : h.listFiles) named(f);
  } else if (h.dataFileArgs.size() >= 3) {
    if (!patternHasOneIntConversion(h.dataFile))
      throw Error(path, "ElementDataFile pattern '" + h.dataFile.substr(0, 60) + "' needs exactly one %d conversion");
    const int64_t first = integer(h.dataFileArgs[0], "ElementDataFile", path),
                  last = integer(h.dataFileArgs[1], "ElementDataFile", path),
                  step = integer(h.dataFileArgs[2], "ElementDataFile", path);
    if (h.dataFileArgs.size() >= 4) sliceDims = int(integer(h.dataFileArgs[3], "ElementDataFile", path));
    if (step == 0 || (last - first) / step < 0 || (last - first) / step > 1000000)
      throw Error(path, "ElementDataFile pattern range is empty or too long");
    for (int64_t i = first; step > 0 ? i <= last : i >= last; i += step) named(formatPattern(h.dataFile, i));
  } else {
    named(h.dataFile);
  }
  if (sliceDims < 1 || sliceDims > h.ndims) throw Error(path, "ElementDataFile: slice dimension out of range");
  if (pieces.empty()) throw Error(path, "ElementDataFile names no file");
  uint64_t perFile = need;
  if (pieces.size() > 1) {
    uint64_t slab = h.elementSize;
    for (int a = 0; a < std::min(sliceDims, 3); ++a) slab *= uint64_t(h.dims[std::size_t(a)]);
    if (slab * pieces.size() != need)
      throw Error(path, std::to_string(pieces.size()) + " data files do not match DimSize (" + std::to_string(need) +
                            " bytes in slabs of " + std::to_string(slab) + ")");
    perFile = slab;
  }
  for (Piece& piece : pieces) {
    uint64_t start = piece.start;
    if (piece.file != path || h.dataFile != "LOCAL") {
      if (h.headerSize == -1) start = piece.size >= perFile ? piece.size - perFile : 0;
      else start = uint64_t(h.headerSize);
    }
    const uint64_t have = piece.size > start ? piece.size - start : 0;
    const std::string by = piece.file == path ? std::string() : path;
    if (!h.compressed) {
      checkDataFits(piece.file, have, perFile, DataEncoding::Raw, by);
      continue;
    }
    checkDataFits(piece.file, have, perFile, DataEncoding::Deflate, by);
    std::ifstream in(piece.file, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(start));
    inflateBounded(in, 0, nullptr, perFile, piece.file);
  }
  return h;
}

}  // namespace isospline
