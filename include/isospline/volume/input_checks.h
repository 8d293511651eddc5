// What every reader checks before it trusts a file (issue 17, docs/reliability.md): the file is a
// regular file (never a FIFO, device or directory, which would hang or stream forever), the data
// a header declares fits in the bytes that are there before anything large is allocated, and a
// compressed stream is read with a bound and must deliver all it declares, intact.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

namespace isospline {

// The size of `path` after checking that it is a regular file (stat only: a FIFO is never
// opened). `namedBy`, when given, is the header that named the file, for the message.
uint64_t requireRegularFile(const std::string& path, const std::string& namedBy = {});

// The most bytes deflate can expand one input byte into (zlib's documented bound is 1032:1).
constexpr uint64_t kMaxDeflateRatio = 1032;

enum class DataEncoding { Raw, Deflate, Ascii };
// Refuses (Error naming `file`) data that cannot hold `needBytes` decoded bytes (Raw, Deflate)
// or `needBytes` values (Ascii, each at least a digit and a separator) in `haveBytes` stored
// bytes. Cheap and exact for raw, a sound bound for the others, so a tiny file claiming a huge
// volume fails here and not after the allocation.
// `namedBy`, when given, is the header that named `file`.
void checkDataFits(const std::string& file, uint64_t haveBytes, uint64_t needBytes, DataEncoding encoding,
                   const std::string& namedBy = {});

// Inflates a gzip or zlib stream (several gzip members are one stream) from `in`: discards
// `skip` decoded bytes, then delivers exactly `want` bytes into `out` (null: count and discard
// them). Fails, naming `file`, when the stream ends early, is corrupt, or fails its checksum;
// stops at `want` (a bomb behind the declared size is never expanded beyond 1 MiB of look-ahead,
// used to reach and check the stream's end). Returns false when data follows the declared bytes.
bool inflateBounded(std::istream& in, uint64_t skip, unsigned char* out, uint64_t want, const std::string& file);

// The text of a size for messages: "1.5 GiB", "512 bytes".
std::string byteCountText(uint64_t bytes);

}  // namespace isospline
