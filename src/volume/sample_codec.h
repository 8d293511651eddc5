// Conversion between stored voxel bytes (any NRRD scalar type, either byte order) and float32
// samples; shared by the NRRD and raw readers and the NRRD writer.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "isospline/volume/nrrd.h"

namespace isospline::detail {

inline NrrdType nrrdTypeOf(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8: return NrrdType::UInt8;
    case VoxelType::Int8: return NrrdType::Int8;
    case VoxelType::UInt16: return NrrdType::UInt16;
    case VoxelType::Int16: return NrrdType::Int16;
    case VoxelType::UInt32: return NrrdType::UInt32;
    case VoxelType::Int32: return NrrdType::Int32;
    case VoxelType::Float32: return NrrdType::Float;
    case VoxelType::Float64: return NrrdType::Double;
  }
  return NrrdType::Float;
}

template <typename T>
void decodeAs(const unsigned char* in, std::size_t count, bool swap, float* out) {
  for (std::size_t i = 0; i < count; ++i) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, in + i * sizeof(T), sizeof(T));
    if (swap)
      for (std::size_t k = 0; k < sizeof(T) / 2; ++k) std::swap(b[k], b[sizeof(T) - 1 - k]);
    T v;
    std::memcpy(&v, b, sizeof(T));
    out[i] = static_cast<float>(v);
  }
}

// `bigEndian` describes the bytes in `in`; `count` samples of `type` become floats.
inline void decodeSamples(const unsigned char* in, std::size_t count, NrrdType type, bool bigEndian,
                          float* out) {
  const bool swap = bigEndian != (std::endian::native == std::endian::big);
  switch (type) {
    case NrrdType::Int8: return decodeAs<int8_t>(in, count, false, out);
    case NrrdType::UInt8: return decodeAs<uint8_t>(in, count, false, out);
    case NrrdType::Int16: return decodeAs<int16_t>(in, count, swap, out);
    case NrrdType::UInt16: return decodeAs<uint16_t>(in, count, swap, out);
    case NrrdType::Int32: return decodeAs<int32_t>(in, count, swap, out);
    case NrrdType::UInt32: return decodeAs<uint32_t>(in, count, swap, out);
    case NrrdType::Int64: return decodeAs<int64_t>(in, count, swap, out);
    case NrrdType::UInt64: return decodeAs<uint64_t>(in, count, swap, out);
    case NrrdType::Float: return decodeAs<float>(in, count, swap, out);
    case NrrdType::Double: return decodeAs<double>(in, count, swap, out);
  }
}

// The same in parallel blocks: each page of `out` is first touched by the thread that writes it.
void decodeSamplesParallel(const unsigned char* in, std::size_t count, NrrdType type, bool bigEndian, float* out);

// Reads `count` samples of `type` stored from byte `offset` of the open file `fd` and decodes
// them into `out`, in parallel blocks: each block is one pread into its thread's buffer, then
// decoded. The stored bytes never need a full-size buffer, and there is no mapping that a file
// shrinking under us could turn into SIGBUS. Error(name, "read error ...") on a short read.
// Reads exactly `bytes` bytes at `offset` of the open file `fd` into `dst` (retrying short reads
// and EINTR); Error(name, "read error ...") when the file ends early or the read fails.
void preadFully(int fd, void* dst, std::size_t bytes, uint64_t offset, const std::string& name);

void readSamplesParallel(int fd, uint64_t offset, std::size_t count, NrrdType type, bool bigEndian, float* out,
                         const std::string& name);

}  // namespace isospline::detail
