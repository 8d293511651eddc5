// `isospline view [SCENE.json] [--volume FILE] [--port N] [--host ADDR] [--token T] [--open]`:
// loads the scene, serves the page and the API (view_server.h), prints the URL as the first line
// of standard output, and stops cleanly (exit 0) on SIGINT or SIGTERM.
#include "view_command.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <mutex>
#include <thread>

#include "access.h"
#include "isospline/core/error.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"
#include "view_server.h"

extern char** environ;

namespace isospline::view {

namespace {

struct ViewArgs {
  std::string scene;  // empty: the built-in default
  std::optional<std::string> volume;
  int port = 8080;
  std::string host = "127.0.0.1";
  std::optional<std::string> token;
  bool open = false;
};

// The self-pipe: the handler only writes one byte (async-signal-safe); a watcher thread reads it
// and stops the server from ordinary code.
int signalPipe[2] = {-1, -1};

extern "C" void onStopSignal(int) {
  const int saved = errno;
  const char byte = 1;
  [[maybe_unused]] const ssize_t n = write(signalPipe[1], &byte, 1);
  errno = saved;
}

// Installs the SIGINT/SIGTERM handlers for its lifetime and runs `onSignal` on a watcher thread
// when one arrives.
class StopSignals {
 public:
  explicit StopSignals(std::function<void()> onSignal) {
    if (pipe2(signalPipe, O_CLOEXEC) != 0) throw Error("view", "cannot create the signal pipe");
    watcher_ = std::thread([onSignal = std::move(onSignal)] {
      char byte = 0;
      while (true) {
        const ssize_t n = read(signalPipe[0], &byte, 1);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0 || byte == 0) return;  // 0: the command is ending
        onSignal();
      }
    });
    struct sigaction action {};
    action.sa_handler = onStopSignal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGINT, &action, &oldInt_);
    sigaction(SIGTERM, &action, &oldTerm_);
  }
  ~StopSignals() {
    sigaction(SIGINT, &oldInt_, nullptr);
    sigaction(SIGTERM, &oldTerm_, nullptr);
    const char byte = 0;
    [[maybe_unused]] const ssize_t n = write(signalPipe[1], &byte, 1);
    watcher_.join();
    close(signalPipe[0]);
    close(signalPipe[1]);
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  std::thread watcher_;
  struct sigaction oldInt_ {}, oldTerm_ {};
};

// --open: the desktop's browser through xdg-open; a failure is a warning, not an error.
void openBrowser(const std::string& url) {
  pid_t pid = 0;
  const char* argv[] = {"xdg-open", url.c_str(), nullptr};
  if (posix_spawnp(&pid, "xdg-open", nullptr, nullptr, const_cast<char* const*>(argv), environ) != 0) {
    warn("--open: cannot run xdg-open; open " + url + " yourself");
    return;
  }
  std::thread([pid] { waitpid(pid, nullptr, 0); }).detach();
}

void run(const ViewArgs& args) {
  SceneDesc scene = args.scene.empty() ? defaultScene() : loadScene(args.scene);
  if (args.volume) replaceVolumeFile(scene, *args.volume, "--volume");  // as `isospline render --volume`
  checkSceneFiles(scene);

  if (args.port < 0 || args.port > 65535) throw Error("--port", "must be in 0..65535, got " + std::to_string(args.port));
  ViewOptions options;
  options.host = args.host;
  options.port = args.port;
  if (args.token) {
    if (args.token->empty()) throw Error("--token", "must not be empty");
    options.token = *args.token;
  } else if (needsToken(args.host)) {
    options.token = randomToken();
  }

  // The watcher thread uses the server only under `servingMutex`, and run() clears `serving` under
  // it before the server is destroyed: a signal during shutdown cannot reach a destroyed server.
  std::mutex servingMutex;
  ViewServer* serving = nullptr;
  std::atomic<bool> served{false};
  StopSignals signals([&servingMutex, &serving, &served] {
    std::lock_guard lock(servingMutex);
    ViewServer* server = serving;
    if (!server) {
      if (!served) std::_Exit(130);  // interrupted while loading: nothing to shut down yet
      return;                        // already stopping
    }
    while (!server->finished()) {
      server->stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });

  ViewServer server(scene, options);
  server.bind();
  {
    std::lock_guard lock(servingMutex);
    serving = &server;  // from here a signal stops the server (run() returns at once if it came first)
  }
  const std::string url = server.url();
  std::cout << url << std::endl;  // the first line: scripts and tests read it
  if (!options.token.empty())
    std::cout << "token: " << options.token << "  (open " << url << "?token=" << options.token << ")" << std::endl;
  std::cerr << "isospline: viewer at " << url << " (Ctrl-C stops it)\n";
  if (args.open) openBrowser(options.token.empty() ? url : url + "?token=" + options.token);
  server.run();
  served = true;
  {
    std::lock_guard lock(servingMutex);
    serving = nullptr;
  }
  std::cerr << "isospline: viewer stopped\n";
}

}  // namespace

void addViewCommand(CLI::App& app) {
  auto args = std::make_shared<ViewArgs>();
  auto* sub = app.add_subcommand("view", "interactive viewer in the browser (a local HTTP server)");
  sub->footer(
      "Prints the URL as the first line of standard output and serves until Ctrl-C or SIGTERM.\n"
      "Any --host but 127.0.0.1 needs a token (given by --token or printed): send it as\n"
      "'Authorization: Bearer T' or open the page as URL?token=T. The API is in README.md.");
  sub->add_option("scene", args->scene, "scene file (JSON with comments); - reads standard input");
  sub->add_option("--volume", args->volume, "volume file replacing the scene's volume");
  sub->add_option("--port", args->port, "port to listen on (0: the system picks one)")->capture_default_str();
  sub->add_option("--host", args->host, "address to listen on")->capture_default_str();
  sub->add_option("--token", args->token, "token every request must carry (default: none on 127.0.0.1, random elsewhere)");
  sub->add_flag("--open", args->open, "open the page in the desktop's browser (xdg-open)");
  sub->callback([args] { run(*args); });
}

}  // namespace isospline::view
