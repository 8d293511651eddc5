// Atomic outputs (issue 17): every file isospline writes goes to a temporary file in the target's
// folder, is flushed, fsync'ed and checked, and only then renamed over the target. On an error,
// an exception or SIGINT/SIGTERM/SIGHUP the temporary file is removed and an existing target
// stays as it was; a reader never sees a partial file.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>

namespace isospline {

class AtomicFile {
 public:
  // Creates `.NAME.tmpXXXXXX.EXT` (unique, mode 0666 minus umask) beside `target`, keeping the
  // target's extension so libraries that choose the format by extension (OpenImageIO) still do.
  // Throws Error(target, ...) when the folder cannot hold it.
  explicit AtomicFile(std::string target);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  // Removes the temporary file unless commit() succeeded.
  ~AtomicFile();

  const std::string& path() const { return temp_; }  // where to write
  const std::string& target() const { return target_; }

  // fsyncs the temporary file, renames it over the target and fsyncs the folder. Throws
  // Error(target, ...) (disk full, I/O error); the temporary file is then removed.
  void commit();

 private:
  std::string target_;
  std::string temp_;
  int slot_ = -1;  // in the signal handler's registry
  bool committed_ = false;
};

// Writes `target` atomically through an std::ostream; a failed stream (disk full) is an Error
// naming `target`, and the target is left as it was.
void writeFileAtomically(const std::string& target, const std::function<void(std::ostream&)>& write);
// The same through a temporary file already made (whose path a library may have been given),
// committed when the stream succeeds.
void writeFileAtomically(AtomicFile& file, const std::function<void(std::ostream&)>& write);

// Creates `folder` (and its parents) for an output; an Error names `option` and the folder.
// An empty folder (the current one) is a no-op.
void createOutputFolder(const std::string& folder, const std::string& option);

// Installs the SIGINT/SIGTERM/SIGHUP handler that removes in-flight temporary files before the
// signal terminates the process (done by the first AtomicFile; idempotent).
void installAtomicFileSignalHandlers();

}  // namespace isospline
