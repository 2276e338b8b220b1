// Box and flow queries on the demo scene's oracle forecast, whose future is known exactly.

#include <gtest/gtest.h>

#include "occ4d/model/classes.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/server/time_layered_map.hpp"

using namespace occ4d;
using namespace occ4d::server;

namespace {

class DemoSceneMap : public ::testing::TestWithParam<GridSpec> {
 protected:
  void SetUp() override {
    MapParams params;
    params.resolution = 0.2;  // coarse frames are resampled onto the fine map
    map = std::make_unique<TimeLayeredMap>(params);
    scene = scene::BoxScene::demo();
    map->fuse(scene.forecast(0.0, 6, 0.5, GetParam(), "oracle", 0));
  }
  scene::BoxScene scene;
  std::unique_ptr<TimeLayeredMap> map;
};

TEST_P(DemoSceneMap, LeadCarIsWhereItWillBe) {
  const scene::MovingBox& car = scene.boxes[0];
  for (double t : {0.0, 1.0, 2.5}) {
    const Eigen::Vector2d c = car.centerAt(t);
    const auto a = map->query({{c.x(), c.y(), -1.0}, {c.x() + 4.0, c.y(), -1.0}}, t);
    EXPECT_EQ(a[0].state, VoxelState::kOccupied) << "t = " << t;
    EXPECT_EQ(a[0].cls, uint8_t(SemanticClass::kCar));
    EXPECT_EQ(a[1].state, VoxelState::kFree) << "just ahead of the car at t = " << t;
  }
}

TEST_P(DemoSceneMap, BoxQueryReturnsTheCarsVoxels) {
  const Eigen::Vector2d c = scene.boxes[0].centerAt(1.0);
  bool truncated = true;
  const auto voxels = map->box(Eigen::AlignedBox3d(Eigen::Vector3d(c.x() - 3, c.y() - 2, -1.4),
                                                   Eigen::Vector3d(c.x() + 3, c.y() + 2, 0)),
                               1.0, 100000, &truncated);
  EXPECT_FALSE(truncated);
  ASSERT_FALSE(voxels.empty());
  for (const auto& v : voxels) {
    EXPECT_EQ(v.cls, uint8_t(SemanticClass::kCar));
    EXPECT_LT(std::abs(v.center_world.x() - c.x()),
              2.2f + GetParam().voxel_size.x() + float(map->params().resolution));
  }
  map->box(Eigen::AlignedBox3d(Eigen::Vector3d(c.x() - 3, c.y() - 2, -1.4),
                               Eigen::Vector3d(c.x() + 3, c.y() + 2, 0)),
           1.0, 5, &truncated);
  EXPECT_TRUE(truncated);
}

TEST_P(DemoSceneMap, FlowPointsBackAndFollowingItFindsTheFuture) {
  const scene::MovingBox& car = scene.boxes[0];  // +x at 8 m/s
  const Eigen::Vector2d c = car.centerAt(0.5);
  const auto f = map->flow({{c.x(), c.y(), -1.0}}, 0.5, 1.5);
  ASSERT_EQ(f[0].at.state, VoxelState::kOccupied);
  EXPECT_LT(f[0].at.flow_world.x(), -3.0f);  // back along the motion: 8 m/s * 0.5 s = 4 m
  EXPECT_NEAR(f[0].velocity_world.x(), 8.0f, 1.0f);
  ASSERT_TRUE(f[0].future_valid);
  const Eigen::Vector2d expected = car.centerAt(2.0);
  EXPECT_NEAR(f[0].future_position.x(), expected.x(), 0.6);
  EXPECT_NEAR(f[0].future_position.y(), expected.y(), 0.6);

  const scene::MovingBox& ped = scene.boxes[2];  // +y at 1.4 m/s
  const Eigen::Vector2d pc = ped.centerAt(0.0);
  const auto g = map->flow({{pc.x(), pc.y(), -1.0}}, 0.0, 2.0);
  ASSERT_EQ(g[0].at.state, VoxelState::kOccupied);
  EXPECT_EQ(g[0].at.cls, uint8_t(SemanticClass::kPedestrian));
  EXPECT_TRUE(g[0].future_valid);
  EXPECT_NEAR(g[0].future_position.y(), ped.centerAt(2.0).y(), 0.6);
}

INSTANTIATE_TEST_SUITE_P(BothGrids, DemoSceneMap, ::testing::Values(GridSpec::coarse(), GridSpec::fine()),
                         [](const auto& info) {
                           return info.index == 0 ? std::string("coarse") : std::string("fine");
                         });

}  // namespace
