// Frames of a continuous drive, as occ4d-sim --publish sends them: valid, deterministic, in the
// ego frame of their own time, and the world stays populated along the drive.
#include <gtest/gtest.h>

#include "occ4d/model/classes.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/sim/live_drive.hpp"

using namespace occ4d;
using namespace occ4d::sim;

TEST(LiveDrive, FramesAreValidDeterministicAndFollowTheEgo) {
  SequenceParams p;
  p.scene.layout = RoadLayout::kStraight;
  p.scene.ego_speed_min = 6.0;  // a drive that moves: nobody crossing in front
  p.scene.max_pedestrians = 0;
  const LiveDrive d(p, 3, 0, 10.0);
  ASSERT_EQ(d.steps(), 21);
  const FrameLimits limits;
  const ObservedFrame first = d.observed(0), last = d.observed(20);
  EXPECT_TRUE(validateObserved(first, limits).ok()) << validateObserved(first, limits).message;
  EXPECT_TRUE(validateObserved(last, limits).ok());
  EXPECT_DOUBLE_EQ(last.stamp, 10.0);
  std::string speeds;
  for (int k = 0; k < d.steps(); k += 2) speeds += std::to_string(d.scene().egoAt(k * d.dt()).speed) + " ";
  EXPECT_GT((last.T_world_ego.translation() - first.T_world_ego.translation()).norm(), 20.0)
      << "ego speeds " << speeds;
  // Each frame is in its own ego frame: the road is under the ego at every step.
  for (const ObservedFrame* f : {&first, &last}) {
    bool road_below = false;
    for (const auto& v : f->occupancy.voxels) {
      const Eigen::Vector3f c = f->grid.centerOfIndex(v.index);
      if (std::abs(c.x()) < 3.f && std::abs(c.y()) < 1.f &&
          v.cls == uint8_t(SemanticClass::kDriveableSurface))
        road_below = true;
    }
    EXPECT_TRUE(road_below);
  }
  // The static world is there at the end of the drive too.
  const ForecastFrame late = d.oracle(18, 4, "sim", 1);
  ASSERT_EQ(late.steps.size(), 3u);  // steps past the end of the drive are left out
  EXPECT_TRUE(validateFrame(late, limits).ok()) << validateFrame(late, limits).message;
  bool buildings = false;
  for (const auto& v : late.steps[0].occupancy.voxels)
    buildings = buildings || v.cls == uint8_t(SemanticClass::kManmade) ||
                v.cls == uint8_t(SemanticClass::kVegetation);
  EXPECT_TRUE(buildings);
  // Same drive, same frames.
  const LiveDrive again(p, 3, 0, 10.0);
  const ObservedFrame a = d.observed(7), b = again.observed(7);
  ASSERT_EQ(a.occupancy.voxels.size(), b.occupancy.voxels.size());
  for (size_t i = 0; i < a.occupancy.voxels.size(); ++i) {
    EXPECT_EQ(a.occupancy.voxels[i].index, b.occupancy.voxels[i].index);
    EXPECT_EQ(a.occupancy.voxels[i].flow, b.occupancy.voxels[i].flow);
  }
  const ForecastFrame o = d.oracle(5, 4, "sim", 2);
  ASSERT_EQ(o.steps.size(), 5u);
  EXPECT_DOUBLE_EQ(o.stamp, 2.5);
  EXPECT_TRUE(validateFrame(o, limits).ok());
}
