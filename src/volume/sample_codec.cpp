#include "sample_codec.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/core/uninitialized_array.h"

namespace isospline::detail {

namespace {
// Samples per block: 4-8 MiB of stored bytes for 16-bit data, enough to amortise a pread and
// few enough blocks that both threads stay busy on a CT.
constexpr std::size_t kBlockSamples = std::size_t(1) << 21;
}  // namespace

void decodeSamplesParallel(const unsigned char* in, std::size_t count, NrrdType type, bool bigEndian, float* out) {
  const std::size_t typeSize = nrrdTypeSize(type);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, kBlockSamples), [&](const tbb::blocked_range<std::size_t>& r) {
    decodeSamples(in + r.begin() * typeSize, r.size(), type, bigEndian, out + r.begin());
  });
}

void preadFully(int fd, void* dst, std::size_t bytes, uint64_t offset, const std::string& name) {
  auto* out = static_cast<unsigned char*>(dst);
  std::size_t done = 0;
  while (done < bytes) {
    const ssize_t got = ::pread(fd, out + done, bytes - done, static_cast<off_t>(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0)
      throw Error(name, got == 0 ? "read error: the file ended early (did it shrink while being read?)"
                                 : std::string("read error: ") + std::strerror(errno));
    done += static_cast<std::size_t>(got);
  }
}

void readSamplesParallel(int fd, uint64_t offset, std::size_t count, NrrdType type, bool bigEndian, float* out,
                         const std::string& name) {
  const std::size_t typeSize = nrrdTypeSize(type);
  tbb::enumerable_thread_specific<UninitializedArray<unsigned char>> buffers;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, count, kBlockSamples), [&](const tbb::blocked_range<std::size_t>& r) {
        UninitializedArray<unsigned char>& buffer = buffers.local();
        const std::size_t bytes = r.size() * typeSize;
        if (buffer.size() < bytes)
          buffer = UninitializedArray<unsigned char>(std::max(bytes, kBlockSamples * typeSize), "read buffer of " + name);
        preadFully(fd, buffer.data(), bytes, offset + r.begin() * typeSize, name);
        decodeSamples(buffer.data(), r.size(), type, bigEndian, out + r.begin());
      });
}

}  // namespace isospline::detail
