#include "isospline/core/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "isospline/core/error.h"

namespace isospline {

namespace {

namespace fs = std::filesystem;

// Temporary files being written, for the signal handler. Each slot owns a strdup'ed path; whoever
// exchanges it out (the handler or the writer) owns it, so the handler never reads freed memory.
constexpr int kSlots = 64;
std::atomic<char*> g_inFlight[kSlots];

constexpr int kSignals[] = {SIGINT, SIGTERM, SIGHUP};
struct sigaction g_previous[sizeof kSignals / sizeof kSignals[0]];

extern "C" void removeInFlightAndReraise(int sig) {
  for (auto& slot : g_inFlight)
    if (char* p = slot.exchange(nullptr)) ::unlink(p);  // async-signal-safe; p is leaked on purpose
  for (std::size_t i = 0; i < sizeof kSignals / sizeof kSignals[0]; ++i)
    if (kSignals[i] == sig) ::sigaction(sig, &g_previous[i], nullptr);
  ::raise(sig);
}

int registerInFlight(const std::string& path) {
  char* copy = ::strdup(path.c_str());
  if (!copy) return -1;
  for (int s = 0; s < kSlots; ++s) {
    char* expected = nullptr;
    if (g_inFlight[s].compare_exchange_strong(expected, copy)) return s;
  }
  std::free(copy);  // more than 64 files at once: still atomic, only not cleaned up on a signal
  return -1;
}

void unregisterInFlight(int slot) {
  if (slot < 0) return;
  std::free(g_inFlight[slot].exchange(nullptr));
}

mode_t creationMode() {
  static const mode_t mode = [] {
    const mode_t mask = ::umask(0);
    ::umask(mask);
    return static_cast<mode_t>(0666 & ~mask);
  }();
  return mode;
}

std::string errnoText(int e) { return e ? std::strerror(e) : "unknown error"; }

}  // namespace

void installAtomicFileSignalHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (std::size_t i = 0; i < sizeof kSignals / sizeof kSignals[0]; ++i) {
      struct sigaction action {};
      action.sa_handler = removeInFlightAndReraise;
      sigemptyset(&action.sa_mask);
      for (int s : kSignals) sigaddset(&action.sa_mask, s);  // one handler run at a time
      ::sigaction(kSignals[i], nullptr, &g_previous[i]);
      if (g_previous[i].sa_handler == SIG_IGN) continue;  // e.g. nohup: keep ignoring
      ::sigaction(kSignals[i], &action, nullptr);
    }
  });
}

AtomicFile::AtomicFile(std::string target) : target_(std::move(target)) {
  installAtomicFileSignalHandlers();
  const fs::path t(target_);
  if (target_.empty() || t.filename().empty()) throw Error(target_, "is not a file name");
  const std::string ext = t.extension().string();
  const fs::path dir = t.parent_path();
  std::string name(1, '.');  // built by append: GCC 12's -Wrestrict misfires on "." + std::string
  name.append(t.stem().string()).append(".tmpXXXXXX").append(ext);
  std::string pattern = (dir / name).string();
  // Block the signals while the name is created and registered, so no temporary escapes.
  sigset_t block, old;
  sigemptyset(&block);
  for (int s : kSignals) sigaddset(&block, s);
  ::pthread_sigmask(SIG_BLOCK, &block, &old);
  const int fd = ::mkstemps(pattern.data(), static_cast<int>(ext.size()));
  const int e = errno;
  if (fd >= 0) {
    temp_ = pattern;
    slot_ = registerInFlight(temp_);
  }
  ::pthread_sigmask(SIG_SETMASK, &old, nullptr);
  if (fd < 0)
    throw Error(target_, "cannot create a file in " + (dir.empty() ? std::string(".") : dir.string()) + ": " +
                             errnoText(e));
  ::fchmod(fd, creationMode());
  ::close(fd);
}

AtomicFile::~AtomicFile() {
  if (committed_ || temp_.empty()) return;
  ::unlink(temp_.c_str());
  unregisterInFlight(slot_);
}

void AtomicFile::commit() {
  const int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(target_, "cannot reopen the temporary file " + temp_ + ": " + errnoText(errno));
  const bool synced = ::fsync(fd) == 0;
  const int e = errno;
  ::close(fd);
  if (!synced && e != EINVAL && e != EROFS) throw Error(target_, "write failed: " + errnoText(e));
  if (::rename(temp_.c_str(), target_.c_str()) != 0) {
    const int re = errno;
    throw Error(target_, "cannot replace it with " + temp_ + ": " + errnoText(re));
  }
  committed_ = true;
  unregisterInFlight(slot_);
  // Make the rename itself durable (best effort: not every file system can fsync a folder).
  const fs::path dir = fs::path(target_).parent_path();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void createOutputFolder(const std::string& folder, const std::string& option) {
  if (folder.empty()) return;
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec) throw Error(option, "cannot create the folder " + folder + ": " + ec.message());
}

void writeFileAtomically(const std::string& target, const std::function<void(std::ostream&)>& write) {
  AtomicFile file(target);
  writeFileAtomically(file, write);
}

void writeFileAtomically(AtomicFile& file, const std::function<void(std::ostream&)>& write) {
  const std::string& target = file.target();
  {
    std::ofstream out(file.path(), std::ios::binary | std::ios::trunc);
    if (!out) throw Error(target, "cannot write: " + errnoText(errno));
    errno = 0;
    write(out);
    out.flush();
    if (!out) throw Error(target, "write failed: " + errnoText(errno));
    out.close();
    if (out.fail()) throw Error(target, "write failed: " + errnoText(errno));
  }
  file.commit();
}

}  // namespace isospline
