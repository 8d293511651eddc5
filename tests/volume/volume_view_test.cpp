// A Volume viewing samples held elsewhere (Volume::setView, for the Python module's zero-copy
// numpy arrays) behaves as one owning the same samples, and keeps their owner alive.
#include <catch2/catch.hpp>

#include <memory>
#include <vector>

#include "isospline/field/spline_field.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume.h"
#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_stats.h"
#include "support/temp_dir.h"

namespace isospline::test {

TEST_CASE("a volume view reads the caller's samples without a copy", "[volume][view]") {
  Volume owned;
  owned.allocate({5, 6, 7});
  for (int64_t k = 0; k < 7; ++k)
    for (int64_t j = 0; j < 6; ++j)
      for (int64_t i = 0; i < 5; ++i) owned.at(i, j, k) = float((i - 2) * (i - 2) + (j - 3) * (j - 3) + k);

  auto buffer = std::make_shared<std::vector<float>>(owned.samples.begin(), owned.samples.end());
  std::weak_ptr<std::vector<float>> watch = buffer;
  auto view = std::make_shared<Volume>();
  view->dims = owned.dims;
  view->setView(buffer->data(), buffer->size(), buffer);
  const float* address = buffer->data();
  buffer.reset();  // the view's owner keeps the samples alive

  CHECK(view->isView());
  CHECK(view->samples.empty());
  CHECK(view->data() == address);
  CHECK(view->sampleCount() == owned.samples.size());
  CHECK_NOTHROW(view->validate());
  CHECK(view->valueRange() == owned.valueRange());
  const Volume& constView = *view;
  CHECK(constView.at(4, 5, 6) == owned.at(4, 5, 6));

  {
    const SplineField fromView(view, Reconstruction::BSplineInterp);
    const SplineField fromOwned(std::make_shared<Volume>(owned), Reconstruction::BSplineInterp);
    for (const Vec3& p : {Vec3{0.5, 1.25, 2.75}, Vec3{4, 5, 6}, Vec3{2.2, 3.3, 0.1}}) {
      CHECK(fromView.value(p) == fromOwned.value(p));
      CHECK(fromView.gradient(p, NormalMode::Cd).x == fromOwned.gradient(p, NormalMode::Cd).x);
    }
  }
  CHECK(marchingCubesSamples(*view, 5.0).triangles.size() == marchingCubesSamples(owned, 5.0).triangles.size());
  // Whole-volume passes read a view's samples too (Volume::values()), not the empty vector.
  CHECK(countNonfinite(*view) == 0);
  const VolumeStatistics viewStats = computeStatistics(*view), ownedStats = computeStatistics(owned);
  CHECK(viewStats.max == ownedStats.max);
  CHECK(viewStats.p50 == ownedStats.p50);
  {
    TempDir dir;
    writeNrrd(*view, dir.file("view.nrrd"));
    const Volume back = loadVolume(dir.file("view.nrrd"));
    CHECK(back.samples == owned.samples);
  }

  // Copies share the owner; the samples go when the last copy does.
  Volume copy = *view;
  view.reset();
  CHECK_FALSE(watch.expired());
  CHECK(copy.data() == address);
  copy.setView(nullptr, 0, nullptr);
  CHECK(watch.expired());
  CHECK_FALSE(copy.isView());
}

}  // namespace isospline::test
