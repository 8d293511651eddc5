// What ITK and GDCM report while one file is read, turned into errors that name the file.
// Private to isospline_itk (only the ITK readers include it).
#pragma once

#include <memory>
#include <mutex>
#include <string>

namespace isospline {

// ITK (itkWarningMacro, through itk::OutputWindow) and GDCM (gdcm::Trace) report damaged input
// as warnings on stderr and carry on: a short read padded with zeros, an orientation they
// "fixed", a data element they skipped. A reader that trusts such a file gives a silently wrong
// volume, so while a ReaderDiagnostics is alive every such message is collected, and
// throwIfReported() makes the first one an Error naming the file (docs/reliability.md).
// ITK and GDCM keep their output sinks in globals: one ITK read runs at a time (the scope holds a
// process-wide lock), which costs nothing since a read is I/O bound and ITK's own IO is serial.
class ReaderDiagnostics {
 public:
  explicit ReaderDiagnostics(std::string path);
  ~ReaderDiagnostics();
  ReaderDiagnostics(const ReaderDiagnostics&) = delete;
  ReaderDiagnostics& operator=(const ReaderDiagnostics&) = delete;

  // Throws Error(path, "ITK: ..." / "GDCM: ...") when ITK or GDCM reported a warning or an error
  // since the scope began.
  void throwIfReported();
  // The same naming `file` (a slice of the series the scope reads).
  void throwIfReported(const std::string& file);

 private:
  std::unique_lock<std::mutex> lock_;
  std::string path_;
};

}  // namespace isospline
