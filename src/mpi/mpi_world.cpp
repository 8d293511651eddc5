#include "mpi_world.h"

#include <algorithm>
#include <climits>
#include <iostream>
#include <map>
#include <new>
#include <sstream>

#include "isospline/core/error.h"

namespace isospline::mpi {

namespace {

constexpr std::size_t kMaxMessageBytes = std::size_t{1} << 30;
constexpr int kLayerTag = 7, kFloatsTag = 8;

// Every rank's text at rank 0 (empty elsewhere).
std::vector<std::string> gatherText(const World& world, const std::string& mine) {
  int length = int(mine.size());
  std::vector<int> lengths(std::size_t(world.size));
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<int> offsets(std::size_t(world.size), 0);
  int total = 0;
  for (int r = 0; r < world.size; ++r) offsets[std::size_t(r)] = total, total += lengths[std::size_t(r)];
  std::string all(world.root() ? std::size_t(total) : 0, '\0');
  MPI_Gatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> texts;
  if (world.root())
    for (int r = 0; r < world.size; ++r)
      texts.push_back(all.substr(std::size_t(offsets[std::size_t(r)]), std::size_t(lengths[std::size_t(r)])));
  return texts;
}

std::string rankList(const std::vector<int>& ranks) {
  std::ostringstream text;
  text << (ranks.size() == 1 ? "rank " : "ranks ");
  for (std::size_t i = 0; i < ranks.size(); ++i) text << (i ? "," : "") << ranks[i];
  return text.str();
}

}  // namespace

void checkpoint(const World& world, const std::function<void()>& work) {
  std::string failure;
  try {
    work();
  } catch (const std::bad_alloc&) {
    failure = "out of memory";
  } catch (const std::exception& e) {
    failure = e.what();
    if (failure.empty()) failure = "failed";
  }
  int failed = !failure.empty(), anyFailed = 0;
  MPI_Allreduce(&failed, &anyFailed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  if (!anyFailed) return;
  const std::vector<std::string> texts = gatherText(world, failure);
  if (world.root()) {
    std::map<std::string, std::vector<int>> byText;
    for (int r = 0; r < world.size; ++r)
      if (!texts[std::size_t(r)].empty()) byText[texts[std::size_t(r)]].push_back(r);
    for (const auto& [text, ranks] : byText) {
      if (int(ranks.size()) == world.size)
        std::cerr << "isospline-mpi: error: " << text << '\n';
      else
        std::cerr << "isospline-mpi: error: " << rankList(ranks) << " of " << world.size << ": " << text << '\n';
    }
    std::cerr.flush();
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  // Rank 0 aborts the job; wait for it here (a barrier rank 0 never reaches).
  MPI_Barrier(MPI_COMM_WORLD);
  MPI_Abort(MPI_COMM_WORLD, 1);
}

void abortOnFailure(const World& world, const std::function<void()>& work) {
  std::string failure;
  try {
    work();
    return;
  } catch (const std::bad_alloc&) {
    failure = "out of memory";
  } catch (const std::exception& e) {
    failure = e.what();
  }
  std::cerr << "isospline-mpi: error: rank " << world.rank << " of " << world.size << ": " << failure << std::endl;
  MPI_Abort(MPI_COMM_WORLD, 1);
}

void reportWarnings(const World& world, const std::vector<std::string>& mine,
                    const std::function<bool(const std::string&)>& keepOnlyIfAll) {
  std::string joined;
  for (const std::string& w : mine) joined += w + '\n';
  const std::vector<std::string> texts = gatherText(world, joined);
  if (!world.root()) return;
  std::vector<std::string> order;
  std::map<std::string, std::vector<int>> byText;
  for (int r = 0; r < world.size; ++r) {
    std::istringstream lines(texts[std::size_t(r)]);
    for (std::string line; std::getline(lines, line);) {
      auto& ranks = byText[line];
      if (ranks.empty()) order.push_back(line);
      if (ranks.empty() || ranks.back() != r) ranks.push_back(r);
    }
  }
  for (const std::string& text : order) {
    const std::vector<int>& ranks = byText[text];
    // Rank 0 alone: what it read or did for the whole job (a file only it reads), said plainly.
    const bool all = int(ranks.size()) == world.size || (ranks.size() == 1 && ranks.front() == 0);
    if (all)
      std::cerr << "isospline-mpi: warning: " << text << '\n';
    else if (!keepOnlyIfAll(text))
      std::cerr << "isospline-mpi: warning: " << rankList(ranks) << ": " << text << '\n';
  }
}

void sendFloats(const float* data, std::size_t count, int to) {
  const std::size_t chunk = kMaxMessageBytes / sizeof(float);
  for (std::size_t at = 0; at < count; at += chunk)
    MPI_Send(data + at, int(std::min(chunk, count - at)), MPI_FLOAT, to, kFloatsTag, MPI_COMM_WORLD);
}

void receiveFloats(float* data, std::size_t count, int from) {
  const std::size_t chunk = kMaxMessageBytes / sizeof(float);
  for (std::size_t at = 0; at < count; at += chunk)
    MPI_Recv(data + at, int(std::min(chunk, count - at)), MPI_FLOAT, from, kFloatsTag, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
}

namespace {

// The window's rows of an array of `channels` values per pixel, as one strided MPI datatype
// (no packing copy).
class WindowType {
 public:
  WindowType(const PixelWindow& w, int width, std::size_t bytesPerPixel) {
    MPI_Type_vector(w.y1 - w.y0, int(std::size_t(w.x1 - w.x0) * bytesPerPixel), int(std::size_t(width) * bytesPerPixel),
                    MPI_BYTE, &type_);
    MPI_Type_commit(&type_);
    offset_ = (std::size_t(w.y0) * std::size_t(width) + std::size_t(w.x0)) * bytesPerPixel;
  }
  ~WindowType() { MPI_Type_free(&type_); }
  WindowType(const WindowType&) = delete;
  WindowType& operator=(const WindowType&) = delete;
  MPI_Datatype type() const { return type_; }
  std::size_t offset() const { return offset_; }

 private:
  MPI_Datatype type_{};
  std::size_t offset_ = 0;
};

template <class T>
uint64_t sendArray(const std::vector<T>& v, int width, int height, const PixelWindow& w, int to) {
  if (w.empty()) return 0;
  const std::size_t bytesPerPixel = v.size() * sizeof(T) / (std::size_t(width) * std::size_t(height));
  const WindowType type(w, width, bytesPerPixel);
  MPI_Send(reinterpret_cast<const unsigned char*>(v.data()) + type.offset(), 1, type.type(), to, kLayerTag,
           MPI_COMM_WORLD);
  return uint64_t(w.pixels()) * bytesPerPixel;
}

template <class T>
void receiveArray(std::vector<T>& v, int width, int height, const PixelWindow& w, int from) {
  if (w.empty()) return;
  const std::size_t bytesPerPixel = v.size() * sizeof(T) / (std::size_t(width) * std::size_t(height));
  const WindowType type(w, width, bytesPerPixel);
  MPI_Recv(reinterpret_cast<unsigned char*>(v.data()) + type.offset(), 1, type.type(), from, kLayerTag, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
}

}  // namespace

uint64_t sendLayer(const RenderImage& layer, bool aovs, const PixelWindow& window, int to) {
  int corners[4] = {window.x0, window.y0, window.x1, window.y1};
  MPI_Send(corners, 4, MPI_INT, to, kLayerTag, MPI_COMM_WORLD);
  const int w = layer.width, h = layer.height;
  uint64_t bytes = sizeof corners + sendArray(layer.rgba, w, h, window, to);
  if (aovs) {
    bytes += sendArray(layer.depth, w, h, window, to);
    bytes += sendArray(layer.normal, w, h, window, to);
    bytes += sendArray(layer.position, w, h, window, to);
    bytes += sendArray(layer.cell, w, h, window, to);
    bytes += sendArray(layer.aovOpaque, w, h, window, to);
  }
  return bytes;
}

PixelWindow receiveLayer(RenderImage& into, bool aovs, int from) {
  int corners[4] = {0, 0, 0, 0};
  MPI_Recv(corners, 4, MPI_INT, from, kLayerTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  const PixelWindow window{corners[0], corners[1], corners[2], corners[3]};
  const int w = into.width, h = into.height;
  receiveArray(into.rgba, w, h, window, from);
  if (aovs) {
    receiveArray(into.depth, w, h, window, from);
    receiveArray(into.normal, w, h, window, from);
    receiveArray(into.position, w, h, window, from);
    receiveArray(into.cell, w, h, window, from);
    receiveArray(into.aovOpaque, w, h, window, from);
  }
  return window;
}

std::vector<double> gatherToRoot(const World& world, const std::vector<double>& mine) {
  std::vector<double> all(world.root() ? mine.size() * std::size_t(world.size) : 0);
  MPI_Gather(mine.data(), int(mine.size()), MPI_DOUBLE, all.data(), int(mine.size()), MPI_DOUBLE, 0, MPI_COMM_WORLD);
  return all;
}

}  // namespace isospline::mpi
