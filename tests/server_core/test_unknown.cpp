// Frames with an observed-cell mask: free space only where something was observed, unknown
// elsewhere; reported voxels count as observed; frames without a mask keep covering their grid.

#include <gtest/gtest.h>

#include "map_test_util.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/time_layered_map.hpp"

using namespace occ4d;
using namespace occ4d::server;

namespace {

void setBit(std::vector<uint8_t>& mask, uint32_t i) {
  mask[i >> 3] = uint8_t(mask[i >> 3] | (1u << (i & 7u)));
}

/// One coarse step at t = stamp: `reported` cells occupied (car), `observed` cells in the mask
/// (no mask at all when `masked` is false).
ForecastFrame coarseFrame(double stamp, const std::vector<Eigen::Vector3f>& reported,
                          const std::vector<Eigen::Vector3f>& observed, bool masked) {
  ForecastFrame f;
  f.source_id = "sensor";
  f.stamp = stamp;
  f.grid = GridSpec::coarse();
  ForecastStep s;
  s.occupancy.free_probability = 0.1f;
  for (const auto& p : reported)
    s.occupancy.voxels.push_back({*f.grid.indexOf(p), 4, 0.9f, Eigen::Vector3f::Zero()});
  std::sort(s.occupancy.voxels.begin(), s.occupancy.voxels.end(),
            [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
  if (masked) {
    s.occupancy.observed_mask.assign(size_t((f.grid.numVoxels() + 7) / 8), 0);
    for (const auto& p : observed) setBit(s.occupancy.observed_mask, *f.grid.indexOf(p));
  }
  f.steps.push_back(std::move(s));
  return f;
}

const Eigen::Vector3f kObserved(10.1f, 0.1f, -1.1f);  // a cell the sensor saw empty
const Eigen::Vector3f kHidden(20.1f, 0.1f, -1.1f);    // behind the car: never seen
const Eigen::Vector3f kCar(15.1f, 0.1f, -1.1f);       // reported, but left out of the mask

std::vector<Eigen::Vector3d> probes() {
  return {kObserved.cast<double>(), kHidden.cast<double>(), kCar.cast<double>()};
}

}  // namespace

TEST(UnknownSpace, MaskedFrameLeavesUnobservedCellsUnknown) {
  TimeLayeredMap map(MapParams{});  // the default 0.2 m map: coarse cells are resampled
  ASSERT_TRUE(validateFrame(coarseFrame(0.0, {kCar}, {kObserved}, true), FrameLimits{}).ok());
  map.fuse(coarseFrame(0.0, {kCar}, {kObserved}, true));
  const auto a = map.query(probes(), 0.0);
  EXPECT_EQ(a[0].state, VoxelState::kFree);
  const FusionParams fp;
  EXPECT_NEAR(a[0].probability, sigmoid(std::max(fp.clamp_min, float(fp.weight(0)) * logit(0.1f))), 1e-5f);
  EXPECT_EQ(a[1].state, VoxelState::kUnknown);
  EXPECT_EQ(a[2].state, VoxelState::kOccupied)
      << "a reported voxel counts as observed whatever the mask says";
  EXPECT_EQ(a[2].cls, 4);
  // Every map voxel of the hidden coarse cell (0.512 m over 0.2 m voxels) is unknown, not only one.
  for (float dx : {-0.2f, 0.0f, 0.2f})
    for (float dy : {-0.2f, 0.0f, 0.2f})
      EXPECT_EQ(map.query({(kHidden + Eigen::Vector3f(dx, dy, 0)).cast<double>()}, 0.0)[0].state,
                VoxelState::kUnknown);
}

TEST(UnknownSpace, FrameWithoutMaskStillCoversItsWholeGrid) {
  TimeLayeredMap map(MapParams{});
  map.fuse(coarseFrame(0.0, {kCar}, {}, false));
  const auto a = map.query(probes(), 0.0);
  EXPECT_EQ(a[0].state, VoxelState::kFree);
  EXPECT_EQ(a[1].state, VoxelState::kFree);
  EXPECT_EQ(a[2].state, VoxelState::kOccupied);
}

TEST(UnknownSpace, UnobservedCellsKeepWhatEarlierFramesSaid) {
  MapParams params;
  TimeLayeredMap map(params);
  // Frame 1 sees everything (the car included); frame 2 sees only kObserved.
  map.fuse(coarseFrame(0.0, {kCar}, {}, false));
  const auto before = map.query(probes(), 0.0);
  map.fuse(coarseFrame(0.0, {}, {kObserved}, true));
  const auto after = map.query(probes(), 0.0);
  const FusionParams& fp = params.fusion;
  const float w = float(fp.weight(0));
  // Observed again: one more free update.
  EXPECT_NEAR(logit(after[0].probability),
              std::max(fp.clamp_min, float(fp.forgetting) * logit(before[0].probability) + w * logit(0.1f)),
              1e-3f);
  // Not observed by frame 2: exactly as frame 1 left them, the stored car leaf too.
  EXPECT_EQ(after[1].state, VoxelState::kFree);
  EXPECT_FLOAT_EQ(after[1].probability, before[1].probability);
  EXPECT_EQ(after[2].state, VoxelState::kOccupied);
  EXPECT_FLOAT_EQ(after[2].probability, before[2].probability);
  // Frame 3 observes the car's cell empty: now it gets its free-space update.
  map.fuse(coarseFrame(0.0, {}, {kObserved, kCar}, true));
  const auto third = map.query(probes(), 0.0);
  EXPECT_LT(third[2].probability, after[2].probability);
}

TEST(UnknownSpace, InterpolationIsUnknownWhereOneLayerDidNotObserve) {
  TimeLayeredMap map(MapParams{});
  ForecastFrame f = coarseFrame(0.0, {}, {kObserved, kHidden}, true);
  ForecastStep s1 = coarseFrame(0.0, {}, {kObserved}, true).steps[0];
  s1.j = 1;
  f.steps.push_back(s1);
  map.fuse(f);
  const auto a = map.query(probes(), 0.25);
  EXPECT_EQ(a[0].state, VoxelState::kFree);
  EXPECT_EQ(a[1].state, VoxelState::kUnknown);
  EXPECT_EQ(map.query(probes(), 0.0)[1].state, VoxelState::kFree);
}

// The map trusts validated frames: validation must refuse masks of any other length.
TEST(UnknownSpace, ValidationRefusesMasksOfTheWrongSize) {
  ForecastFrame f = coarseFrame(0.0, {kCar}, {kObserved}, true);
  ASSERT_TRUE(validateFrame(f, FrameLimits{}).ok());
  f.steps[0].occupancy.observed_mask.pop_back();
  Validation v = validateFrame(f, FrameLimits{});
  EXPECT_EQ(v.reason, RejectReason::kSizeMismatch);
  EXPECT_NE(v.message.find("observed_mask"), std::string::npos) << v.message;
  f.steps[0].occupancy.observed_mask.clear();  // empty: the whole grid, as before masks existed
  EXPECT_TRUE(validateFrame(f, FrameLimits{}).ok());

  ObservedFrame o;
  o.grid = GridSpec::coarse();
  o.occupancy.observed_mask.assign(size_t((o.grid.numVoxels() + 7) / 8), 0xFF);
  EXPECT_TRUE(validateObserved(o, FrameLimits{}).ok());
  o.occupancy.observed_mask.push_back(0);
  v = validateObserved(o, FrameLimits{});
  EXPECT_EQ(v.reason, RejectReason::kSizeMismatch);
  EXPECT_NE(v.message.find("observed_mask"), std::string::npos) << v.message;
}
