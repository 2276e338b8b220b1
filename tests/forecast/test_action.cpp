// Action control (Drive-OccWorld "Diverse Action Conditions"): the same history under different
// actions gives different forecasts, through the ego's future poses and ego-centric windows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "occ4d/forecast/ego_motion.hpp"
#include "occ4d/forecast/ego_windows.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/model/classes.hpp"
#include "scene.hpp"

namespace occ4d::forecast {
namespace {

using test::Actor;
using test::Box;

const double kDt = 0.5;

Eigen::Isometry3d egoAt5(double t) { return test::planarPose(5.0 * t, 0.0, 0.0); }

double yawOf(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

TEST(EgoMotion, NoActionContinuesTheEgosOwnArc) {
  // The ego on a circle of radius 20 m at 6 m/s.
  auto ego = [](double t) {
    const double a = 0.3 * t;
    return test::planarPose(20.0 * std::sin(a), 20.0 * (1.0 - std::cos(a)), a);
  };
  const auto h = test::makeHistory(GridSpec::coarse(), 3, kDt, ego, {}, std::nullopt);
  const auto poses = egoFuturePoses(h, {}, Horizon{4, kDt}, {});
  ASSERT_EQ(poses.size(), 5u);
  for (int j = 0; j <= 4; ++j) {
    const Eigen::Isometry3d truth = ego(j * kDt);
    EXPECT_LT((poses[size_t(j)].translation() - truth.translation()).norm(), 1e-6) << j;
    EXPECT_NEAR(yawOf(poses[size_t(j)]), yawOf(truth), 1e-6) << j;
  }
}

TEST(EgoMotion, VelocityCurvatureTrajectoryAndCommand) {
  const auto h = test::makeHistory(GridSpec::coarse(), 2, kDt, egoAt5, {}, std::nullopt);
  const Horizon hz{6, kDt};
  ActionCondition a;
  a.velocity = Eigen::Vector2d(10.0, 0.0);
  auto rel = egoRelativePoses(h, a, hz, {});
  EXPECT_NEAR(rel[6].translation().x(), 30.0, 1e-9);
  EXPECT_NEAR(rel[6].translation().y(), 0.0, 1e-9);

  a = {};
  a.curvature = 0.05;  // with the history's 5 m/s: yaw rate 0.25 rad/s
  rel = egoRelativePoses(h, a, hz, {});
  EXPECT_NEAR(yawOf(rel[4]), 0.25 * 2.0, 1e-9);
  EXPECT_NEAR(rel[4].translation().norm(), 2 * 20.0 * std::sin(0.25), 1e-9);  // chord of the arc

  // A trajectory is chained step by step, each (dx, dy) in the ego frame of the step before.
  a = {};
  const double R = 15.0, dphi = 0.1;  // an arc of radius 15 m, 0.1 rad per step
  const Eigen::Vector2d chord(R * std::sin(dphi), R * (1.0 - std::cos(dphi)));
  a.trajectory.assign(6, chord);
  rel = egoRelativePoses(h, a, hz, {});
  EXPECT_NEAR(yawOf(rel[6]), 0.6, 1e-9);
  EXPECT_NEAR(rel[6].translation().x(), R * std::sin(0.6), 1e-9);
  EXPECT_NEAR(rel[6].translation().y(), R * (1.0 - std::cos(0.6)), 1e-9);

  // A command alone maps to a nominal trajectory: left/right end about 3 m to that side after
  // 3 s (ST-P3 labels past 2 m), forward keeps the current speed straight.
  for (Command c : {Command::kLeft, Command::kForward, Command::kRight}) {
    a = {};
    a.command = c;
    rel = egoRelativePoses(h, a, hz, {});
    const double y = rel[6].translation().y();
    if (c == Command::kLeft) {
      EXPECT_NEAR(y, 3.0, 1e-3);
    }
    if (c == Command::kRight) {
      EXPECT_NEAR(y, -3.0, 1e-3);
    }
    if (c == Command::kForward) {
      EXPECT_NEAR(y, 0.0, 1e-9);
      EXPECT_NEAR(rel[6].translation().x(), 15.0, 1e-9);
    }
  }
}

TEST(EgoMotion, TurnCommandFromStandstillStillTurns) {
  const auto h = test::makeHistory(
      GridSpec::coarse(), 2, kDt, [](double) { return Eigen::Isometry3d::Identity(); }, {}, std::nullopt);
  ActionCondition a;
  a.command = Command::kLeft;
  const auto rel = egoRelativePoses(h, a, Horizon{6, kDt}, {});
  EXPECT_NEAR(rel[6].translation().y(), 3.0, 1e-3);
}

// Pedestrians crossing 25 m ahead of the ego, walking +y at 1.4 m/s.
std::vector<Actor> crossingPedestrians() {
  std::vector<Actor> actors;
  for (int i = 0; i < 3; ++i) {
    actors.push_back(Actor{[i](double t) {
                             Box b;
                             b.cls = 7;
                             b.size = {0.6, 0.6, 1.8};
                             b.centre_world = {25.0 + 1.5 * i, -4.0 + 1.4 * t + 1.2 * i};
                             return b;
                           },
                           {}});
  }
  return actors;
}

TEST(ActionControl, HigherVelocityBringsTheEgoToThePedestriansSooner) {
  const GridSpec g = GridSpec::coarse();
  const auto h = test::makeHistory(g, 3, kDt, egoAt5, crossingPedestrians());
  KinematicForecaster fc;
  ActionCondition slow, fast;
  slow.velocity = Eigen::Vector2d(3.0, 0.0);
  fast.velocity = Eigen::Vector2d(9.0, 0.0);
  ForecastResult rs, rf;
  ASSERT_TRUE(fc.forecast(h, slow, Horizon{4, kDt}, g, rs).ok());
  ASSERT_TRUE(fc.forecast(h, fast, Horizon{4, kDt}, g, rf).ok());
  auto pedAhead = [&](const ForecastResult& r, uint32_t j) {
    const ObservedFrame w = egoWindow(r, j, g);
    return test::meanOf(w.occupancy.voxels, g,
                        [](const VoxelReport& v) { return v.cls == 7 && v.probability >= 0.3f; });
  };
  // The present is the same for both; the future windows are not.
  EXPECT_LT((pedAhead(rs, 0).value() - pedAhead(rf, 0).value()).norm(), 1e-6);
  for (uint32_t j = 1; j <= 4; ++j) {
    const double xs = pedAhead(rs, j).value().x(), xf = pedAhead(rf, j).value().x();
    // 6 m/s more closes 3 m more per step.
    EXPECT_NEAR(xs - xf, 6.0 * j * kDt, 0.6) << "step " << j;
  }
  // The world-frame forecast (what the server fuses) does not depend on the ego's action here...
  EXPECT_EQ(rs.frame.steps[4].occupancy.voxels.size(), rf.frame.steps[4].occupancy.voxels.size());
  // ... but the ego's poses and the windows differ.
  EXPECT_GT((rs.T_world_ego_future[4].translation() - rf.T_world_ego_future[4].translation()).norm(), 11.0);
}

TEST(ActionControl, LeftAndRightCommandsShiftTheFutureWindows) {
  const GridSpec g = GridSpec::coarse();
  const auto h = test::makeHistory(g, 3, kDt, egoAt5, crossingPedestrians(), Eigen::Vector2d(20.0, 0.0));
  KinematicForecaster fc;
  std::map<Command, double> pole_y;
  for (Command c : {Command::kLeft, Command::kForward, Command::kRight}) {
    ActionCondition a;
    a.command = c;
    ForecastResult r;
    ASSERT_TRUE(fc.forecast(h, a, Horizon{6, kDt}, g, r).ok());
    const ObservedFrame w = egoWindow(r, 6, g);
    const auto pole = test::meanOf(w.occupancy.voxels, g, [](const VoxelReport& v) { return v.cls == 15; });
    ASSERT_TRUE(pole) << commandName(c);
    pole_y[c] = pole->y();
  }
  // Going left moves the world to the ego's right in its future window, and vice versa.
  EXPECT_LT(pole_y[Command::kLeft], pole_y[Command::kForward] - 2.0);
  EXPECT_GT(pole_y[Command::kRight], pole_y[Command::kForward] + 2.0);
}

TEST(Factory, BuiltInsByName) {
  const auto names = forecasterNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "kinematic"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "static"), names.end());
  EXPECT_EQ(makeForecaster("kinematic").value()->name(), "kinematic");
  EXPECT_EQ(makeForecaster("static").value()->name(), "static");
  const auto unknown = makeForecaster("onnx");
  EXPECT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message.find("kinematic"), std::string::npos) << unknown.status().message;
}

TEST(StaticBaseline, RepeatsThePresentOnEveryStep) {
  const auto h = test::makeHistory(GridSpec::fine(), 3, kDt, egoAt5, crossingPedestrians());
  const auto fc = makeForecaster("static").value();
  ForecastResult r;
  ASSERT_TRUE(fc->forecast(h, {}, Horizon{4, kDt}, GridSpec::fine(), r).ok());
  ASSERT_EQ(r.frame.steps.size(), 5u);
  for (const auto& s : r.frame.steps) {
    ASSERT_EQ(s.occupancy.voxels.size(), h.back().occupancy.voxels.size());
    for (size_t i = 0; i < s.occupancy.voxels.size(); ++i)
      EXPECT_EQ(s.occupancy.voxels[i].index, h.back().occupancy.voxels[i].index);
  }
  // On another grid: resampled without duplicates.
  ASSERT_TRUE(fc->forecast(h, {}, Horizon{4, kDt}, GridSpec::coarse(), r).ok());
  std::set<uint32_t> seen;
  for (const auto& v : r.frame.steps[2].occupancy.voxels) EXPECT_TRUE(seen.insert(v.index).second);
  EXPECT_FALSE(seen.empty());
}

}  // namespace
}  // namespace occ4d::forecast
