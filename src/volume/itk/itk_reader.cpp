// ITK/GDCM readers: the only translation unit that includes ITK headers.
#include "isospline/volume/itk/itk_reader.h"

#include <gdcmTrace.h>
#include <itkGDCMImageIO.h>
#include <itkImage.h>
#include <itkImageFileReader.h>
#include <itkImageIOBase.h>
#include <itkImageSeriesReader.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

#include <fmt/format.h>

#include "isospline/core/error.h"
#include "isospline/volume/dicom_structure.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/metaimage_header.h"
#include "isospline/volume/nifti_header.h"
#include "isospline/volume/volume_io.h"
#include "reader_diagnostics.h"

namespace isospline {

namespace {

namespace fs = std::filesystem;
using FloatImage = itk::Image<float, 3>;

VoxelType voxelTypeOf(itk::IOComponentEnum c, const std::string& path) {
  using C = itk::IOComponentEnum;
  switch (c) {
    case C::UCHAR: return VoxelType::UInt8;
    case C::CHAR: return VoxelType::Int8;
    case C::USHORT: return VoxelType::UInt16;
    case C::SHORT: return VoxelType::Int16;
    case C::UINT: return VoxelType::UInt32;
    case C::INT: return VoxelType::Int32;
    case C::FLOAT: return VoxelType::Float32;
    case C::DOUBLE:
    case C::LONG:
    case C::ULONG:
    case C::LONGLONG:
    case C::ULONGLONG: return VoxelType::Float64;
    default: throw Error(path, "unsupported voxel component type");
  }
}

// Refuses vector/RGB pixels and images of more than 3 non-trivial dimensions, and checks the
// voxel count before ITK allocates anything.
void checkInformation(itk::ImageIOBase& io, const std::string& path) {
  if (io.GetNumberOfComponents() != 1)
    throw Error(path, "has " + std::to_string(io.GetNumberOfComponents()) + " components per voxel; only scalar volumes are supported");
  Dims dims{1, 1, 1};
  for (unsigned a = 0; a < io.GetNumberOfDimensions(); ++a) {
    const auto n = static_cast<int64_t>(io.GetDimensions(a));
    if (a < 3) dims[a] = n;
    else if (n > 1) throw Error(path, "is a " + std::to_string(io.GetNumberOfDimensions()) + "-D image (a time series?); only 3-D volumes are supported");
  }
  checkedVoxelCount(dims, io.GetComponentSize(), path);
}

Volume fromItkImage(FloatImage* image, const std::string& path) {
  Volume v;
  v.source = path;
  const auto size = image->GetLargestPossibleRegion().GetSize();
  v.dims = {static_cast<int64_t>(size[0]), static_cast<int64_t>(size[1]), static_cast<int64_t>(size[2])};
  const auto count = static_cast<std::size_t>(checkedVoxelCount(v.dims, sizeof(float), path));
  const float* buffer = image->GetBufferPointer();
  v.samples.assign(buffer, buffer + count);
  const auto spacing = image->GetSpacing();
  const auto origin = image->GetOrigin();
  const auto direction = image->GetDirection();
  for (int a = 0; a < 3; ++a) {
    v.spacing[a] = spacing[a];
    v.origin[a] = origin[a];
    for (int c = 0; c < 3; ++c) v.direction.m[a][c] = direction[a][c];
  }
  return v;
}

// `diagnostics` is the caller's scope: what ITK reports while reading is an error.
template <typename IO>
Volume readFileWithIo(const std::string& path, typename IO::Pointer io, const char* format, ReaderDiagnostics& diagnostics) {
  try {
    if (!io->CanReadFile(path.c_str())) throw Error(path, std::string("is not a readable ") + format + " file");
    io->SetFileName(path);
    io->ReadImageInformation();
    diagnostics.throwIfReported();
    checkInformation(*io, path);
    const VoxelType sourceType = voxelTypeOf(io->GetComponentType(), path);
    auto reader = itk::ImageFileReader<FloatImage>::New();
    reader->SetImageIO(io);
    reader->SetFileName(path);
    reader->Update();
    diagnostics.throwIfReported();
    Volume v = fromItkImage(reader->GetOutput(), path);
    v.sourceType = sourceType;
    v.format = format;
    return v;
  } catch (const itk::ExceptionObject& e) {
    throw Error(path, std::string("cannot read ") + format + ": " + e.GetDescription());
  } catch (const std::bad_alloc&) {
    throw Error(path, std::string("out of memory reading the ") + format + " image");
  }
}

}  // namespace

Volume readNiftiWithItk(const std::string& path) {
  // NiftiImageIO applies scl_slope/scl_inter (reporting a float component type when they are
  // not 1/0) and maps NIfTI's RAS sform/qform to LPS by negating x and y.
  // Our own header checks first: ITK/VNL abort on a NaN sform, ITK reads a truncated file's
  // missing voxels as 0 and a bad magic as Analyze.
  const NiftiHeader header = checkNiftiFile(path);
  ReaderDiagnostics diagnostics(path);
  auto io = itk::NiftiImageIO::New();
  Volume v = readFileWithIo<itk::NiftiImageIO>(path, io, "nifti", diagnostics);
  if (v.samples.size() == static_cast<std::size_t>(header.dims[0] * header.dims[1] * header.dims[2]))
    restoreNiftiNonfinite(path, header, v);
  return v;
}


Volume readMetaImageWithItk(const std::string& path) {
  // MetaIO reports a short, corrupt or missing data file on stderr and returns success (zeros or
  // uninitialised memory as samples): our own checks of header and data run first.
  checkMetaImageFile(path);
  ReaderDiagnostics diagnostics(path);
  auto io = itk::MetaImageIO::New();
  return readFileWithIo<itk::MetaImageIO>(path, io, "metaimage", diagnostics);
}

namespace {

struct Slice {
  std::string file;
  Vec3 position;      // ImagePositionPatient (LPS)
  Vec3 row, column;   // ImageOrientationPatient
  double along = 0;   // position projected on the series normal
  unsigned nx = 0, ny = 0;
  std::string seriesUid;  // SeriesInstanceUID (0020,000E)
};

// GDCM reads what pixel data a cut-short slice has and ITK pads the rest without a word: for
// uncompressed transfer syntaxes the file must hold the whole Pixel Data element (compressed
// ones fail in the decoder). A zero PixelSpacing, which ITK would silently take as 1, is refused.
void checkSliceFile(const std::string& file, itk::GDCMImageIO& io, const DicomStructure& structure) {
  // GDCM copies rows x columns x frames x samples x BitsAllocated/8 bytes out of native Pixel
  // Data whatever its length (a short element is a buffer overread: a crash or garbage).
  if (!structure.hasPixelData) throw Error(file, "has no Pixel Data (7FE0,0010)");
  if (!structure.encapsulated) {
    std::string bitsText;
    io.GetValueFromTag("0028|0100", bitsText);
    const uint64_t bitsAllocated = std::strtoull(bitsText.c_str(), nullptr, 10);
    if (bitsAllocated == 0 || bitsAllocated > 64) throw Error(file, "Bits Allocated (0028,0100) is '" + bitsText + "'");
    uint64_t voxels = io.GetNumberOfComponents();
    for (unsigned a = 0; a < io.GetNumberOfDimensions(); ++a) voxels *= io.GetDimensions(a);
    const uint64_t needBytes = (voxels * bitsAllocated + 7) / 8;
    if (structure.pixelDataBytes < needBytes)
      throw Error(file, "truncated: Pixel Data holds " + std::to_string(structure.pixelDataBytes) + " bytes, its " +
                            std::to_string(voxels) + " pixels need " + std::to_string(needBytes));
  }
  std::string spacing;
  if (io.GetValueFromTag("0028|0030", spacing)) {
    double a = 0, b = 0;
    if (std::sscanf(spacing.c_str(), "%lf\\%lf", &a, &b) == 2 && !(std::isfinite(a) && std::isfinite(b) && a != 0 && b != 0))
      throw Error(file, "geometry: PixelSpacing '" + spacing + "' is zero or not finite");
  }
}

// `structure` is checkDicomFile's walk of `file`, done before GDCM parses it (a malformed file
// can abort GDCM); it also proved that every element, the Pixel Data too, lies inside the file.
Slice readSliceInformation(const std::string& file, const DicomStructure& structure, ReaderDiagnostics& diagnostics) {
  auto io = itk::GDCMImageIO::New();
  io->SetFileName(file);
  io->ReadImageInformation();
  checkSliceFile(file, *io, structure);
  diagnostics.throwIfReported(file);
  Slice s;
  s.file = file;
  for (int a = 0; a < 3; ++a) {
    s.position[a] = io->GetOrigin(a);
    s.row[a] = io->GetDirection(0)[a];
    s.column[a] = io->GetDirection(1)[a];
  }
  s.nx = static_cast<unsigned>(io->GetDimensions(0));
  s.ny = static_cast<unsigned>(io->GetDimensions(1));
  io->GetValueFromTag("0020|000e", s.seriesUid);
  while (!s.seriesUid.empty() && (s.seriesUid.back() == ' ' || s.seriesUid.back() == '\0')) s.seriesUid.pop_back();
  return s;
}

}  // namespace

Volume readDicomWithItk(const std::string& path) {
  std::error_code ec;
  ReaderDiagnostics diagnostics(path);
  try {
    if (!fs::is_directory(path, ec)) {
      const DicomStructure structure = checkDicomFile(path);
      if (structure.kind == DicomKind::NotDicom) throw Error(path, "is not a DICOM file");
      auto io = itk::GDCMImageIO::New();
      io->SetFileName(path);
      io->ReadImageInformation();
      checkSliceFile(path, *io, structure);
      diagnostics.throwIfReported();
      return readFileWithIo<itk::GDCMImageIO>(path, io, "dicom", diagnostics);
    }
    // Our own scan instead of itk::GDCMSeriesFileNames, whose GDCM scanner parses every file of
    // the folder before we could check it. Each file is walked first (checkDicomFile); files that
    // are not DICOM at all (a README, a DICOMDIR-less listing) are skipped, a malformed DICOM
    // file is an error. Slices are grouped by SeriesInstanceUID only: grouping by size or
    // orientation too would quietly read part of a series; the checks below refuse it instead.
    std::vector<std::pair<std::string, DicomStructure>> files;
    for (const fs::directory_entry& entry : fs::directory_iterator(path)) {
      std::error_code typeError;
      if (!entry.is_regular_file(typeError)) continue;
      std::string file = entry.path().string();
      DicomStructure structure = checkDicomFile(file);
      if (structure.kind != DicomKind::NotDicom) files.emplace_back(std::move(file), structure);
    }
    std::sort(files.begin(), files.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::map<std::string, std::vector<Slice>> series;
    for (const auto& [file, structure] : files) {
      Slice s = readSliceInformation(file, structure, diagnostics);
      series[s.seriesUid].push_back(std::move(s));
    }
    if (series.empty()) throw Error(path, "no DICOM series in this directory");
    std::string chosen;
    std::size_t most = 0;
    for (const auto& [uid, members] : series)
      if (members.size() > most) {
        most = members.size();
        chosen = uid;
      }
    if (series.size() > 1)
      warn(path + ": " + std::to_string(series.size()) + " DICOM series; reading " + chosen + " (" +
           std::to_string(most) + " slices, the most)");
    std::vector<Slice> slices = std::move(series[chosen]);
    // Order by ImagePositionPatient along the slice normal, never by file name or InstanceNumber.
    const Vec3 normal = normalize(cross(slices[0].row, slices[0].column));
    if (length(normal) < 0.5) throw Error(path, "ImageOrientationPatient is degenerate");
    for (Slice& s : slices) {
      if (s.nx != slices[0].nx || s.ny != slices[0].ny)
        throw Error(s.file, "slice is " + std::to_string(s.nx) + "x" + std::to_string(s.ny) + ", the series is " +
                                std::to_string(slices[0].nx) + "x" + std::to_string(slices[0].ny));
      if (length(s.row - slices[0].row) > 1e-3 || length(s.column - slices[0].column) > 1e-3)
        throw Error(s.file, "slice orientation differs from the rest of the series");
      s.along = dot(s.position, normal);
    }
    std::sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) { return a.along < b.along; });
    double step = 1.0;
    if (slices.size() > 1) {
      step = (slices.back().along - slices.front().along) / double(slices.size() - 1);
      if (!(step > 0)) throw Error(path, "all slices of the series share one position");
      std::vector<double> gaps;
      for (std::size_t i = 1; i < slices.size(); ++i) {
        gaps.push_back(slices[i].along - slices[i - 1].along);
        if (gaps.back() < 1e-6 * step) throw Error(slices[i].file, "two slices share one ImagePositionPatient");
      }
      // A volume has one spacing: reading a series with a gap at the mean spacing would stretch
      // the anatomy around the gap (ITK only warns). Every gap must lie within 1% of the median
      // gap (robust to the gap itself); the one furthest from it is named.
      std::vector<double> sorted = gaps;
      std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(sorted.size() / 2), sorted.end());
      const double median = sorted[sorted.size() / 2];
      std::size_t worst = 0;
      for (std::size_t i = 1; i < gaps.size(); ++i)
        if (std::abs(gaps[i] - median) > std::abs(gaps[worst] - median)) worst = i;
      if (std::abs(gaps[worst] - median) > 0.01 * median)
        throw Error(path, fmt::format("slice spacing is not uniform: {:.4g} mm between {} and {}, the other slices are "
                                      "{:.4g} mm apart (a missing slice?)",
                                      gaps[worst], fs::path(slices[worst].file).filename().string(),
                                      fs::path(slices[worst + 1].file).filename().string(), median));
    }
    std::vector<std::string> ordered;
    for (const Slice& s : slices) ordered.push_back(s.file);

    auto io = itk::GDCMImageIO::New();
    io->SetFileName(ordered.front());
    io->ReadImageInformation();
    checkedVoxelCount({slices[0].nx, slices[0].ny, static_cast<int64_t>(slices.size())}, io->GetComponentSize(), path);
    const VoxelType sourceType = voxelTypeOf(io->GetComponentType(), path);  // after Rescale Slope/Intercept
    std::string modality;
    io->GetValueFromTag("0008|0060", modality);
    auto reader = itk::ImageSeriesReader<FloatImage>::New();
    // Spacing was checked above (uniform within 1% of the mean step); ITK would warn, and so
    // fail the read, from 0.01%, which positions rounded to 0.01 mm exceed on thin slices.
    reader->SetSpacingWarningRelThreshold(0.01);
    reader->SetImageIO(io);
    reader->SetFileNames(ordered);
    reader->Update();
    diagnostics.throwIfReported();
    Volume v = fromItkImage(reader->GetOutput(), path);
    // Geometry from our own sort: first slice's position, the normal as third axis, mean step.
    v.origin = slices.front().position;
    v.direction = Mat3::fromColumns(slices[0].row, slices[0].column, normal);
    v.spacing.z = step;
    v.sourceType = sourceType;
    v.format = "dicom";
    if (modality.find("CT") != std::string::npos) v.units = "HU";
    return v;
  } catch (const itk::ExceptionObject& e) {
    throw Error(path, std::string("cannot read DICOM: ") + e.GetDescription());
  }
}

void registerItkReaders() {
  static std::once_flag once;
  std::call_once(once, [] {
    // ITK and GDCM report only inside a read, where ReaderDiagnostics turns what they say into
    // errors; outside one they stay quiet.
    itk::Object::GlobalWarningDisplayOff();
    gdcm::Trace::WarningOff();
    registerVolumeReader("nifti", readNiftiWithItk);
    registerVolumeReader("metaimage", readMetaImageWithItk);
    registerVolumeReader("dicom", readDicomWithItk);
  });
}

}  // namespace isospline
