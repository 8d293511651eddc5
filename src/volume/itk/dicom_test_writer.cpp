// Test support (itk_reader.h): writes DICOM slices through ITK's GDCMImageIO, and through GDCM
// itself for the implicit-VR ACR-NEMA form, so tests can generate the cases they need.
#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <itkGDCMImageIO.h>
#include <itkImage.h>
#include <itkImageFileWriter.h>
#include <itkMetaDataObject.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "isospline/core/error.h"
#include "isospline/volume/itk/itk_reader.h"

namespace isospline {

namespace {

using SliceImage = itk::Image<int16_t, 3>;

std::string readAll(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

uint32_t littleEndian(const std::string& b, std::size_t at, int bytes) {
  uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[at + i]);
  return v;
}

// Byte offset just past the explicit-VR little-endian group 0002 (preamble + "DICM" + meta).
// (0002,0000) UL is its first element and gives the length of the rest of the group.
std::size_t endOfMetaHeader(const std::string& b, const std::string& file) {
  if (b.size() < 144 || b.compare(128, 4, "DICM") != 0 || littleEndian(b, 132, 2) != 0x0002 ||
      littleEndian(b, 134, 2) != 0x0000 || b.compare(136, 2, "UL") != 0)
    throw Error(file, "no DICOM meta header with a group length");
  return 144 + littleEndian(b, 140, 4);
}

void writeWithItk(const std::string& file, const DicomTestSlice& s, DicomTestEncoding encoding) {
  auto image = SliceImage::New();
  SliceImage::SizeType size;
  size[0] = static_cast<itk::SizeValueType>(s.nx);
  size[1] = static_cast<itk::SizeValueType>(s.ny);
  size[2] = 1;
  image->SetRegions(SliceImage::RegionType(size));
  image->Allocate();
  std::memcpy(image->GetBufferPointer(), s.pixels.data(), s.pixels.size() * sizeof(int16_t));
  SliceImage::PointType origin;
  SliceImage::SpacingType spacing;
  for (int a = 0; a < 3; ++a) origin[a] = s.position[a];
  spacing[0] = spacing[1] = s.pixelSpacing;
  spacing[2] = 1.0;
  image->SetOrigin(origin);
  image->SetSpacing(spacing);

  auto io = itk::GDCMImageIO::New();
  io->KeepOriginalUIDOn();
  // ImageFileWriter hands the image's dictionary to the IO, replacing the IO's own.
  auto& dict = image->GetMetaDataDictionary();
  const std::string root = "1.2.826.0.1.3680043.2.1125.99.";
  auto set = [&dict](const char* tag, const std::string& value) { itk::EncapsulateMetaData<std::string>(dict, tag, value); };
  set("0008|0060", "CT");
  set("0028|0004", "MONOCHROME2");  // else GDCM warns, rewriting the slice, that it is missing
  set("0008|0016", "1.2.840.10008.5.1.4.1.1.2");  // CT Image Storage
  set("0020|000d", root + "1");
  set("0020|000e", s.seriesUid);
  set("0008|0018", s.seriesUid + "." + std::to_string(s.instanceNumber));
  set("0020|0052", root + "2");
  set("0020|0013", std::to_string(s.instanceNumber));
  std::ostringstream ipp;
  ipp.precision(17);
  ipp << s.position.x << '\\' << s.position.y << '\\' << s.position.z;
  set("0020|0032", ipp.str());
  set("0020|0037", "1\\0\\0\\0\\1\\0");
  std::ostringstream ps;
  ps.precision(17);
  ps << s.pixelSpacing << '\\' << s.pixelSpacing;
  set("0028|0030", ps.str());
  if (encoding == DicomTestEncoding::JpegLossless || encoding == DicomTestEncoding::Jpeg2000Lossless) {
    io->SetUseCompression(true);
    io->SetCompressionType(encoding == DicomTestEncoding::JpegLossless ? itk::GDCMImageIO::JPEG
                                                                       : itk::GDCMImageIO::JPEG2000);
  }
  auto writer = itk::ImageFileWriter<SliceImage>::New();
  writer->SetInput(image);
  writer->SetImageIO(io);
  writer->SetFileName(file);
  // The writer passes its own flag to the IO, overriding io->SetUseCompression.
  writer->SetUseCompression(io->GetUseCompression());
  writer->Update();
}

// Rewrites FILE in another transfer syntax (GDCM encodes), checking the meta header says so.
void rewriteWithTransferSyntax(const std::string& file, gdcm::TransferSyntax::TSType syntax, const char* uid) {
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read()) throw Error(file, "GDCM cannot read the slice it was given");
  gdcm::ImageChangeTransferSyntax change;
  change.SetTransferSyntax(syntax);
  change.SetInput(reader.GetImage());
  if (!change.Change()) throw Error(file, std::string("GDCM cannot change the transfer syntax to ") + uid);
  gdcm::ImageWriter writer;
  writer.SetFile(reader.GetFile());
  writer.SetImage(change.GetOutput());
  writer.SetFileName(file.c_str());
  if (!writer.Write()) throw Error(file, std::string("GDCM cannot write the slice as ") + uid);
  if (dicomTransferSyntaxForTests(file) != uid) throw Error(file, std::string("not ") + uid + " after the rewrite");
}

// Rewrites FILE as implicit VR little endian (GDCM), then drops preamble, "DICM" and group 0002:
// what an ACR-NEMA era file looks like on disk.
void rewriteAsAcrNema(const std::string& file) {
  rewriteWithTransferSyntax(file, gdcm::TransferSyntax::ImplicitVRLittleEndian, "1.2.840.10008.1.2");
  const std::string bytes = readAll(file);
  const std::string dataSet = bytes.substr(endOfMetaHeader(bytes, file));
  std::ofstream(file, std::ios::binary | std::ios::trunc).write(dataSet.data(), static_cast<std::streamsize>(dataSet.size()));
}

}  // namespace

void writeDicomSliceForTests(const std::string& file, const DicomTestSlice& slice, DicomTestEncoding encoding) {
  if (slice.pixels.size() != static_cast<std::size_t>(slice.nx) * static_cast<std::size_t>(slice.ny))
    throw Error(file, "pixel count does not match nx * ny");
  try {
    writeWithItk(file, slice, encoding);
  } catch (const itk::ExceptionObject& e) {
    throw Error(file, std::string("cannot write DICOM: ") + e.GetDescription());
  }
  if (encoding == DicomTestEncoding::AcrNema) rewriteAsAcrNema(file);
  if (encoding == DicomTestEncoding::JpegLsLossless)
    rewriteWithTransferSyntax(file, gdcm::TransferSyntax::JPEGLSLossless, "1.2.840.10008.1.2.4.80");
  if (encoding == DicomTestEncoding::RleLossless)
    rewriteWithTransferSyntax(file, gdcm::TransferSyntax::RLELossless, "1.2.840.10008.1.2.5");
}

std::string dicomTransferSyntaxForTests(const std::string& file) {
  const std::string b = readAll(file);
  if (b.size() < 132 || b.compare(128, 4, "DICM") != 0) return "";
  const std::size_t end = std::min(endOfMetaHeader(b, file), b.size());
  // Explicit VR little endian: tag (4), VR (2), then a 2-byte length, or 2 reserved bytes and a
  // 4-byte length for OB/OW/OF/SQ/UT/UN.
  for (std::size_t at = 132; at + 8 <= end;) {
    const uint32_t element = littleEndian(b, at + 2, 2);
    const std::string vr = b.substr(at + 4, 2);
    const bool longForm = vr == "OB" || vr == "OW" || vr == "OF" || vr == "SQ" || vr == "UT" || vr == "UN";
    const std::size_t header = longForm ? 12 : 8;
    const std::size_t length = longForm ? littleEndian(b, at + 8, 4) : littleEndian(b, at + 6, 2);
    if (element == 0x0010) {
      std::string uid = b.substr(at + header, length);
      while (!uid.empty() && (uid.back() == '\0' || uid.back() == ' ')) uid.pop_back();
      return uid;
    }
    at += header + length;
  }
  return "";
}

}  // namespace isospline
