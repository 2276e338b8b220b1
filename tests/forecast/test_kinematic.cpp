// The kinematic forecaster on scenes with exact ground truth: a turning car rolled out along its
// arc, flow consistent with the motion, static structure kept in the world frame, occlusions.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <map>
#include <set>

#include "occ4d/forecast/ego_windows.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/model/validation.hpp"
#include "scene.hpp"

namespace occ4d::forecast {
namespace {

using test::Actor;
using test::Box;

const double kDt = 0.5;

// A car on a circle of radius 25 m around (5, 25) at 8 m/s, counter-clockwise; at t = 0 it is
// at (5, 0) heading +x.
Box arcCar(double t) {
  const double R = 25.0, w = 8.0 / R, a = w * t;
  Box b;
  b.centre_world = {5.0 + R * std::sin(a), 25.0 - R * std::cos(a)};
  b.yaw = a;
  return b;
}

// The ego drives straight along +x at 5 m/s (so frames differ and world transforms matter).
Eigen::Isometry3d egoStraight(double t) { return test::planarPose(5.0 * t, -6.0, 0.0); }

std::vector<uint32_t> movableCells(const OccupancyGrid& occ, float min_p) {
  std::vector<uint32_t> cells;
  for (const auto& v : occ.voxels)
    if (isMovableClass(v.cls) && v.probability >= min_p) cells.push_back(v.index);
  return cells;
}

double yawOfCells(const std::vector<uint32_t>& cells, const GridSpec& g) {
  // Principal axis of the xy footprint.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (uint32_t c : cells) mean += g.centerOfIndex(c).head<2>().cast<double>();
  mean /= double(cells.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (uint32_t c : cells) {
    const Eigen::Vector2d d = g.centerOfIndex(c).head<2>().cast<double>() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const Eigen::Vector2d axis = es.eigenvectors().col(1);
  return std::atan2(axis.y(), axis.x());
}

double axisDiff(double a, double b) {  // modulo pi: a principal axis has no direction
  double d = std::fmod(std::abs(a - b), M_PI);
  return std::min(d, M_PI - d);
}

class KinematicGrid : public ::testing::TestWithParam<GridSpec> {
 protected:
  GridSpec grid() const { return GetParam(); }
  double tol() const { return grid().voxel_size.x() * 1.5; }  // m, position tolerance
};

TEST_P(KinematicGrid, TurningCarIsRolledOutAlongItsArc) {
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.frame.steps.size(), 5u);
  ASSERT_EQ(r.instances.size(), 1u);
  const InstanceForecast& inst = r.instances[0];
  EXPECT_EQ(inst.cls, 4);
  EXPECT_EQ(inst.observed_frames, 3);
  EXPECT_NEAR(inst.velocity_ego.norm(), 8.0, 0.3);
  EXPECT_NEAR(inst.yaw_rate, 8.0 / 25.0, 0.05);
  const Eigen::Isometry3d T_ego0_world = history.back().T_world_ego.inverse();
  for (uint32_t j = 1; j <= 4; ++j) {
    const Box truth = arcCar(j * kDt);
    const Eigen::Vector3d c_true = T_ego0_world * truth.centre3();
    const auto cells = movableCells(r.frame.steps[j].occupancy, 0.5f);
    ASSERT_FALSE(cells.empty()) << "step " << j;
    const auto mean = test::meanOf(r.frame.steps[j].occupancy.voxels, grid(), [](const VoxelReport& v) {
      return isMovableClass(v.cls) && v.probability >= 0.5f;
    });
    EXPECT_LT((*mean - c_true).head<2>().norm(), tol()) << "step " << j;
    EXPECT_LT(axisDiff(yawOfCells(cells, grid()), truth.yaw), 0.08) << "step " << j;
    // The core of the forecast overlaps the true box well; the spread keeps it from collapsing.
    const auto truth_cells = test::boxCells(grid(), history.back().T_world_ego, truth);
    EXPECT_GT(test::iou(cells, truth_cells), 0.5) << "step " << j;
    // The instance's own future centre follows the arc.
    EXPECT_LT((inst.future_centres_ego[j] - c_true).head<2>().norm(), tol()) << "step " << j;
  }
}

TEST_P(KinematicGrid, FutureFlowPointsAtThePreviousStepsCentre) {
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  const Eigen::Isometry3d T_ego0_world = history.back().T_world_ego.inverse();
  for (uint32_t j = 1; j <= 4; ++j) {
    const Eigen::Vector3d prev_true = T_ego0_world * arcCar((j - 1) * kDt).centre3();
    int n = 0;
    for (const auto& v : r.frame.steps[j].occupancy.voxels) {
      if (!isMovableClass(v.cls) || v.probability < 0.5f) continue;
      const Eigen::Vector3d target = grid().centerOfIndex(v.index).cast<double>() + v.flow.cast<double>();
      EXPECT_LT((target - prev_true).head<2>().norm(), tol()) << "step " << j;
      ++n;
    }
    EXPECT_GT(n, 0);
  }
}

TEST_P(KinematicGrid, PresentIsReEmittedAndStaticStaysInTheWorld) {
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  const ObservedFrame& present = history.back();
  EXPECT_DOUBLE_EQ(r.frame.stamp, present.stamp);
  EXPECT_TRUE(r.frame.T_world_ego.isApprox(present.T_world_ego));
  // j = 0 is the observation itself, flow included.
  std::map<uint32_t, VoxelReport> obs;
  for (const auto& v : present.occupancy.voxels) obs[v.index] = v;
  ASSERT_EQ(r.frame.steps[0].occupancy.voxels.size(), obs.size());
  for (const auto& v : r.frame.steps[0].occupancy.voxels) {
    ASSERT_TRUE(obs.count(v.index));
    EXPECT_EQ(v.cls, obs[v.index].cls);
    EXPECT_FLOAT_EQ(v.probability, obs[v.index].probability);
    EXPECT_LT((v.flow - obs[v.index].flow).norm(), 1e-5f);
  }
  // Static voxels are the same at every step (the present ego frame is fixed in the world) ...
  std::set<uint32_t> static_now;
  for (const auto& v : present.occupancy.voxels)
    if (isStaticClass(v.cls)) static_now.insert(v.index);
  for (const auto& step : r.frame.steps) {
    std::set<uint32_t> s;
    for (const auto& v : step.occupancy.voxels)
      if (isStaticClass(v.cls)) s.insert(v.index);
    EXPECT_EQ(s, static_now) << "step " << step.j;
  }
  // ... and the car's old place is vacated.
  const auto car_now = test::boxCells(grid(), present.T_world_ego, arcCar(0.0));
  std::set<uint32_t> step4;
  for (const auto& v : r.frame.steps[4].occupancy.voxels) step4.insert(v.index);
  for (uint32_t c : car_now) EXPECT_FALSE(step4.count(c));
  // Output is a valid frame without duplicate cells.
  EXPECT_TRUE(validateFrame(r.frame, FrameLimits{}).ok()) << validateFrame(r.frame, FrameLimits{}).message;
  for (const auto& step : r.frame.steps) {
    std::set<uint32_t> seen;
    for (const auto& v : step.occupancy.voxels) EXPECT_TRUE(seen.insert(v.index).second);
  }
}

TEST_P(KinematicGrid, StaticPoleInEgoWindowsIsWhereTheFutureEgoSeesIt) {
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  const auto windows = egoWindows(r, grid());
  ASSERT_EQ(windows.size(), 5u);
  const Eigen::Vector3d pole_world(12.0, -8.0, 0.2);
  for (uint32_t j = 0; j <= 4; ++j) {
    // No action: the ego keeps its 5 m/s along +x.
    EXPECT_NEAR(r.T_world_ego_future[j].translation().x(), 5.0 * j * kDt, 1e-6);
    const auto mean =
        test::meanOf(windows[j].occupancy.voxels, grid(), [](const VoxelReport& v) { return v.cls == 15; });
    ASSERT_TRUE(mean);
    const Eigen::Vector3d expected = r.T_world_ego_future[j].inverse() * pole_world;
    EXPECT_LT((*mean - expected).head<2>().norm(), tol()) << "window " << j;
  }
}

TEST_P(KinematicGrid, ObjectMissingInAMiddleFrameIsOneTrackNotTwo) {
  // Hidden in history frame 1 of 0..2; the present flow still points at the (unseen) centre there.
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {1}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  EXPECT_EQ(r.instances[0].observed_frames, 2);
  EXPECT_NEAR(r.instances[0].velocity_ego.norm(), 8.0, 0.4);
  const Eigen::Vector3d c4 = history.back().T_world_ego.inverse() * arcCar(4 * kDt).centre3();
  EXPECT_LT((r.instances[0].future_centres_ego[4] - c4).head<2>().norm(), 3 * tol());
}

TEST_P(KinematicGrid, ObjectOccludedNowIsCarriedForwardNotDropped) {
  // Seen in frames 0 and 1, hidden in the present frame 2.
  const auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {2}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  EXPECT_FALSE(r.instances[0].seen_at_present);
  const Eigen::Isometry3d T_ego0_world = history.back().T_world_ego.inverse();
  // Step 0 is the present, which observed its whole grid and saw no car: no ghost there.
  EXPECT_FALSE(test::meanOf(r.frame.steps[0].occupancy.voxels, grid(), [](const VoxelReport& v) {
    return isMovableClass(v.cls);
  })) << "a carried-forward object drawn where the present saw nothing";
  for (uint32_t j = 1; j <= 4; ++j) {
    const auto mean = test::meanOf(r.frame.steps[j].occupancy.voxels, grid(), [](const VoxelReport& v) {
      return isMovableClass(v.cls) && v.probability >= 0.3f;
    });
    ASSERT_TRUE(mean) << "step " << j;
    const Eigen::Vector3d c_true = T_ego0_world * arcCar(j * kDt).centre3();
    // Two frames give a straight-line estimate; the arc bends away a little over 2.5 s.
    EXPECT_LT((*mean - c_true).head<2>().norm(), 1.0 + tol()) << "step " << j;
    float p_max = 0.0f;
    for (const auto& v : r.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls)) p_max = std::max(p_max, v.probability);
    EXPECT_LT(p_max, 0.95f) << "an unseen object is less certain";
  }
}

TEST_P(KinematicGrid, ObjectOccludedNowStaysAtThePresentWhereThePresentDidNotLook) {
  // As above, but the present frame carries an observed-cell mask that leaves the car's cells
  // unobserved (it is behind something): there step 0 keeps the carried-forward car.
  auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{arcCar, {2}}});
  ObservedFrame& present = history.back();
  const GridSpec& g = present.grid;
  present.occupancy.observed_mask.assign(size_t((g.numVoxels() + 7) / 8), 0xff);
  const Eigen::Vector3d c_now = present.T_world_ego.inverse() * arcCar(0.0).centre3();
  for (int64_t i = 0; i < g.numVoxels(); ++i) {
    const Eigen::Vector3f p = g.centerOfIndex(uint32_t(i));
    if ((p.head<2>().cast<double>() - c_now.head<2>()).norm() < 4.0)
      present.occupancy.observed_mask[size_t(i >> 3)] &= uint8_t(~(1u << (i & 7)));
  }
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  const auto mean0 = test::meanOf(r.frame.steps[0].occupancy.voxels, grid(), [](const VoxelReport& v) {
    return isMovableClass(v.cls) && v.probability >= 0.3f;
  });
  ASSERT_TRUE(mean0);
  EXPECT_LT((*mean0 - c_now).head<2>().norm(), 1.0 + tol());
}

// A one-sided LiDAR view: only the voxels within `depth` m of the box face nearest the ego (the
// face whose outward normal points most towards the ego's position).
std::vector<VoxelReport> frontFace(const ObservedFrame& f, const Box& b, double depth) {
  std::vector<VoxelReport> out;
  const Eigen::Vector2d ego = f.T_world_ego.translation().head<2>();
  const Eigen::Vector2d to_ego = Eigen::Rotation2Dd(-b.yaw) * (ego - b.centre_world);  // box frame
  const bool along_x = std::abs(to_ego.x()) / b.size.x() >= std::abs(to_ego.y()) / b.size.y();
  for (const VoxelReport& v : f.occupancy.voxels) {
    if (!isMovableClass(v.cls)) {
      out.push_back(v);
      continue;
    }
    const Eigen::Vector2d p = (f.T_world_ego * f.grid.centerOfIndex(v.index).cast<double>()).head<2>();
    const Eigen::Vector2d d = Eigen::Rotation2Dd(-b.yaw) * (p - b.centre_world);
    const double face = along_x ? 0.5 * b.size.x() - std::copysign(1.0, to_ego.x()) * d.x()
                                : 0.5 * b.size.y() - std::copysign(1.0, to_ego.y()) * d.y();
    if (face <= depth) out.push_back(v);
  }
  return out;
}

// Issue 12: an oncoming car first seen in the history's first frame, whose flow there points at
// its own (box) centre, seen from the front only. Its speed must come from the flow votes (box
// centres), not from the mean of a one-sided view; the old time assignment halved it.
TEST_P(KinematicGrid, FirstSightingOfAOneSidedOncomingCarGivesItsFullSpeed) {
  auto oncoming = [](double t) {
    Box b;
    b.centre_world = {30.0 - 9.7 * t, 3.5};
    b.yaw = M_PI;
    return b;
  };
  auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {});
  for (int k = 0; k < 3; ++k) {
    ObservedFrame& f = history[size_t(k)];
    const double t = (k - 2) * kDt;
    // First sighting at k = 0: flow to its own centre; later frames: to the centre a frame ago.
    test::addBox(f, oncoming(t), k == 0 ? oncoming(t).centre3() : oncoming(t - kDt).centre3());
    f.occupancy.voxels = frontFace(f, oncoming(t), 0.8);
  }
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  const Eigen::Vector2d v_true =
      (history.back().T_world_ego.linear().transpose() * Eigen::Vector3d(-9.7, 0, 0)).head<2>();
  EXPECT_LT((r.instances[0].velocity_ego - v_true).norm(), 0.5) << r.instances[0].velocity_ego.transpose();
  const Eigen::Vector3d c4 = history.back().T_world_ego.inverse() * oncoming(4 * kDt).centre3();
  EXPECT_LT((r.instances[0].future_centres_ego[4] - c4).head<2>().norm(), 2 * tol());
}

// Issue 12: a parked truck at the grid's edge, first seen in the history's second frame (its
// flow pointing at its own centre, which lies outside the grid), the ego driving towards it so
// that more of it enters the grid each frame. The mean of its seen voxels moves; it does not.
TEST_P(KinematicGrid, ParkedTruckCutOffByTheGridEdgeGetsNoMotion) {
  const GridSpec g = grid();
  const double edge_x = double(g.maxCorner().x());
  auto parked = [edge_x](double) {
    Box b;
    b.cls = 10;  // truck
    b.size = {10.0, 2.5, 3.0};
    b.centre_world = {edge_x + 1.0, 6.0};  // world; the ego is at x = -2.5 and 0 when it sees it
    return b;
  };
  const auto history = test::makeHistory(g, 3, kDt, egoStraight, {Actor{parked, {0}}});
  // Seen twice, each time cut off differently.
  size_t n1 = 0, n2 = 0;
  for (const auto& v : history[1].occupancy.voxels) n1 += v.cls == 10;
  for (const auto& v : history[2].occupancy.voxels) n2 += v.cls == 10;
  ASSERT_GT(n1, 0u);
  ASSERT_GT(n2, n1);
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, g, r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  EXPECT_LT(r.instances[0].velocity_ego.norm(), 0.3) << r.instances[0].velocity_ego.transpose();
  // Its voxels stay where they are in the world: step 4's truck cells are step 0's.
  std::vector<uint32_t> c0, c4;
  for (const auto& v : r.frame.steps[0].occupancy.voxels)
    if (v.cls == 10 && v.probability >= 0.3f) c0.push_back(v.index);
  for (const auto& v : r.frame.steps[4].occupancy.voxels)
    if (v.cls == 10 && v.probability >= 0.3f) c4.push_back(v.index);
  EXPECT_GT(test::iou(c0, c4), 0.9);
}

// A parked car seen twice, first whole, then only one side (an occluder moved in), its flow
// pointing at its box centre: the mean of its voxels moves, it does not.
TEST_P(KinematicGrid, ParkedCarSeenTwiceFromAChangingViewGetsNoMotion) {
  auto parked = [](double) {
    Box b;
    b.centre_world = {6.0, -2.5};
    return b;
  };
  auto history = test::makeHistory(grid(), 3, kDt, egoStraight, {Actor{parked, {0}}});
  history[1].occupancy.voxels = frontFace(history[1], parked(0), 2.0);  // all of it
  history[2].occupancy.voxels = frontFace(history[2], parked(0), 0.5);  // one side
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  EXPECT_LT(r.instances[0].velocity_ego.norm(), 0.3) << r.instances[0].velocity_ego.transpose();
}

TEST_P(KinematicGrid, NewlySeenObjectMovesWithItsFlow) {
  // A single frame: the flow alone says the car came from 4 m behind (8 m/s over 0.5 s).
  auto straight = [](double t) {
    Box b;
    b.centre_world = {8.0 * t, 10.0};
    return b;
  };
  const auto history = test::makeHistory(grid(), 1, kDt, egoStraight, {Actor{straight, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  // One frame: the present centre is a voxel mean, good to about half a voxel over 0.5 s.
  const double tol_v = 0.5 * grid().voxel_size.x() / kDt;
  EXPECT_NEAR(r.instances[0].velocity_ego.x(), 8.0, tol_v);
  EXPECT_NEAR(r.instances[0].velocity_ego.y(), 0.0, tol_v);
}

TEST_P(KinematicGrid, ObjectWithoutAnyMotionEvidenceStaysAndFades) {
  auto parked = [](double) {
    Box b;
    b.centre_world = {15.0, 10.0};
    return b;
  };
  const auto history =
      test::makeHistory(grid(), 1, kDt, egoStraight, {Actor{parked, {}, /*with_flow=*/false}});
  KinematicForecaster fc;
  ForecastResult r;
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, grid(), r).ok());
  ASSERT_EQ(r.instances.size(), 1u);
  float prev = 2.0f;
  for (const auto& step : r.frame.steps) {
    float p = 0.0f;
    size_t n = 0;
    for (const auto& v : step.occupancy.voxels)
      if (isMovableClass(v.cls)) p = std::max(p, v.probability), ++n;
    EXPECT_GT(n, 0u);
    EXPECT_LT(p, prev);
    prev = p;
  }
}

TEST(KinematicCrossGrid, FineHistoryToCoarseForecast) {
  const auto history = test::makeHistory(GridSpec::fine(), 3, kDt, egoStraight, {Actor{arcCar, {}}});
  KinematicForecaster fc;
  ForecastResult r;
  const GridSpec coarse = GridSpec::coarse();
  ASSERT_TRUE(fc.forecast(history, {}, Horizon{4, kDt}, coarse, r).ok());
  EXPECT_EQ(r.frame.grid, coarse);
  EXPECT_TRUE(validateFrame(r.frame, FrameLimits{}).ok());
  const Eigen::Isometry3d T_ego0_world = history.back().T_world_ego.inverse();
  for (uint32_t j = 0; j <= 4; ++j) {
    std::set<uint32_t> seen;
    for (const auto& v : r.frame.steps[j].occupancy.voxels) EXPECT_TRUE(seen.insert(v.index).second);
    const auto mean = test::meanOf(r.frame.steps[j].occupancy.voxels, coarse, [](const VoxelReport& v) {
      return isMovableClass(v.cls) && v.probability >= 0.5f;
    });
    ASSERT_TRUE(mean);
    EXPECT_LT((*mean - T_ego0_world * arcCar(j * kDt).centre3()).head<2>().norm(), 0.8);
  }
}

TEST(KinematicRequest, BadRequestsSayWhy) {
  KinematicForecaster fc;
  ForecastResult r;
  EXPECT_FALSE(fc.forecast({}, {}, Horizon{}, GridSpec::coarse(), r).ok());
  auto h = test::makeHistory(GridSpec::coarse(), 2, kDt, egoStraight, {});
  h[1].stamp = h[0].stamp;
  const Status st = fc.forecast(h, {}, Horizon{}, GridSpec::coarse(), r);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message.find("stamps"), std::string::npos) << st.message;
  h = test::makeHistory(GridSpec::coarse(), 2, kDt, egoStraight, {});
  EXPECT_FALSE(fc.forecast(h, {}, Horizon{0, kDt}, GridSpec::coarse(), r).ok());
  VoxelReport outside;
  outside.index = uint32_t(GridSpec::coarse().numVoxels());
  outside.cls = 4;
  // In the present (re-emitted): rejected. In an older frame: skipped, the forecast goes on.
  h[1].occupancy.voxels.push_back(outside);
  EXPECT_FALSE(fc.forecast(h, {}, Horizon{}, GridSpec::coarse(), r).ok());
  h[1].occupancy.voxels.pop_back();
  h[0].occupancy.voxels.push_back(outside);
  EXPECT_TRUE(fc.forecast(h, {}, Horizon{}, GridSpec::coarse(), r).ok());
}

INSTANTIATE_TEST_SUITE_P(Grids, KinematicGrid, ::testing::Values(GridSpec::fine(), GridSpec::coarse()),
                         [](const auto& info) { return info.param.dims.x() == 512 ? "fine" : "coarse"; });

}  // namespace
}  // namespace occ4d::forecast
