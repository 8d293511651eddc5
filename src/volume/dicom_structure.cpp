#include "isospline/volume/dicom_structure.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cstring>

#include <fmt/format.h>

#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"

namespace isospline {

namespace {

constexpr uint64_t kUndefinedLength = 0xFFFFFFFFu;
constexpr int kMaxDepth = 32;

// Tags are (group << 16) | element.
constexpr uint32_t kItem = 0xFFFEE000u, kItemDelimiter = 0xFFFEE00Du, kSequenceDelimiter = 0xFFFEE0DDu;
constexpr uint32_t kPixelData = 0x7FE00010u;
constexpr uint32_t kTransferSyntax = 0x00020010u;

// PS3.5 section 7.1.2: these VRs have two reserved bytes and a 32-bit length in explicit VR.
bool hasLongLength(const char vr[2]) {
  static constexpr std::array<const char*, 13> kLong = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                                        "SV", "UC", "UN", "UR", "UT", "UV"};
  for (const char* v : kLong)
    if (vr[0] == v[0] && vr[1] == v[1]) return true;
  return false;
}

bool isKnownVr(const char vr[2]) {
  // PS3.5 table 6.2-1 (2023): every value representation.
  static constexpr std::array<const char*, 34> kVrs = {
      "AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD", "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV",
      "OW", "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
  for (const char* v : kVrs)
    if (vr[0] == v[0] && vr[1] == v[1]) return true;
  return false;
}

std::string tagText(uint32_t tag) { return fmt::format("({:04X},{:04X})", tag >> 16, tag & 0xFFFFu); }

// One walk over one file: a cursor and the encoding rules that apply to it.
class Walker {
 public:
  Walker(uint64_t size, const DicomByteReader& read, const std::string& file) : size_(size), read_(read), file_(file) {}

  DicomStructure walk() {
    DicomStructure s;
    uint64_t at = 0;
    char magic[4] = {};
    if (size_ >= 132 && read_(128, magic, 4) && std::memcmp(magic, "DICM", 4) == 0) {
      s.kind = DicomKind::Part10;
      at = walkMeta(132, s);
    } else if (startsWithGroup(0, 0x0002, true)) {
      s.kind = DicomKind::MetaOnly;
      at = walkMeta(0, s);
    } else if (startsWithGroup(0, 0x0008, false)) {
      s.kind = DicomKind::AcrNema;
    } else {
      return s;  // NotDicom
    }
    if (s.kind == DicomKind::AcrNema || s.transferSyntax == "1.2.840.10008.1.2") {
      explicitVr_ = false;
    } else if (s.transferSyntax == "1.2.840.10008.1.2.1.99") {
      fail(at, "a deflated data set (transfer syntax 1.2.840.10008.1.2.1.99) is not supported");
    } else {
      explicitVr_ = true;
      bigEndian_ = s.transferSyntax == "1.2.840.10008.1.2.2";
    }
    s.explicitVr = explicitVr_;
    s.bigEndian = bigEndian_;
    walkDataSet(at, size_, false, 0, &s);
    s.elements = elements_;
    return s;
  }

 private:
  [[noreturn]] void fail(uint64_t at, const std::string& what) const {
    throw Error(file_, fmt::format("not a valid DICOM file: {} (at byte {})", what, at));
  }

  void bytes(uint64_t at, void* dst, std::size_t n) const {
    if (at > size_ || n > size_ - at || !read_(at, dst, n)) fail(at, "the file ends inside an element");
  }
  uint16_t u16(uint64_t at, bool bigEndian) const {
    unsigned char b[2];
    bytes(at, b, 2);
    return bigEndian ? uint16_t(b[0] << 8 | b[1]) : uint16_t(b[1] << 8 | b[0]);
  }
  uint32_t u32(uint64_t at, bool bigEndian) const {
    unsigned char b[4];
    bytes(at, b, 4);
    return bigEndian ? uint32_t(b[0]) << 24 | uint32_t(b[1]) << 16 | uint32_t(b[2]) << 8 | b[3]
                     : uint32_t(b[3]) << 24 | uint32_t(b[2]) << 16 | uint32_t(b[1]) << 8 | b[0];
  }

  // A file without preamble is recognised by its first element: the meta group (explicit VR) or,
  // for ACR-NEMA, an identifying group 0008 element (implicit VR, a length inside the file).
  bool startsWithGroup(uint64_t at, uint16_t group, bool explicitVr) const {
    if (size_ < at + 8) return false;
    unsigned char b[8];
    if (!read_(at, b, 8)) return false;
    if (uint16_t(b[1] << 8 | b[0]) != group) return false;
    if (explicitVr) return isKnownVr(reinterpret_cast<const char*>(b + 4));
    const uint32_t length = uint32_t(b[7]) << 24 | uint32_t(b[6]) << 16 | uint32_t(b[5]) << 8 | b[4];
    return length == kUndefinedLength || length <= size_ - 8;
  }

  // The file meta group: explicit VR little endian whatever the transfer syntax (PS3.10 7.1).
  uint64_t walkMeta(uint64_t at, DicomStructure& s) {
    while (at + 4 <= size_) {
      const uint32_t tag = uint32_t(u16(at, false)) << 16 | u16(at + 2, false);
      if (tag >> 16 != 0x0002) break;
      char vr[2];
      bytes(at + 4, vr, 2);
      if (!isKnownVr(vr)) fail(at, "file meta element " + tagText(tag) + " has an unknown VR");
      uint64_t length, header;
      if (hasLongLength(vr)) {
        length = u32(at + 8, false);
        header = 12;
      } else {
        length = u16(at + 6, false);
        header = 8;
      }
      if (length == kUndefinedLength) fail(at, "file meta element " + tagText(tag) + " has an undefined length");
      if (length > size_ - at - header) fail(at, "file meta element " + tagText(tag) + " runs past the end of the file");
      if (tag == kTransferSyntax) {
        std::string uid(length, '\0');
        bytes(at + header, uid.data(), length);
        while (!uid.empty() && (uid.back() == '\0' || uid.back() == ' ')) uid.pop_back();
        s.transferSyntax = uid;
      }
      ++elements_;
      at += header + length;
    }
    if (s.transferSyntax.empty()) fail(at, "the file meta group has no Transfer Syntax UID (0002,0010)");
    return at;
  }

  // Elements from `at` up to `end` (a defined length), or up to an item delimiter when
  // `inUndefinedItem`. Returns the offset after the last element (after the delimiter).
  uint64_t walkDataSet(uint64_t at, uint64_t end, bool inUndefinedItem, int depth, DicomStructure* top) {
    if (depth > kMaxDepth) fail(at, fmt::format("sequences nested more than {} deep", kMaxDepth));
    while (at < end) {
      if (end - at < 8) fail(at, "an element header runs past the end of its parent");
      const uint32_t tag = uint32_t(u16(at, bigEndian_)) << 16 | u16(at + 2, bigEndian_);
      if (tag == kItemDelimiter) {
        if (!inUndefinedItem) fail(at, "an item delimiter outside an item of undefined length");
        if (u32(at + 4, bigEndian_) != 0) fail(at, "an item delimiter with a non-zero length");
        return at + 8;
      }
      if (tag == kItem || tag == kSequenceDelimiter) fail(at, tagText(tag) + " where a data element was expected");
      ++elements_;
      char vr[2] = {'U', 'N'};
      uint64_t length, header;
      if (explicitVr_) {
        bytes(at + 4, vr, 2);
        if (!isKnownVr(vr)) fail(at, "element " + tagText(tag) + " has an unknown VR");
        if (hasLongLength(vr)) {
          if (end - at < 12) fail(at, "an element header runs past the end of its parent");
          length = u32(at + 8, bigEndian_);
          header = 12;
        } else {
          length = u16(at + 6, bigEndian_);
          header = 8;
        }
      } else {
        length = u32(at + 4, bigEndian_);
        header = 8;
      }
      const uint64_t value = at + header;
      const bool sequence = explicitVr_ ? (vr[0] == 'S' && vr[1] == 'Q') : false;
      if (length == kUndefinedLength) {
        if (top != nullptr && tag == kPixelData) {
          if (!(explicitVr_ && (vr[0] == 'O' && (vr[1] == 'B' || vr[1] == 'W'))))
            fail(at, "Pixel Data of undefined length that is not OB or OW");
          at = walkFragments(value, end, *top);
          continue;
        }
        // SQ, or UN / implicit VR of undefined length: a sequence in implicit VR (PS3.5 6.2.2).
        const bool wasExplicit = explicitVr_;
        if (explicitVr_ && !sequence) {
          if (!(vr[0] == 'U' && vr[1] == 'N')) fail(at, "element " + tagText(tag) + " of VR " + std::string(vr, 2) + " has an undefined length");
          explicitVr_ = false;
        }
        at = walkSequence(value, end, true, depth + 1);
        explicitVr_ = wasExplicit;
        continue;
      }
      if (length > end - value) {
        if (end == size_)
          fail(at, fmt::format("truncated: element {} needs {} bytes, the file has {}", tagText(tag), value + length, size_));
        fail(at, "element " + tagText(tag) + " runs past the end of its parent");
      }
      if (top != nullptr && tag == kPixelData) {
        top->hasPixelData = true;
        top->pixelDataBytes = length;
      }
      // A defined-length sequence: SQ, or in implicit VR a value that opens with an item tag
      // (GDCM parses those as sequences by its dictionary, so they must be well formed too).
      if (sequence || (!explicitVr_ && length >= 8 && startsWithItemTag(value)))
        walkSequence(value, value + length, false, depth + 1);
      at = value + length;
    }
    if (inUndefinedItem) fail(at, "an item of undefined length has no item delimiter");
    return at;
  }

  bool startsWithItemTag(uint64_t at) const {
    return (uint32_t(u16(at, bigEndian_)) << 16 | u16(at + 2, bigEndian_)) == kItem;
  }

  // Items from `at`: up to a sequence delimiter (undefined length) or tiling [at, end).
  uint64_t walkSequence(uint64_t at, uint64_t end, bool undefinedLength, int depth) {
    if (depth > kMaxDepth) fail(at, fmt::format("sequences nested more than {} deep", kMaxDepth));
    while (undefinedLength || at < end) {
      if (end - at < 8) fail(at, undefinedLength ? "a sequence of undefined length has no sequence delimiter" : "an item header runs past the end of its sequence");
      const uint32_t tag = uint32_t(u16(at, bigEndian_)) << 16 | u16(at + 2, bigEndian_);
      const uint64_t length = u32(at + 4, bigEndian_);
      if (tag == kSequenceDelimiter) {
        if (!undefinedLength) fail(at, "a sequence delimiter in a sequence of defined length");
        if (length != 0) fail(at, "a sequence delimiter with a non-zero length");
        return at + 8;
      }
      if (tag != kItem) fail(at, tagText(tag) + " where a sequence item was expected");
      ++elements_;
      if (length == kUndefinedLength) {
        at = walkDataSet(at + 8, end, true, depth + 1, nullptr);
      } else {
        if (length > end - at - 8) fail(at, "an item runs past the end of its sequence");
        walkDataSet(at + 8, at + 8 + length, false, depth + 1, nullptr);
        at += 8 + length;
      }
    }
    return at;
  }

  // Encapsulated pixel data (PS3.5 A.4): items of defined length (the basic offset table, then
  // the fragments), closed by a sequence delimiter.
  uint64_t walkFragments(uint64_t at, uint64_t end, DicomStructure& s) {
    s.hasPixelData = true;
    s.encapsulated = true;
    while (true) {
      if (end - at < 8) fail(at, "encapsulated Pixel Data has no sequence delimiter");
      const uint32_t tag = uint32_t(u16(at, bigEndian_)) << 16 | u16(at + 2, bigEndian_);
      const uint64_t length = u32(at + 4, bigEndian_);
      if (tag == kSequenceDelimiter) return at + 8;
      if (tag != kItem) fail(at, tagText(tag) + " inside encapsulated Pixel Data");
      if (length == kUndefinedLength || length > end - at - 8) fail(at, "a Pixel Data fragment runs past the end of the file");
      s.pixelDataBytes += length;
      ++elements_;
      at += 8 + length;
    }
  }

  uint64_t size_;
  const DicomByteReader& read_;
  const std::string& file_;
  bool explicitVr_ = false, bigEndian_ = false;
  int elements_ = 0;
};

}  // namespace

DicomStructure checkDicomStructure(uint64_t size, const DicomByteReader& read, const std::string& file) {
  return Walker(size, read, file).walk();
}

DicomStructure checkDicomStructure(const unsigned char* bytes, std::size_t size, const std::string& file) {
  const DicomByteReader read = [bytes, size](uint64_t offset, void* dst, std::size_t n) {
    if (offset > size || n > size - offset) return false;
    std::memcpy(dst, bytes + offset, n);
    return true;
  };
  return checkDicomStructure(size, read, file);
}

DicomStructure checkDicomFile(const std::string& path) {
  const uint64_t size = requireRegularFile(path);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path, std::string("cannot open: ") + std::strerror(errno));
  const DicomByteReader read = [fd](uint64_t offset, void* dst, std::size_t n) {
    auto* out = static_cast<unsigned char*>(dst);
    while (n > 0) {
      const ssize_t got = ::pread(fd, out, n, static_cast<off_t>(offset));
      if (got <= 0) return false;
      out += got;
      offset += static_cast<uint64_t>(got);
      n -= static_cast<std::size_t>(got);
    }
    return true;
  };
  try {
    DicomStructure s = checkDicomStructure(size, read, path);
    ::close(fd);
    return s;
  } catch (...) {
    ::close(fd);
    throw;
  }
}

}  // namespace isospline
