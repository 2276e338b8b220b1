// Instance motion from known tracks, and instances from flow.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "occ4d/forecast/instances.hpp"
#include "occ4d/forecast/motion.hpp"
#include "scene.hpp"

namespace occ4d::forecast {
namespace {

TEST(Motion, StraightTrackGivesItsVelocity) {
  const Eigen::Vector2d v(5.0 * std::cos(0.5), 5.0 * std::sin(0.5));
  std::vector<TrackPoint> track;
  for (int i = 0; i < 3; ++i) track.push_back({0.5 * i, Eigen::Vector2d(3.0, -2.0) + v * 0.5 * i});
  const MotionEstimate m = estimateMotion(track, defaultLimitsForClass(4), {});
  EXPECT_TRUE(m.moving);
  EXPECT_NEAR(m.velocity.x(), v.x(), 1e-9);
  EXPECT_NEAR(m.velocity.y(), v.y(), 1e-9);
  EXPECT_NEAR(m.yaw_rate, 0.0, 1e-9);
}

TEST(Motion, ArcTrackGivesSpeedYawRateAndTangent) {
  // A car on a circle of radius 25 m at 8 m/s: yaw rate 0.32 rad/s.
  const double R = 25.0, s = 8.0, w = s / R;
  std::vector<TrackPoint> track;
  for (int i = 0; i < 4; ++i) {
    const double t = 0.5 * i, a = w * t;
    track.push_back({t, Eigen::Vector2d(R * std::sin(a), R * (1.0 - std::cos(a)))});
  }
  const MotionEstimate m = estimateMotion(track, defaultLimitsForClass(4), {});
  EXPECT_NEAR(m.yaw_rate, w, 1e-9);
  EXPECT_NEAR(m.velocity.norm(), s, 1e-9);
  const double heading_last = w * 1.5;  // tangent of the circle at the last point
  EXPECT_NEAR(std::atan2(m.velocity.y(), m.velocity.x()), heading_last, 1e-9);
}

TEST(Motion, UnevenTimesAfterAGap) {
  // A frame missing in the middle: times 0, 1.0, 1.5.
  const Eigen::Vector2d v(-4.0, 1.0);
  std::vector<TrackPoint> track{{0.0, Eigen::Vector2d::Zero()}, {1.0, v}, {1.5, v * 1.5}};
  const MotionEstimate m = estimateMotion(track, defaultLimitsForClass(4), {});
  EXPECT_NEAR((m.velocity - v).norm(), 0.0, 1e-9);
}

TEST(Motion, ClassLimitsBoundSpeedAndTurnRate) {
  std::vector<TrackPoint> fast{{0.0, {0.0, 0.0}}, {0.5, {5.0, 0.0}}};
  const MotionEstimate ped = estimateMotion(fast, defaultLimitsForClass(7), {});
  EXPECT_NEAR(ped.velocity.norm(), 3.0, 1e-9);  // 10 m/s "pedestrian": clamped to running speed
  // A truck "turning" at 1 rad/s on a 4 m radius (4 m/s) exceeds its curvature bound 0.12 1/m,
  // which allows 0.48 rad/s at that speed (below its yaw-rate bound 0.6 rad/s).
  std::vector<TrackPoint> arc;
  for (int i = 0; i < 3; ++i) {
    const double t = 0.5 * i, a = 1.0 * t, R = 4.0;
    arc.push_back({t, Eigen::Vector2d(R * std::sin(a), R * (1.0 - std::cos(a)))});
  }
  const MotionEstimate truck = estimateMotion(arc, defaultLimitsForClass(10), {});
  EXPECT_NEAR(truck.velocity.norm(), 4.0, 1e-9);
  EXPECT_NEAR(truck.yaw_rate, 0.12 * 4.0, 1e-9);
}

TEST(Motion, StandingStillIsStationaryNotNoise) {
  std::vector<TrackPoint> jitter{{0.0, {0.0, 0.0}}, {0.5, {0.05, -0.02}}, {1.0, {0.01, 0.03}}};
  const MotionEstimate m = estimateMotion(jitter, defaultLimitsForClass(4), {});
  EXPECT_FALSE(m.moving);
  EXPECT_EQ(m.velocity, Eigen::Vector2d::Zero());
}

TEST(Motion, CtrvStepFollowsTheCircle) {
  const PlanarStep s = ctrvStep(M_PI / 2, 0.1, 10.0 * M_PI / 2);  // a quarter circle of radius 10
  EXPECT_NEAR(s.displacement.x(), -10.0, 1e-9);
  EXPECT_NEAR(s.displacement.y(), 10.0, 1e-9);
  EXPECT_NEAR(s.yaw, M_PI / 2, 1e-12);
}

class InstancesTest : public ::testing::TestWithParam<GridSpec> {};

TEST_P(InstancesTest, TouchingCarsAreSeparatedByTheirFlow) {
  ObservedFrame f;
  f.grid = GetParam();
  test::Box a, b;
  a.centre_world = {10.0, 0.0};
  b.centre_world = {10.0, 1.8};  // side by side, touching
  test::addBox(f, a, a.centre3() - Eigen::Vector3d(4.0, 0.0, 0.0));
  test::addBox(f, b, b.centre3() + Eigen::Vector3d(4.0, 0.0, 0.0));  // oncoming
  const FrameInstances fi = extractInstances(f, {});
  ASSERT_EQ(fi.instances.size(), 2u);
  for (const FrameInstance& inst : fi.instances) {
    EXPECT_TRUE(inst.has_flow);
    EXPECT_EQ(inst.cls, 4);
    const bool is_a = inst.centre_ego.y() < 0.9;
    const Eigen::Vector3d expected_vote =
        (is_a ? a.centre3() : b.centre3()) + Eigen::Vector3d(is_a ? -4.0 : 4.0, 0, 0);
    EXPECT_LT((inst.vote_ego - expected_vote).head<2>().norm(), 0.05);
  }
}

TEST_P(InstancesTest, WithoutFlowConnectedComponents) {
  ObservedFrame f;
  f.grid = GetParam();
  test::Box a, b, c;
  a.centre_world = {10.0, 0.0};
  b.centre_world = {10.0, 1.8};   // touching a: one component without flow
  c.centre_world = {-10.0, 5.0};  // far away
  for (const auto* box : {&a, &b, &c}) test::addBox(f, *box, std::nullopt, /*with_flow=*/false);
  const FrameInstances fi = extractInstances(f, {});
  ASSERT_EQ(fi.instances.size(), 2u);
  size_t total = 0;
  for (const auto& inst : fi.instances) {
    EXPECT_FALSE(inst.has_flow);
    total += inst.end - inst.begin;
  }
  EXPECT_EQ(total, f.occupancy.voxels.size());
}

TEST_P(InstancesTest, BoxFillingTurnsASurfaceShellIntoItsBox) {
  // Only the outer shell of a car (as a LiDAR sees it, both long sides and the ends) is given.
  ObservedFrame full, shell;
  full.grid = shell.grid = GetParam();
  test::Box car;
  car.centre_world = {10.0, 3.0};
  car.yaw = 0.0;
  test::addBox(full, car, car.centre3() - Eigen::Vector3d(4.0, 0.0, 0.0));
  std::set<uint32_t> inside;
  for (const auto& v : full.occupancy.voxels) inside.insert(v.index);
  for (const auto& v : full.occupancy.voxels) {
    const Eigen::Vector3i c = full.grid.cellOfIndex(v.index);
    bool boundary = false;
    for (int a = 0; a < 2; ++a)
      for (int d : {-1, 1}) {
        Eigen::Vector3i n = c;
        n[a] += d;
        boundary = boundary || !inside.count(full.grid.linearIndex(n));
      }
    if (boundary) shell.occupancy.voxels.push_back(v);
  }
  ASSERT_LT(shell.occupancy.voxels.size(), full.occupancy.voxels.size());
  const auto filled = fillInstanceBoxes(shell, {});
  std::set<uint32_t> got;
  for (const auto& v : filled) {
    EXPECT_TRUE(got.insert(v.index).second);
    EXPECT_EQ(v.cls, 4);
    // Flow of every filled voxel points at the same centre, the car's centre one frame earlier.
    const Eigen::Vector3d target = shell.grid.centerOfIndex(v.index).cast<double>() + v.flow.cast<double>();
    EXPECT_LT((target - (car.centre3() - Eigen::Vector3d(4.0, 0.0, 0.0))).head<2>().norm(), 0.3);
  }
  EXPECT_EQ(got, inside);
}

INSTANTIATE_TEST_SUITE_P(Grids, InstancesTest, ::testing::Values(GridSpec::fine(), GridSpec::coarse()),
                         [](const auto& info) { return info.param.dims.x() == 512 ? "fine" : "coarse"; });

}  // namespace
}  // namespace occ4d::forecast
