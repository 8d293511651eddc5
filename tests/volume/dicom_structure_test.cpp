// The DICOM element walker (volume/dicom_structure.h) on files built element by element here,
// after PS3.5 (encodings) and PS3.10 (file meta group): well-formed files of each encoding pass
// with the structure they have, and each defect that aborted or crashed GDCM is an Error.
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/dicom_structure.h"

namespace isospline::test {
namespace {

using Bytes = std::vector<unsigned char>;
using Catch::Matchers::Contains;

void put16(Bytes& b, uint16_t v) {
  b.push_back(uint8_t(v));
  b.push_back(uint8_t(v >> 8));
}
void put32(Bytes& b, uint32_t v) {
  put16(b, uint16_t(v));
  put16(b, uint16_t(v >> 16));
}
void append(Bytes& b, const Bytes& more) { b.insert(b.end(), more.begin(), more.end()); }

// One explicit VR little endian element (PS3.5 7.1.2).
Bytes explicitElement(uint16_t group, uint16_t element, const char* vr, const Bytes& value, bool undefinedLength = false) {
  Bytes b;
  put16(b, group);
  put16(b, element);
  b.push_back(uint8_t(vr[0]));
  b.push_back(uint8_t(vr[1]));
  const std::string v(vr, 2);
  if (v == "OB" || v == "OW" || v == "SQ" || v == "UN" || v == "UT") {
    put16(b, 0);
    put32(b, undefinedLength ? 0xFFFFFFFFu : uint32_t(value.size()));
  } else {
    put16(b, uint16_t(value.size()));
  }
  append(b, value);
  return b;
}
// One implicit VR little endian element (PS3.5 7.1.3).
Bytes implicitElement(uint16_t group, uint16_t element, const Bytes& value, bool undefinedLength = false) {
  Bytes b;
  put16(b, group);
  put16(b, element);
  put32(b, undefinedLength ? 0xFFFFFFFFu : uint32_t(value.size()));
  append(b, value);
  return b;
}
Bytes tagOnly(uint16_t group, uint16_t element, uint32_t length) {
  Bytes b;
  put16(b, group);
  put16(b, element);
  put32(b, length);
  return b;
}
Bytes text(const std::string& s) {
  Bytes b(s.begin(), s.end());
  if (b.size() % 2) b.push_back(0);
  return b;
}

// Preamble, "DICM" and a meta group naming `transferSyntax`, then `dataSet`.
Bytes part10(const std::string& transferSyntax, const Bytes& dataSet) {
  Bytes b(128, 0);
  for (char c : std::string("DICM")) b.push_back(uint8_t(c));
  append(b, explicitElement(0x0002, 0x0001, "OB", {0, 1}));
  append(b, explicitElement(0x0002, 0x0010, "UI", text(transferSyntax)));
  append(b, dataSet);
  return b;
}

DicomStructure walk(const Bytes& b) { return checkDicomStructure(b.data(), b.size(), "test.dcm"); }

void requireRefused(const Bytes& b, const std::string& what) {
  try {
    walk(b);
    FAIL("accepted a file with " << what);
  } catch (const Error& e) {
    CHECK_THAT(std::string(e.what()), Contains("test.dcm"));
    CHECK_THAT(std::string(e.what()), Contains(what));
  }
}

const std::string kImplicit = "1.2.840.10008.1.2", kExplicit = "1.2.840.10008.1.2.1",
                  kJpegLossless = "1.2.840.10008.1.2.4.70";

// Implicit VR: rows, a sequence of undefined length holding one item of undefined length, then
// native pixel data of 8 bytes.
Bytes implicitDataSet() {
  Bytes item = implicitElement(0x0008, 0x1150, text("1.2.3"));
  Bytes sequence = tagOnly(0xFFFE, 0xE000, 0xFFFFFFFFu);
  append(sequence, item);
  append(sequence, tagOnly(0xFFFE, 0xE00D, 0));
  append(sequence, tagOnly(0xFFFE, 0xE0DD, 0));
  Bytes ds = implicitElement(0x0008, 0x0016, text("1.2.840.10008.5.1.4.1.1.2"));
  append(ds, implicitElement(0x0008, 0x1140, {}, true));  // Referenced Image Sequence, undefined length
  append(ds, sequence);
  append(ds, implicitElement(0x0028, 0x0010, {2, 0}));
  append(ds, implicitElement(0x7FE0, 0x0010, Bytes(8, 7)));
  return ds;
}

TEST_CASE("DICOM structure: implicit VR with nested sequences and native pixel data", "[dicom]") {
  const DicomStructure s = walk(part10(kImplicit, implicitDataSet()));
  CHECK(s.kind == DicomKind::Part10);
  CHECK(s.transferSyntax == kImplicit);
  CHECK_FALSE(s.explicitVr);
  CHECK(s.hasPixelData);
  CHECK_FALSE(s.encapsulated);
  CHECK(s.pixelDataBytes == 8);
  CHECK(s.elements == 2 + 1 + 1 + 1 + 1 + 1 + 1);  // meta 2; SOP class, sequence, item, its element, rows, pixels
}

TEST_CASE("DICOM structure: explicit VR with a defined-length SQ and encapsulated fragments", "[dicom]") {
  Bytes item = tagOnly(0xFFFE, 0xE000, 0);
  Bytes inner = explicitElement(0x0008, 0x1155, "UI", text("1.2.3.4"));
  item[4] = uint8_t(inner.size());
  append(item, inner);
  Bytes ds = explicitElement(0x0008, 0x0016, "UI", text("1.2.840.10008.5.1.4.1.1.2"));
  append(ds, explicitElement(0x0008, 0x1140, "SQ", item));
  append(ds, explicitElement(0x7FE0, 0x0010, "OB", {}, true));
  append(ds, tagOnly(0xFFFE, 0xE000, 0));        // empty basic offset table
  append(ds, tagOnly(0xFFFE, 0xE000, 6));
  append(ds, Bytes(6, 1));
  append(ds, tagOnly(0xFFFE, 0xE000, 4));
  append(ds, Bytes(4, 2));
  append(ds, tagOnly(0xFFFE, 0xE0DD, 0));
  const DicomStructure s = walk(part10(kJpegLossless, ds));
  CHECK(s.explicitVr);
  CHECK(s.encapsulated);
  CHECK(s.pixelDataBytes == 10);
}

TEST_CASE("DICOM structure: ACR-NEMA without preamble, and files that are not DICOM", "[dicom]") {
  Bytes acr = implicitElement(0x0008, 0x0016, text("1.2.840.10008.5.1.4.1.1.2"));
  append(acr, implicitElement(0x7FE0, 0x0010, Bytes(4, 0)));
  const DicomStructure s = walk(acr);
  CHECK(s.kind == DicomKind::AcrNema);
  CHECK(s.pixelDataBytes == 4);
  const std::string readme = "scanner notes: see the PACS export log\n";
  CHECK(walk(Bytes(readme.begin(), readme.end())).kind == DicomKind::NotDicom);
  CHECK(walk(Bytes{}).kind == DicomKind::NotDicom);
}

TEST_CASE("DICOM structure: each defect that aborted or crashed GDCM is an error", "[dicom]") {
  SECTION("an unknown VR in the file meta group (GDCM asserted)") {
    Bytes b = part10(kImplicit, implicitDataSet());
    b[132 + 4 + 1] = 'y';  // (0002,0001) "OB" -> "Oy"
    requireRefused(b, "unknown VR");
  }
  SECTION("an unknown VR in an explicit data set") {
    requireRefused(part10(kExplicit, explicitElement(0x0008, 0x0016, "Q?", text("1.2"))), "unknown VR");
  }
  SECTION("an item of undefined length without its delimiter (GDCM asserted)") {
    Bytes ds = implicitDataSet();
    for (std::size_t i = 0; i + 4 <= ds.size(); ++i)
      if (ds[i] == 0xFE && ds[i + 1] == 0xFF && ds[i + 2] == 0x0D && ds[i + 3] == 0xE0) {
        ds[i + 1] = 0xD5;
        break;
      }
    requireRefused(part10(kImplicit, ds), "not a valid DICOM file");
  }
  SECTION("a sequence of undefined length without its delimiter") {
    Bytes ds = implicitElement(0x0008, 0x1140, {}, true);
    append(ds, tagOnly(0xFFFE, 0xE000, 0));
    requireRefused(part10(kImplicit, ds), "no sequence delimiter");
  }
  SECTION("a value that runs past the end of the file") {
    Bytes b = part10(kImplicit, implicitDataSet());
    b.resize(b.size() - 3);
    requireRefused(b, "truncated");
  }
  SECTION("an item longer than its sequence") {
    Bytes item = tagOnly(0xFFFE, 0xE000, 64);
    append(item, Bytes(8, 0));
    requireRefused(part10(kExplicit, explicitElement(0x0008, 0x1140, "SQ", item)), "past the end of its sequence");
  }
  SECTION("sequences nested deeper than the limit") {
    Bytes inner = implicitElement(0x0008, 0x0016, text("1.2"));
    for (int depth = 0; depth < 40; ++depth) {
      Bytes item = tagOnly(0xFFFE, 0xE000, uint32_t(inner.size()));
      append(item, inner);
      inner = implicitElement(0x0008, 0x1140, item);
    }
    requireRefused(part10(kImplicit, inner), "nested more than");
  }
  SECTION("encapsulated pixel data without its sequence delimiter") {
    Bytes ds = explicitElement(0x7FE0, 0x0010, "OB", {}, true);
    append(ds, tagOnly(0xFFFE, 0xE000, 0));
    requireRefused(part10(kJpegLossless, ds), "no sequence delimiter");
  }
  SECTION("a meta group without a transfer syntax") {
    Bytes b(128, 0);
    for (char c : std::string("DICM")) b.push_back(uint8_t(c));
    append(b, explicitElement(0x0002, 0x0001, "OB", {0, 1}));
    append(b, implicitDataSet());
    requireRefused(b, "Transfer Syntax");
  }
  SECTION("a deflated data set") {
    requireRefused(part10("1.2.840.10008.1.2.1.99", Bytes(16, 0)), "deflated");
  }
}

}  // namespace
}  // namespace isospline::test
