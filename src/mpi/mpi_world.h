// The MPI transport of isospline-mpi: who we are, the checkpoints at which every rank learns
// whether any failed (then rank 0 reports and the job aborts, so no rank waits forever), and
// moving samples and image layers between ranks. Nothing here knows about rendering.
#pragma once

#include <mpi.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "isospline/render/film.h"

namespace isospline::mpi {

struct World {
  int rank = 0, size = 1;
  bool root() const { return rank == 0; }
};

// Runs `work` on every rank and then meets the others: when any rank threw (an Error, out of
// memory, anything), rank 0 prints each rank's message as `isospline-mpi: error: ...` (once when
// every rank says the same) and calls MPI_Abort with exit code 1; the others wait for it. Every
// rank must call checkpoint the same number of times; `work` must do no communication that a
// failed rank could leave unmatched.
void checkpoint(const World& world, const std::function<void()>& work);

// Runs `work` where the ranks are mid-exchange and cannot meet at a checkpoint (the scatter, the
// compositing): a failure there prints `isospline-mpi: error: rank R: ...` from the failing rank
// and aborts the job at once, so its partners do not wait for it.
void abortOnFailure(const World& world, const std::function<void()>& work);

// Rank 0 prints, once, the warnings the ranks collected (each distinct text once, prefixed by the
// ranks that gave it unless all did or rank 0 alone did: a file only rank 0 reads);
// `keepOnlyIfAll` drops texts that not every rank gave (a brick-local "isovalue outside the range").
void reportWarnings(const World& world, const std::vector<std::string>& mine,
                    const std::function<bool(const std::string&)>& keepOnlyIfAll);

// Point-to-point moves of large arrays (chunked below 2^31 bytes per message).
void sendFloats(const float* data, std::size_t count, int to);
void receiveFloats(float* data, std::size_t count, int from);

// The pixels `window` of an image layer: RGBA, and with `aovs` depth, normal, position, cell and
// aovOpaque; the window itself goes first. Returns the bytes sent. `into` must be allocated, with
// the layer's arrays, before the exchange starts; receiveLayer returns the sender's window (only
// those pixels of `into` are written).
uint64_t sendLayer(const RenderImage& layer, bool aovs, const PixelWindow& window, int to);
PixelWindow receiveLayer(RenderImage& into, bool aovs, int from);

std::vector<double> gatherToRoot(const World& world, const std::vector<double>& mine);

}  // namespace isospline::mpi
