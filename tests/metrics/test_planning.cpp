// Planning L2 (NoAvg / TemAvg) and collision rate with ground-truth-collision exclusion.
#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/metrics/planning.hpp"

using namespace occ4d::metrics;

namespace {
Trajectory straight(int n, double lateral_per_step = 0.0, double scale = 1.0) {
  Trajectory t;
  for (int k = 1; k <= n; ++k) t.push_back({double(k), scale * lateral_per_step * k});
  return t;
}
// 0.5 m cells, centre of cell (ix, iy) at (0.5 ix - 25, 0.5 iy - 25).
BevOccupancy emptyBev() { return BevOccupancy::empty({-25.25, -25.25}, {0.5, 0.5}, 101, 101); }
void occupy(BevOccupancy& b, double x, double y) {
  b.set(int(std::lround((x + 25.0) / 0.5)), int(std::lround((y + 25.0) / 0.5)));
}
}  // namespace

TEST(PlanningL2, NoAvgAndTemAvg) {
  PlanningAccumulator acc(0.5);
  const std::vector<BevOccupancy> bev(6, emptyBev());
  // Errors 0.1, 0.2, ..., 0.6 m at steps 1..6, then 0.2 .. 1.2 m: means 0.15 k.
  ASSERT_TRUE(acc.add(straight(6, 0.1), straight(6), bev).ok());
  ASSERT_TRUE(acc.add(straight(6, 0.2), straight(6), bev).ok());
  const PlanningScores s = acc.scores();
  EXPECT_NEAR(s.l2_noavg.at1, 0.30, 1e-12);  // step 2
  EXPECT_NEAR(s.l2_noavg.at2, 0.60, 1e-12);  // step 4
  EXPECT_NEAR(s.l2_noavg.at3, 0.90, 1e-12);  // step 6
  EXPECT_NEAR(s.l2_temavg.at1, (0.15 + 0.30) / 2, 1e-12);
  EXPECT_NEAR(s.l2_temavg.at2, (0.15 + 0.30 + 0.45 + 0.60) / 4, 1e-12);
  EXPECT_NEAR(s.l2_temavg.at3, 0.15 * 3.5, 1e-12);  // mean of 0.15 * (1..6)
  EXPECT_NEAR(s.l2_noavg.average(), 0.60, 1e-12);
}

TEST(PlanningL2, ShortHorizonLeavesThreeSecondsUndefined) {
  PlanningAccumulator acc(0.5);
  ASSERT_TRUE(acc.add(straight(4, 0.1), straight(4), std::vector<BevOccupancy>(4, emptyBev())).ok());
  const PlanningScores s = acc.scores();
  EXPECT_TRUE(std::isnan(s.l2_noavg.at3));
  EXPECT_NEAR(s.l2_noavg.average(), (0.2 + 0.4) / 2, 1e-12);
}

TEST(PlanningL2, RejectsMismatchedLengths) {
  PlanningAccumulator acc(0.5);
  std::string why;
  why = acc.add(straight(3), straight(4), std::vector<BevOccupancy>(4, emptyBev())).message;
  EXPECT_FALSE(why.empty());
  EXPECT_FALSE(why.empty());
}

TEST(Footprint, RotatedByHeading) {
  BevOccupancy b = emptyBev();
  occupy(b, 0.0, 1.5);                                          // 1.5 m to the left of the origin
  const EgoFootprint fp;                                        // 4.084 x 1.85
  EXPECT_FALSE(footprintCollides(b, {0.0, 0.0}, 0.0, fp));      // half width 0.925 < 1.5
  EXPECT_TRUE(footprintCollides(b, {0.0, 0.0}, M_PI / 2, fp));  // half length 2.042 > 1.5
  EXPECT_TRUE(footprintCollides(b, {0.0, 0.7}, 0.0, fp));       // 0.8 < 0.925
  const auto yaw = trajectoryHeadings({{0.0, 1.0}, {0.0, 2.0}, {0.0, 2.0}});
  EXPECT_NEAR(yaw[0], M_PI / 2, 1e-12);
  EXPECT_NEAR(yaw[2], M_PI / 2, 1e-12);  // no motion keeps the heading
}

TEST(Collision, CountsPlannedHitsButNotStepsWhereTheGroundTruthCollides) {
  PlanningAccumulator acc(0.5);
  const Trajectory gt = straight(4);  // (1,0) (2,0) (3,0) (4,0)
  // Sample 1: an obstacle 3 m left of step 2; the plan swerves left into it at step 2 only.
  std::vector<BevOccupancy> b1(4, emptyBev());
  occupy(b1[1], 2.0, 3.0);
  Trajectory p1 = gt;
  p1[1] = {2.0, 3.0};
  // Sample 2: an obstacle on the ground-truth path at step 2: the plan hits it too, but that step
  // is excluded (the ground truth collides).
  std::vector<BevOccupancy> b2(4, emptyBev());
  occupy(b2[1], 2.0, 0.0);
  ASSERT_TRUE(acc.add(p1, gt, b1).ok());
  ASSERT_TRUE(acc.add(gt, gt, b2).ok());
  const StepCollisions c2 = collisionsPerStep(gt, gt, b2);
  EXPECT_EQ(c2.excluded[1], 1);
  EXPECT_EQ(c2.collided[1], 0);
  const PlanningScores s = acc.scores();
  EXPECT_EQ(s.excluded_steps, 1);
  ASSERT_EQ(s.collision_per_step.size(), 4u);
  EXPECT_DOUBLE_EQ(s.collision_per_step[1], 0.5);  // 1 of 2 samples
  EXPECT_DOUBLE_EQ(s.collision_per_step[0], 0.0);
  EXPECT_DOUBLE_EQ(s.collision_noavg.at1, 0.5);
  EXPECT_DOUBLE_EQ(s.collision_temavg.at1, 0.25);
  EXPECT_DOUBLE_EQ(s.collision_temavg.at2, 0.125);
  EXPECT_DOUBLE_EQ(s.collision_noavg.at2, 0.0);
  // BEV-Planner's rate: once collided, the sample stays collided.
  EXPECT_DOUBLE_EQ(s.collision_cumulative.at2, 0.5);
}

// ST-P3 / UniAD evaluate_single_coll: the box spans -H/2 + 0.5 .. H/2 + 0.5 along the heading.
// An obstacle 2.3 m ahead of the waypoint is inside it (2.3 < 2.042 + 0.5), one 1.8 m behind is
// not (1.8 > 2.042 - 0.5); a box centred on the waypoint gets both wrong.
TEST(Footprint, CentreHalfAMetreAheadOfTheWaypointAlongTheHeading) {
  const EgoFootprint fp;
  EXPECT_DOUBLE_EQ(fp.centre_ahead, 0.5);
  BevOccupancy ahead = emptyBev(), behind = emptyBev();
  occupy(ahead, 2.5, 0.0);    // waypoint at (0.2, 0): 2.3 m ahead
  occupy(behind, -1.5, 0.0);  // 1.7 m behind a waypoint at (0.2, 0)
  EXPECT_TRUE(footprintCollides(ahead, {0.2, 0.0}, 0.0, fp));
  EXPECT_FALSE(footprintCollides(behind, {0.2, 0.0}, 0.0, fp));
  // Heading +90 degrees: "ahead" is +y.
  BevOccupancy left = emptyBev();
  occupy(left, 0.0, 2.5);
  EXPECT_TRUE(footprintCollides(left, {0.0, 0.2}, M_PI / 2, fp));
  EXPECT_FALSE(footprintCollides(left, {0.0, 0.2}, -M_PI / 2, fp));  // 2.3 m behind
  const Eigen::Vector2d c = footprintCentre({1.0, 2.0}, M_PI / 2, fp);
  EXPECT_NEAR(c.x(), 1.0, 1e-12);
  EXPECT_NEAR(c.y(), 2.5, 1e-12);
  // collisionsPerStep places the planned and the expert footprint the same way.
  const Trajectory gt = {{1.0, 0.0}, {2.0, 0.0}};
  std::vector<BevOccupancy> bev(2, emptyBev());
  occupy(bev[1], 2.0, 5.0);
  // Heading atan2(2.7, 1) ~ 69.7 deg: the obstacle is 2.16 m along it and 0.80 m beside it.
  const Trajectory swerve = {{1.0, 0.0}, {2.0, 2.7}};
  const StepCollisions coll = collisionsPerStep(swerve, gt, bev);
  EXPECT_EQ(coll.collided[1], 1);
  EXPECT_EQ(coll.excluded[1], 0);
}
