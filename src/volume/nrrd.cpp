#include "isospline/volume/nrrd.h"

#include <fcntl.h>
#include <unistd.h>

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>

#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/volume_io.h"
#include "isospline/core/uninitialized_array.h"
#include "sample_codec.h"

namespace isospline {

namespace fs = std::filesystem;

std::size_t nrrdTypeSize(NrrdType type) {
  switch (type) {
    case NrrdType::Int8:
    case NrrdType::UInt8: return 1;
    case NrrdType::Int16:
    case NrrdType::UInt16: return 2;
    case NrrdType::Int32:
    case NrrdType::UInt32:
    case NrrdType::Float: return 4;
    case NrrdType::Int64:
    case NrrdType::UInt64:
    case NrrdType::Double: return 8;
  }
  return 1;
}

std::optional<NrrdType> parseNrrdType(std::string_view name) {
  // The spellings the NRRD format page lists for each type.
  struct Spelling {
    const char* name;
    NrrdType type;
  };
  static const Spelling spellings[] = {
      {"signed char", NrrdType::Int8},       {"int8", NrrdType::Int8},
      {"int8_t", NrrdType::Int8},            {"uchar", NrrdType::UInt8},
      {"unsigned char", NrrdType::UInt8},    {"uint8", NrrdType::UInt8},
      {"uint8_t", NrrdType::UInt8},          {"short", NrrdType::Int16},
      {"short int", NrrdType::Int16},        {"signed short", NrrdType::Int16},
      {"signed short int", NrrdType::Int16}, {"int16", NrrdType::Int16},
      {"int16_t", NrrdType::Int16},          {"ushort", NrrdType::UInt16},
      {"unsigned short", NrrdType::UInt16},  {"unsigned short int", NrrdType::UInt16},
      {"uint16", NrrdType::UInt16},          {"uint16_t", NrrdType::UInt16},
      {"int", NrrdType::Int32},              {"signed int", NrrdType::Int32},
      {"int32", NrrdType::Int32},            {"int32_t", NrrdType::Int32},
      {"uint", NrrdType::UInt32},            {"unsigned int", NrrdType::UInt32},
      {"uint32", NrrdType::UInt32},          {"uint32_t", NrrdType::UInt32},
      {"longlong", NrrdType::Int64},         {"long long", NrrdType::Int64},
      {"long long int", NrrdType::Int64},    {"signed long long", NrrdType::Int64},
      {"signed long long int", NrrdType::Int64}, {"int64", NrrdType::Int64},
      {"int64_t", NrrdType::Int64},          {"ulonglong", NrrdType::UInt64},
      {"unsigned long long", NrrdType::UInt64}, {"unsigned long long int", NrrdType::UInt64},
      {"uint64", NrrdType::UInt64},          {"uint64_t", NrrdType::UInt64},
      {"float", NrrdType::Float},            {"double", NrrdType::Double},
  };
  for (const Spelling& s : spellings)
    if (name == s.name) return s.type;
  return std::nullopt;
}

VoxelType voxelTypeOf(NrrdType type) {
  switch (type) {
    case NrrdType::Int8: return VoxelType::Int8;
    case NrrdType::UInt8: return VoxelType::UInt8;
    case NrrdType::Int16: return VoxelType::Int16;
    case NrrdType::UInt16: return VoxelType::UInt16;
    case NrrdType::Int32: return VoxelType::Int32;
    case NrrdType::UInt32: return VoxelType::UInt32;
    case NrrdType::Float: return VoxelType::Float32;
    case NrrdType::Int64:
    case NrrdType::UInt64:
    case NrrdType::Double: return VoxelType::Float64;
  }
  return VoxelType::Float32;
}

namespace {

constexpr int kMaxDimension = 16;            // Teem's NRRD_DIM_MAX
constexpr int64_t kMaxDataFiles = 1 << 20;   // more files than any real series has

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> splitWords(std::string_view s) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    const std::size_t start = i;
    while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    if (i > start) words.push_back(s.substr(start, i - start));
  }
  return words;
}

std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& file) : text_(text), file_(file) {}

  NrrdHeader parse();

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw Error(file_, (line_ > 0 ? "header line " + std::to_string(line_) + ": " : std::string()) + why);
  }

  int64_t parseInt(std::string_view word, const char* field) const {
    word = trim(word);
    int64_t v = 0;
    auto [ptr, ec] = std::from_chars(word.data(), word.data() + word.size(), v);
    if (ec != std::errc() || ptr != word.data() + word.size() || word.empty())
      fail(std::string(field) + ": '" + std::string(word.substr(0, 40)) + "' is not an integer");
    return v;
  }

  double parseDouble(std::string_view word, const char* field) const {
    word = trim(word);
    const std::string l = lower(word);
    if (l == "nan") return std::numeric_limits<double>::quiet_NaN();
    double v = 0;
    auto [ptr, ec] = std::from_chars(word.data(), word.data() + word.size(), v);
    if (ec != std::errc() || ptr != word.data() + word.size() || word.empty() || !std::isfinite(v))
      fail(std::string(field) + ": '" + std::string(word.substr(0, 40)) + "' is not a finite number");
    return v;
  }

  // "(x,y,z)" with optional blanks inside.
  std::vector<double> parseVector(std::string_view s, const char* field) const {
    s = trim(s);
    if (s.size() < 2 || s.front() != '(' || s.back() != ')')
      fail(std::string(field) + ": expected a vector like (x,y,z), got '" + std::string(s.substr(0, 40)) + "'");
    s = s.substr(1, s.size() - 2);
    std::vector<double> v;
    while (true) {
      const std::size_t comma = s.find(',');
      v.push_back(parseDouble(s.substr(0, comma), field));
      if (v.size() > kMaxDimension) fail(std::string(field) + ": vector too long");
      if (comma == std::string_view::npos) break;
      s.remove_prefix(comma + 1);
    }
    return v;
  }

  // Splits "(a,b,c) none (d, e, f)" into vectors and "none" tokens.
  std::vector<std::string_view> splitVectors(std::string_view s, const char* field) const {
    std::vector<std::string_view> items;
    std::size_t i = 0;
    while (i < s.size()) {
      while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
      if (i >= s.size()) break;
      if (s[i] == '(') {
        const std::size_t close = s.find(')', i);
        if (close == std::string_view::npos) fail(std::string(field) + ": unbalanced parenthesis");
        items.push_back(s.substr(i, close - i + 1));
        i = close + 1;
      } else {
        const std::size_t start = i;
        while (i < s.size() && !std::isspace(static_cast<unsigned char>(s[i]))) ++i;
        items.push_back(s.substr(start, i - start));
      }
      if (items.size() > kMaxDimension) fail(std::string(field) + ": too many entries");
    }
    return items;
  }

  void field(const std::string& name, std::string_view value);
  void setSpace(std::string_view value);
  void dataFile(std::string_view value);

  std::string_view text_;
  const std::string& file_;
  int line_ = 0;
  NrrdHeader h_;
  std::set<std::string> seen_;  // the canonical names of the fields read so far
  bool listFollows_ = false;
  std::string pendingDirectionsText_;
};

void HeaderParser::setSpace(std::string_view value) {
  struct Space {
    const char* names[2];
    const char* canonical;
    int dim;
  };
  static const Space spaces[] = {
      {{"right-anterior-superior", "ras"}, "right-anterior-superior", 3},
      {{"left-anterior-superior", "las"}, "left-anterior-superior", 3},
      {{"left-posterior-superior", "lps"}, "left-posterior-superior", 3},
      {{"right-anterior-superior-time", "rast"}, "right-anterior-superior-time", 4},
      {{"left-anterior-superior-time", "last"}, "left-anterior-superior-time", 4},
      {{"left-posterior-superior-time", "lpst"}, "left-posterior-superior-time", 4},
      {{"scanner-xyz", "scanner-xyz"}, "scanner-xyz", 3},
      {{"scanner-xyz-time", "scanner-xyz-time"}, "scanner-xyz-time", 4},
      {{"3d-right-handed", "3d-right-handed"}, "3D-right-handed", 3},
      {{"3d-left-handed", "3d-left-handed"}, "3D-left-handed", 3},
      {{"3d-right-handed-time", "3d-right-handed-time"}, "3D-right-handed-time", 4},
      {{"3d-left-handed-time", "3d-left-handed-time"}, "3D-left-handed-time", 4},
  };
  const std::string l = lower(trim(value));
  for (const Space& s : spaces)
    if (l == s.names[0] || l == s.names[1]) {
      h_.space = s.canonical;
      h_.spaceDimension = s.dim;
      return;
    }
  fail("unknown space '" + std::string(trim(value).substr(0, 60)) + "'");
}

}  // namespace

// Validates a printf-style "%d" name pattern without ever handing it to printf.
bool patternHasOneIntConversion(std::string_view fmt) {
  int conversions = 0;
  for (std::size_t i = 0; i < fmt.size(); ++i) {
    if (fmt[i] != '%') continue;
    if (i + 1 < fmt.size() && fmt[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < fmt.size() && (std::isdigit(static_cast<unsigned char>(fmt[j])))) ++j;
    if (j >= fmt.size() || (fmt[j] != 'd' && fmt[j] != 'i' && fmt[j] != 'u')) return false;
    if (j - i - 1 > 3) return false;  // width above 999 makes no file name
    ++conversions;
    i = j;
  }
  return conversions == 1;
}

std::string formatPattern(std::string_view fmt, int64_t n) {
  std::string out;
  for (std::size_t i = 0; i < fmt.size(); ++i) {
    if (fmt[i] != '%') {
      out += fmt[i];
      continue;
    }
    if (fmt[i + 1] == '%') {
      out += '%';
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    const bool zeroPad = fmt[j] == '0';
    int width = 0;
    while (std::isdigit(static_cast<unsigned char>(fmt[j]))) width = width * 10 + (fmt[j++] - '0');
    std::string digits = std::to_string(n < 0 ? -n : n);
    const std::size_t signWidth = n < 0 ? 1 : 0;
    if (static_cast<std::size_t>(width) > digits.size() + signWidth) {
      const std::size_t pad = width - digits.size() - signWidth;
      if (zeroPad) digits.insert(0, pad, '0');
      else out.append(pad, ' ');
    }
    if (n < 0) out += '-';
    out += digits;
    i = j;
  }
  return out;
}

namespace {

void HeaderParser::dataFile(std::string_view value) {
  const auto words = splitWords(value);
  if (words.empty()) fail("data file: empty");
  if (lower(words[0]) == "list") {
    if (words.size() > 2) fail("data file: LIST takes at most a subdimension");
    if (words.size() == 2) h_.dataFileSubdim = static_cast<int>(std::clamp<int64_t>(parseInt(words[1], "data file"), -1, 99));
    listFollows_ = true;
    return;
  }
  if ((words.size() == 4 || words.size() == 5) && words[0].find('%') != std::string_view::npos) {
    if (!patternHasOneIntConversion(words[0]))
      fail("data file: '" + std::string(words[0].substr(0, 60)) + "' needs exactly one %d conversion");
    const int64_t first = parseInt(words[1], "data file"), last = parseInt(words[2], "data file");
    const int64_t step = parseInt(words[3], "data file");
    if (step == 0) fail("data file: step is 0");
    constexpr int64_t kLimit = int64_t{1} << 40;
    if (first < -kLimit || first > kLimit || last < -kLimit || last > kLimit || step < -kLimit || step > kLimit)
      fail("data file: index range too large");
    if (last != first && ((last > first) != (step > 0)))
      fail("data file: step " + std::to_string(step) + " does not lead from " + std::to_string(first) + " to " +
           std::to_string(last));
    const int64_t count = (last - first) / step + 1;
    if (count > kMaxDataFiles) fail("data file: " + std::to_string(count) + " files is too many");
    if (words.size() == 5) h_.dataFileSubdim = static_cast<int>(std::clamp<int64_t>(parseInt(words[4], "data file"), -1, 99));
    for (int64_t k = 0; k < count; ++k) h_.dataFiles.push_back(formatPattern(words[0], first + k * step));
    return;
  }
  // A single file name; may contain spaces.
  h_.dataFiles.emplace_back(trim(value));
}

void HeaderParser::field(const std::string& rawName, std::string_view value) {
  std::string name = lower(rawName);
  // Teem accepts these spellings without the blank.
  static const std::pair<const char*, const char*> aliases[] = {
      {"datafile", "data file"}, {"lineskip", "line skip"}, {"byteskip", "byte skip"},
      {"centerings", "centers"}, {"axismins", "axis mins"}, {"axismaxs", "axis maxs"},
      {"oldmin", "old min"},     {"oldmax", "old max"},     {"blocksize", "block size"}};
  for (const auto& [alias, canonical] : aliases)
    if (name == alias) name = canonical;
  if (!seen_.insert(name).second) fail("field '" + name + "' appears twice");

  if (name == "dimension") {
    const int64_t d = parseInt(value, "dimension");
    if (d < 1 || d > kMaxDimension) fail("dimension " + std::to_string(d) + " is outside 1.." + std::to_string(kMaxDimension));
    h_.dimension = static_cast<int>(d);
  } else if (name == "type") {
    const auto t = parseNrrdType(lower(trim(value)));
    if (!t) fail("unknown type '" + std::string(trim(value).substr(0, 40)) + "'");
    h_.type = *t;
  } else if (name == "sizes") {
    for (std::string_view w : splitWords(value)) {
      const int64_t n = parseInt(w, "sizes");
      if (n <= 0) fail("sizes: " + std::to_string(n) + " is not positive");
      h_.sizes.push_back(n);
      if (h_.sizes.size() > kMaxDimension) fail("sizes: too many entries");
    }
  } else if (name == "encoding") {
    const std::string e = lower(trim(value));
    if (e == "raw") h_.encoding = NrrdEncoding::Raw;
    else if (e == "gzip" || e == "gz") h_.encoding = NrrdEncoding::Gzip;
    else if (e == "ascii" || e == "text" || e == "txt") h_.encoding = NrrdEncoding::Ascii;
    else fail("encoding '" + std::string(trim(value).substr(0, 40)) + "' is not supported (raw, gzip, ascii)");
  } else if (name == "endian") {
    const std::string e = lower(trim(value));
    if (e == "little") h_.bigEndian = false;
    else if (e == "big") h_.bigEndian = true;
    else fail("endian must be little or big, not '" + std::string(trim(value).substr(0, 40)) + "'");
  } else if (name == "spacings") {
    for (std::string_view w : splitWords(value)) {
      h_.spacings.push_back(parseDouble(w, "spacings"));
      if (h_.spacings.size() > kMaxDimension) fail("spacings: too many entries");
    }
  } else if (name == "space") {
    if (seen_.count("space dimension")) fail("both space and space dimension given");
    setSpace(value);
  } else if (name == "space dimension") {
    if (seen_.count("space")) fail("both space and space dimension given");
    const int64_t d = parseInt(value, "space dimension");
    if (d < 1 || d > kMaxDimension) fail("space dimension out of range");
    h_.spaceDimension = static_cast<int>(d);
  } else if (name == "space directions") {
    pendingDirectionsText_ = std::string(value);
  } else if (name == "space origin") {
    const auto v = parseVector(value, "space origin");
    if (v.size() != 3) fail("space origin: need 3 components, got " + std::to_string(v.size()));
    h_.spaceOrigin = Vec3{v[0], v[1], v[2]};
  } else if (name == "data file") {
    dataFile(value);
  } else if (name == "line skip") {
    h_.lineSkip = parseInt(value, "line skip");
    if (h_.lineSkip < 0) fail("line skip is negative");
  } else if (name == "byte skip") {
    h_.byteSkip = parseInt(value, "byte skip");
    if (h_.byteSkip < -1) fail("byte skip must be -1 or more");
  } else if (name == "sample units") {
    h_.sampleUnits = std::string(trim(value));
    if (h_.sampleUnits.size() >= 2 && h_.sampleUnits.front() == '"' && h_.sampleUnits.back() == '"')
      h_.sampleUnits = h_.sampleUnits.substr(1, h_.sampleUnits.size() - 2);
  } else if (name == "content" || name == "kinds" || name == "centers" || name == "labels" ||
             name == "units" || name == "space units" || name == "thicknesses" || name == "axis mins" ||
             name == "axis maxs" || name == "min" || name == "max" || name == "old min" ||
             name == "old max" || name == "number" || name == "measurement frame" ||
             name == "block size") {
    // Descriptive fields that do not change how samples are placed.
  } else {
    h_.warnings.push_back("ignoring unknown field '" + std::string(rawName.substr(0, 60)) + "'");
  }
}

NrrdHeader HeaderParser::parse() {
  std::size_t pos = 0;
  bool first = true;
  while (pos < text_.size()) {
    std::size_t eol = text_.find('\n', pos);
    const bool lastLine = eol == std::string_view::npos;
    std::string_view raw = text_.substr(pos, lastLine ? std::string_view::npos : eol - pos);
    pos = lastLine ? text_.size() : eol + 1;
    ++line_;
    if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
    if (first) {
      first = false;
      if (raw.size() != 8 || raw.substr(0, 7) != "NRRD000" || raw[7] < '1' || raw[7] > '9')
        fail("not a NRRD file (the first line must be NRRD0001..NRRD0005)");
      h_.version = raw[7] - '0';
      continue;
    }
    if (raw.empty()) {
      h_.sawBlankLine = true;
      h_.dataOffset = pos;
      break;
    }
    if (listFollows_) {  // `data file: LIST`: every later header line names a file
      if (static_cast<int64_t>(h_.dataFiles.size()) >= kMaxDataFiles) fail("data file: too many files");
      h_.dataFiles.emplace_back(raw);
      continue;
    }
    if (raw.front() == '#') continue;
    const std::size_t colon = raw.find(':');
    if (colon == std::string_view::npos || colon == 0) fail("expected 'field: value' or 'key:=value'");
    if (colon + 1 < raw.size() && raw[colon + 1] == '=') {
      h_.keyValues[std::string(raw.substr(0, colon))] = std::string(raw.substr(colon + 2));
      continue;
    }
    field(std::string(raw.substr(0, colon)), raw.substr(colon + 1));
  }
  if (first) fail("empty file");
  line_ = 0;
  if (!h_.dimension) fail("missing required field 'dimension'");
  if (!seen_.count("type")) fail("missing required field 'type'");
  if (!seen_.count("encoding")) fail("missing required field 'encoding'");
  if (h_.sizes.empty()) fail("missing required field 'sizes'");
  if (static_cast<int>(h_.sizes.size()) != h_.dimension)
    fail("sizes has " + std::to_string(h_.sizes.size()) + " entries, dimension is " + std::to_string(h_.dimension));
  if (!h_.spacings.empty() && static_cast<int>(h_.spacings.size()) != h_.dimension)
    fail("spacings has " + std::to_string(h_.spacings.size()) + " entries, dimension is " + std::to_string(h_.dimension));
  if (listFollows_ && h_.dataFiles.empty()) fail("data file: LIST names no files");
  if (!pendingDirectionsText_.empty()) {
    if (h_.spaceDimension == 0) fail("space directions without a space or space dimension field");
    for (std::string_view item : splitVectors(pendingDirectionsText_, "space directions")) {
      if (lower(item) == "none") {
        h_.spaceDirections.push_back(std::nullopt);
        continue;
      }
      const auto v = parseVector(item, "space directions");
      if (static_cast<int>(v.size()) != h_.spaceDimension)
        fail("space directions: vector of " + std::to_string(v.size()) + " components in a " +
             std::to_string(h_.spaceDimension) + "-D space");
      if (v.size() != 3) fail("space directions: only 3-D spaces are supported");
      h_.spaceDirections.push_back(Vec3{v[0], v[1], v[2]});
    }
    if (static_cast<int>(h_.spaceDirections.size()) != h_.dimension)
      fail("space directions has " + std::to_string(h_.spaceDirections.size()) + " entries, dimension is " +
           std::to_string(h_.dimension));
  }
  if (h_.spaceOrigin && h_.spaceDimension != 0 && h_.spaceDimension != 3)
    fail("space origin: only 3-D spaces are supported");
  if (h_.byteSkip == -1 && h_.encoding != NrrdEncoding::Raw) fail("byte skip -1 needs raw encoding");
  if (!h_.bigEndian && nrrdTypeSize(h_.type) > 1 && h_.encoding != NrrdEncoding::Ascii) {
    h_.warnings.push_back("no endian field for a multi-byte type; assuming little");
  }
  return h_;
}

// Rows of the map from the file's space into our LPS world (a diagonal sign matrix).
Vec3 lpsSignsOf(const std::string& space) {
  if (space.rfind("right-anterior-superior", 0) == 0) return {-1, -1, 1};
  if (space.rfind("left-anterior-superior", 0) == 0) return {1, -1, 1};
  // A left-handed frame becomes right-handed by mirroring its third axis.
  if (space.rfind("3D-left-handed", 0) == 0) return {1, 1, -1};
  return {1, 1, 1};  // LPS, scanner-xyz, 3D-right-handed, or no space
}

}  // namespace

NrrdHeader parseNrrdHeader(std::string_view text, const std::string& file) {
  return HeaderParser(text, file).parse();
}

NrrdGeometry nrrdGeometry(NrrdHeader& h, const std::string& file) {
  NrrdGeometry g;
  if (h.dimension > 3) {
    // Leading or trailing axes of size 1 (a "scalar" axis, one time step) carry no samples.
    int nonUnit = 0;
    for (int64_t s : h.sizes) nonUnit += s > 1;
    if (nonUnit > 3)
      throw Error(file, "a " + std::to_string(h.dimension) + "-D array is not a scalar volume");
  }
  std::vector<int> axes;  // the file axes that become x, y, z
  for (int a = 0; a < h.dimension; ++a)
    if (h.dimension <= 3 || h.sizes[a] > 1) axes.push_back(a);
  while (axes.size() > 3) axes.pop_back();
  for (std::size_t k = 0; k < axes.size(); ++k) g.dims[k] = h.sizes[axes[k]];
  checkedVoxelCount(g.dims, nrrdTypeSize(h.type), file);

  if (h.spaceOrigin && !isFinite(*h.spaceOrigin)) throw Error(file, "space origin is not finite");
  const Vec3 signs = lpsSignsOf(h.space);
  const Mat3 lpsFromSpace = Mat3::diagonal(signs);
  bool anyDirection = false;
  for (const auto& d : h.spaceDirections) anyDirection |= d.has_value();
  if (anyDirection) {
    if (!h.spacings.empty()) {
      bool allNan = true;
      for (double s : h.spacings) allNan &= std::isnan(s);
      if (!allNan) h.warnings.push_back("both spacings and space directions given; using space directions");
    }
    Vec3 cols[3];
    for (std::size_t k = 0; k < axes.size(); ++k) {
      const auto& d = h.spaceDirections[axes[k]];
      if (!d) throw Error(file, "space directions: spatial axis " + std::to_string(axes[k]) + " is 'none'");
      const double len = length(*d);
      if (!(len > 0) || !std::isfinite(len))
        throw Error(file, "space directions: axis " + std::to_string(axes[k]) + " has zero length");
      g.spacing[static_cast<int>(k)] = len;
      cols[k] = lpsFromSpace * (*d / len);
    }
    if (axes.size() < 3) {  // a 2-D image (or line) in 3-D space: complete a right-handed frame
      if (axes.size() == 1) cols[1] = normalize(cross(cols[0], std::abs(cols[0].z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0}));
      cols[2] = normalize(cross(cols[0], cols[1]));
    }
    g.direction = Mat3::fromColumns(cols[0], cols[1], cols[2]);
    if (std::abs(g.direction.determinant()) < 1e-6)
      throw Error(file, "space directions are linearly dependent");
    if (h.spaceOrigin) g.origin = lpsFromSpace * *h.spaceOrigin;
    else h.warnings.push_back("space directions without a space origin; origin is 0");
  } else {
    Vec3 signsOfSpacing{1, 1, 1};
    for (std::size_t k = 0; k < axes.size() && !h.spacings.empty(); ++k) {
      double s = h.spacings[axes[k]];
      if (std::isnan(s)) {
        h.warnings.push_back("spacing of axis " + std::to_string(axes[k]) + " is nan; using 1");
        s = 1;
      }
      if (s == 0) throw Error(file, "spacings: axis " + std::to_string(axes[k]) + " has spacing 0");
      if (s < 0) signsOfSpacing[static_cast<int>(k)] = -1;  // a negative spacing flips the axis
      g.spacing[static_cast<int>(k)] = std::abs(s);
    }
    g.direction = Mat3::diagonal(signsOfSpacing);
    if (h.spaceOrigin) g.origin = lpsFromSpace * *h.spaceOrigin;
    h.warnings.push_back(std::string("no space directions: direction is the identity and the origin ") +
                         (h.spaceOrigin ? "the space origin" : "0"));
  }
  return g;
}

std::vector<std::string> nrrdDataFilePaths(const NrrdHeader& header, const std::string& dir) {
  std::vector<std::string> paths;
  for (const std::string& name : header.dataFiles) {
    const fs::path p(name);
    paths.push_back(p.is_absolute() || dir.empty() ? p.string() : (fs::path(dir) / p).string());
  }
  return paths;
}

namespace {

const char* nrrdTypeName(NrrdType t) {
  switch (t) {
    case NrrdType::Int8: return "int8";
    case NrrdType::UInt8: return "uint8";
    case NrrdType::Int16: return "int16";
    case NrrdType::UInt16: return "uint16";
    case NrrdType::Int32: return "int32";
    case NrrdType::UInt32: return "uint32";
    case NrrdType::Int64: return "int64";
    case NrrdType::UInt64: return "uint64";
    case NrrdType::Float: return "float";
    case NrrdType::Double: return "double";
  }
  return "float";
}

constexpr std::size_t kMaxHeaderBytes = std::size_t{64} << 20;

// Reads the header text: through the first blank line, or the whole file when it has none.
std::string readHeaderText(const std::string& path) {
  requireRegularFile(path);  // before opening: a FIFO would block the open
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, std::string("cannot open: ") + std::strerror(errno));
  std::string text;
  char buffer[1 << 16];
  std::size_t searchFrom = 0;
  while (in) {
    in.read(buffer, sizeof buffer);
    text.append(buffer, static_cast<std::size_t>(in.gcount()));
    // A blank line: "\n\n" or "\n\r\n".
    for (std::size_t i = searchFrom; i + 1 < text.size(); ++i) {
      if (text[i] != '\n') continue;
      if (text[i + 1] == '\n') return text.substr(0, i + 2);
      if (text[i + 1] == '\r' && i + 2 < text.size() && text[i + 2] == '\n') return text.substr(0, i + 3);
    }
    searchFrom = text.size() > 2 ? text.size() - 2 : 0;
    if (text.size() > kMaxHeaderBytes) throw Error(path, "no end of the NRRD header in the first 64 MiB");
    if (text.size() >= 8 && text.compare(0, 7, "NRRD000") != 0)
      throw Error(path, "not a NRRD file (the first line must be NRRD0001..NRRD0005)");
  }
  return text;
}

// Skips `lines` newline-terminated lines of `in`.
void skipLines(std::istream& in, int64_t lines, const std::string& path) {
  for (int64_t l = 0; l < lines; ++l) {
    in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
    if (!in) throw Error(path, "ends within the " + std::to_string(lines) + " lines of 'line skip'");
  }
}

// Parses `count` whitespace-separated values straight into the float samples: ASCII has no byte
// layout, so there is nothing to stage in a byte buffer.
void parseAscii(std::istream& in, std::size_t count, NrrdType type, float* out, const std::string& path) {
  // The values an integer type can hold: "type: short" with 99999999999999999999 is an error.
  double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
  switch (type) {
    case NrrdType::Int8: lo = -128, hi = 127; break;
    case NrrdType::UInt8: lo = 0, hi = 255; break;
    case NrrdType::Int16: lo = -32768, hi = 32767; break;
    case NrrdType::UInt16: lo = 0, hi = 65535; break;
    case NrrdType::Int32: lo = -2147483648.0, hi = 2147483647.0; break;
    case NrrdType::UInt32: lo = 0, hi = 4294967295.0; break;
    case NrrdType::Int64: lo = -0x1p63, hi = 0x1p63; break;
    case NrrdType::UInt64: lo = 0, hi = 0x1p64; break;
    case NrrdType::Float: hi = std::numeric_limits<float>::max(), lo = -hi; break;
    case NrrdType::Double: break;
  }
  std::string token;
  for (std::size_t i = 0; i < count; ++i) {
    if (!(in >> token)) throw Error(path, "truncated: ASCII data ends after " + std::to_string(i) + " of " + std::to_string(count) + " values");
    while (!token.empty() && token.back() == ',') token.pop_back();
    double v = 0;
    auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || ptr != token.data() + token.size())
      throw Error(path, "ASCII value " + std::to_string(i) + " '" + token.substr(0, 30) + "' is not a number");
    // NaN and Inf pass here; loadVolume counts them with every other format's.
    if (std::isfinite(v) && (v < lo || v > hi))
      throw Error(path, "ASCII value " + std::to_string(i) + " '" + token.substr(0, 30) + "' is out of the range of type " +
                            nrrdTypeName(type));
    out[i] = static_cast<float>(v);
  }
}

}  // namespace

NrrdHeader readNrrdHeaderFile(const std::string& path) { return parseNrrdHeader(readHeaderText(path), path); }

Volume readNrrd(const std::string& path) {
  NrrdHeader header = readNrrdHeaderFile(path);
  const NrrdGeometry geometry = nrrdGeometry(header, path);
  for (const std::string& w : header.warnings) warn(path + ": " + w);

  Volume volume;
  volume.format = "nrrd";
  volume.source = path;
  volume.sourceType = voxelTypeOf(header.type);
  volume.units = header.sampleUnits;
  volume.spacing = geometry.spacing;
  volume.origin = geometry.origin;
  volume.direction = geometry.direction;
  if (header.type == NrrdType::Int64 || header.type == NrrdType::UInt64)
    warn(path + ": 64-bit integer samples are converted to float (reported as float64)");

  struct Piece {
    std::string path;
    uint64_t offset;
  };
  std::vector<Piece> pieces;
  if (header.dataFiles.empty()) {
    if (!header.sawBlankLine) throw Error(path, "no data: the header names no data file and has no blank line before data");
    pieces.push_back({path, header.dataOffset});
  } else {
    const std::string dir = fs::path(path).parent_path().string();
    for (const std::string& p : nrrdDataFilePaths(header, dir)) pieces.push_back({p, 0});
  }
  const uint64_t count = static_cast<uint64_t>(checkedVoxelCount(geometry.dims, nrrdTypeSize(header.type), path));
  if (header.dataFileSubdim) {
    int sub = *header.dataFileSubdim;
    if (sub < 1 || sub > header.dimension) throw Error(path, "data file: subdimension out of range");
    uint64_t files = 1;
    for (int a = sub; a < header.dimension; ++a) files *= static_cast<uint64_t>(header.sizes[a]);
    if (files != pieces.size())
      throw Error(path, "data file: subdimension " + std::to_string(sub) + " needs " + std::to_string(files) +
                            " files, " + std::to_string(pieces.size()) + " are named");
  }
  else if (pieces.size() > 1) {
    // No subdimension given: the files must hold whole slabs of the slowest axes.
    uint64_t files = 1;
    int sub = header.dimension;
    while (sub > 0 && files < pieces.size()) files *= static_cast<uint64_t>(header.sizes[--sub]);
    if (files != pieces.size())
      throw Error(path, std::to_string(pieces.size()) + " data files do not hold whole slices of the " +
                            std::to_string(header.dimension) + "-D array (sizes disagree with the data files)");
  }
  const uint64_t perPiece = count / pieces.size();
  const std::size_t typeSize = nrrdTypeSize(header.type);
  const bool bigEndian = header.bigEndian.value_or(false);

  // Every data file is a regular file holding enough bytes for its share, checked before the
  // samples are allocated: a 1 KB header claiming 800^3 voxels fails here, in microseconds.
  std::vector<uint64_t> sizes;
  const DataEncoding encoding = header.encoding == NrrdEncoding::Raw    ? DataEncoding::Raw
                                : header.encoding == NrrdEncoding::Gzip ? DataEncoding::Deflate
                                                                        : DataEncoding::Ascii;
  for (const Piece& piece : pieces) {
    const uint64_t size = requireRegularFile(piece.path, piece.path == path ? std::string() : path);
    const uint64_t skipped = piece.offset + (header.byteSkip > 0 ? static_cast<uint64_t>(header.byteSkip) : 0);
    checkDataFits(piece.path, size > skipped ? size - skipped : 0,
                  encoding == DataEncoding::Ascii ? perPiece : perPiece * typeSize, encoding,
                  piece.path == path ? std::string() : path);
    sizes.push_back(size);
  }
  // Every sample is written below (raw and gzip decode in parallel, each page first touched by
  // the thread that fills it; ASCII parses every value or fails).
  volume.allocateUninitialized(geometry.dims, path);

  UninitializedArray<unsigned char> bytes;
  for (std::size_t p = 0; p < pieces.size(); ++p) {
    const Piece& piece = pieces[p];
    const std::string& name = piece.path;
    std::ifstream in(name, std::ios::binary);
    if (!in) throw Error(name, std::string("cannot open: ") + std::strerror(errno));
    const uint64_t size = sizes[p];
    in.seekg(static_cast<std::streamoff>(piece.offset));
    skipLines(in, header.lineSkip, name);
    float* samples = volume.samples.data() + p * perPiece;
    switch (header.encoding) {
      case NrrdEncoding::Raw: {
        const uint64_t dataBytes = perPiece * typeSize;
        uint64_t start = static_cast<uint64_t>(in.tellg());
        if (header.byteSkip == -1) {
          if (size < dataBytes + start)
            throw Error(name, "truncated: holds " + std::to_string(size - std::min(size, start)) + " bytes, needs " + std::to_string(dataBytes));
          start = size - dataBytes;
        } else {
          start += static_cast<uint64_t>(header.byteSkip);
        }
        if (start > size || size - start < dataBytes)
          throw Error(name, "truncated: " + std::to_string(size > start ? size - start : 0) + " bytes of data, the header needs " +
                                std::to_string(dataBytes) + " (" + std::to_string(perPiece) + " samples of " +
                                std::to_string(typeSize) + " bytes)");
        if (size - start > dataBytes && header.byteSkip != -1)
          warn(name + ": " + std::to_string(size - start - dataBytes) + " bytes after the data are ignored");
        // Large reads straight from the file in parallel blocks, decoded as they arrive.
        const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) throw Error(name, std::string("cannot open: ") + std::strerror(errno));
        try {
          detail::readSamplesParallel(fd, start, perPiece, header.type, bigEndian, samples, name);
        } catch (...) {
          ::close(fd);
          throw;
        }
        ::close(fd);
        break;
      }
      case NrrdEncoding::Gzip:
        bytes = UninitializedArray<unsigned char>(perPiece * typeSize, "decompressed data of " + name);
        if (!inflateBounded(in, static_cast<uint64_t>(std::max<int64_t>(header.byteSkip, 0)), bytes.data(), bytes.size(), name))
          warn(name + ": compressed data after the declared samples is ignored");
        detail::decodeSamplesParallel(bytes.data(), perPiece, header.type, bigEndian, samples);
        break;
      case NrrdEncoding::Ascii:
        if (header.byteSkip > 0) in.ignore(header.byteSkip);
        parseAscii(in, static_cast<std::size_t>(perPiece), header.type, samples, name);
        break;
    }
  }
  return volume;
}

namespace {

// The narrowest honest type for writing: the source type when every sample is exactly one of its
// values, else float.
NrrdType writeTypeFor(const Volume& v) {
  auto fits = [&](double lo, double hi) {
    for (float s : v.values())
      if (!(s >= lo && s <= hi) || s != std::nearbyint(s)) return false;
    return true;
  };
  switch (v.sourceType) {
    case VoxelType::UInt8: return fits(0, 255) ? NrrdType::UInt8 : NrrdType::Float;
    case VoxelType::Int8: return fits(-128, 127) ? NrrdType::Int8 : NrrdType::Float;
    case VoxelType::UInt16: return fits(0, 65535) ? NrrdType::UInt16 : NrrdType::Float;
    case VoxelType::Int16: return fits(-32768, 32767) ? NrrdType::Int16 : NrrdType::Float;
    case VoxelType::UInt32: return fits(0, 4294967295.0) ? NrrdType::UInt32 : NrrdType::Float;
    case VoxelType::Int32: return fits(-2147483648.0, 2147483647.0) ? NrrdType::Int32 : NrrdType::Float;
    default: return NrrdType::Float;
  }
}

template <typename T>
void encodeAs(std::span<const float> in, std::vector<unsigned char>& out) {
  out.resize(in.size() * sizeof(T));
  for (std::size_t i = 0; i < in.size(); ++i) {
    const T v = static_cast<T>(in[i]);
    std::memcpy(out.data() + i * sizeof(T), &v, sizeof(T));
  }
}

std::vector<unsigned char> encodeSamples(const Volume& v, NrrdType type) {
  std::vector<unsigned char> out;
  switch (type) {
    case NrrdType::Int8: encodeAs<int8_t>(v.values(), out); break;
    case NrrdType::UInt8: encodeAs<uint8_t>(v.values(), out); break;
    case NrrdType::Int16: encodeAs<int16_t>(v.values(), out); break;
    case NrrdType::UInt16: encodeAs<uint16_t>(v.values(), out); break;
    case NrrdType::Int32: encodeAs<int32_t>(v.values(), out); break;
    case NrrdType::UInt32: encodeAs<uint32_t>(v.values(), out); break;
    default: encodeAs<float>(v.values(), out); break;
  }
  return out;
}

std::string vectorText(const Vec3& v) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "(%.17g,%.17g,%.17g)", v.x, v.y, v.z);
  return buf;
}

void writeBytes(std::ostream& out, const std::vector<unsigned char>& bytes, bool gzip, const std::string& path) {
  if (!gzip) {
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return;
  }
  z_stream zs{};
  // windowBits 15 + 16: a gzip wrapper, as NRRD's "gzip" encoding expects.
  if (deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    throw Error(path, "zlib initialisation failed");
  std::unique_ptr<z_stream, int (*)(z_stream*)> guard(&zs, deflateEnd);
  std::vector<unsigned char> buffer(1 << 16);
  std::size_t offset = 0;
  int rc = Z_OK;
  do {
    const std::size_t chunk = std::min<std::size_t>(bytes.size() - offset, 1u << 30);
    zs.next_in = const_cast<unsigned char*>(bytes.data() + offset);
    zs.avail_in = static_cast<uInt>(chunk);
    offset += chunk;
    const int flush = offset == bytes.size() ? Z_FINISH : Z_NO_FLUSH;
    do {
      zs.next_out = buffer.data();
      zs.avail_out = static_cast<uInt>(buffer.size());
      rc = deflate(&zs, flush);
      if (rc == Z_STREAM_ERROR) throw Error(path, "zlib compression failed");
      out.write(reinterpret_cast<const char*>(buffer.data()), static_cast<std::streamsize>(buffer.size() - zs.avail_out));
    } while (zs.avail_out == 0);
  } while (rc != Z_STREAM_END);
}

}  // namespace

void writeNrrd(const Volume& volume, const std::string& path, bool gzip) {
  // Checked here rather than by each command, so no caller can write an attached NRRD under a
  // name that readers will not take for NRRD.
  const fs::path extension = fs::path(path).extension();
  if (extension != ".nrrd" && extension != ".nhdr")
    throw Error(path, "output must be a .nrrd or .nhdr file");
  volume.validate();
  const bool detached = extension == ".nhdr";
  const NrrdType type = writeTypeFor(volume);
  std::ostringstream header;
  header << "NRRD0004\n"
         << "# Complete NRRD file format specification at:\n"
         << "# http://teem.sourceforge.net/nrrd/format.html\n"
         << "# written by isospline from " << (volume.source.empty() ? "a volume" : volume.source) << "\n"
         << "type: " << nrrdTypeName(type) << "\n"
         << "dimension: 3\n"
         << "space: left-posterior-superior\n"
         << "sizes: " << volume.dims[0] << ' ' << volume.dims[1] << ' ' << volume.dims[2] << "\n"
         << "space directions:";
  for (int a = 0; a < 3; ++a) header << ' ' << vectorText(volume.direction.column(a) * volume.spacing[a]);
  header << "\nkinds: domain domain domain\n"
         << "endian: " << (std::endian::native == std::endian::big ? "big" : "little") << "\n"
         << "encoding: " << (gzip ? "gzip" : "raw") << "\n"
         << "space origin: " << vectorText(volume.origin) << "\n";
  if (!volume.units.empty() && volume.units.find('"') == std::string::npos &&
      volume.units.find('\n') == std::string::npos)
    header << "sample units: \"" << volume.units << "\"\n";
  const std::vector<unsigned char> bytes = encodeSamples(volume, type);
  std::string dataPath;
  if (detached) {
    const std::string dataName = fs::path(path).stem().string() + (gzip ? ".raw.gz" : ".raw");
    header << "data file: " << dataName << "\n";
    dataPath = (fs::path(path).parent_path() / dataName).string();
  } else {
    header << "\n";
  }

  // Both files through temporaries renamed over the targets when complete (core/atomic_file.h):
  // the data first, so a header never names data that is not all there.
  if (detached) writeFileAtomically(dataPath, [&](std::ostream& data) { writeBytes(data, bytes, gzip, dataPath); });
  writeFileAtomically(path, [&](std::ostream& out) {
    out << header.str();
    if (!detached) writeBytes(out, bytes, gzip, path);
  });
}

}  // namespace isospline
