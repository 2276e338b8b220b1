// Each cost term on hand-made maps, with the cell counts worked out by hand: at heading 0 on the
// default grid (cell centres at +-0.25, +-0.75, ...) the 4.084 x 1.85 m footprint at the origin
// covers 8 x 4 = 32 cell centres, and inflated by 1 m (6.084 x 3.85 m) 12 x 8 = 96.

#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/planner/cost.hpp"
#include "occ4d/planner/synthetic.hpp"

namespace occ4d::planner {
namespace {

struct OneLayer {
  PlanningScene scene;
  OneLayer() {
    scene.layers.push_back(BevLayer::empty(scene.grid, 0.5));
    layer().driveable_prob.setOnes();
  }
  BevLayer& layer() { return scene.layers[0]; }
  void paint(BevArray& map, double x, double y, double heading, double len, double wid, float v) {
    paintRectangle(map, scene.grid, {x, y}, heading, len, wid, v);
  }
  WaypointEvaluation terms(const Waypoint& wp, double speed, const CostWeights& w,
                           const PlannerParams& p) const {
    const auto maps = CostMaps::build(scene, p);
    EXPECT_TRUE(maps.ok()) << maps.status().message;
    WaypointEvaluation e;
    maps->waypointTerms(0, wp, speed, w, p, &e);
    maps->collisionAndClearance(0, wp, p, &e);
    return e;
  }
};

// Unit weights, no clamp and no collision penalty: the terms are the raw sums of the reference cost.
PlannerParams rawParams() {
  PlannerParams p;
  p.term_clamp = 1e9;
  p.collision_penalty = 0.0;
  return p;
}
CostWeights unitWeights() { return {1, 1, 1, 1, 1, 1}; }
Waypoint at(double x, double y, double heading = 0.0) { return {0.5, {x, y}, heading, 0.0}; }

TEST(CostTerms, DriveableEmptyMapCostsNothing) {
  OneLayer s;
  const auto e = s.terms(at(0, 0), 5.0, unitWeights(), rawParams());
  EXPECT_EQ(e.safety, 0.0);
  EXPECT_EQ(e.headway, 0.0);
  EXPECT_EQ(e.road, 0.0);
  EXPECT_EQ(e.volume, 0.0);
  EXPECT_FALSE(e.collision);
  EXPECT_EQ(e.clearance, PlannerParams{}.max_clearance);
}

TEST(CostTerms, SafetyCountsFootprintAndSpeedWeightedMargin) {
  OneLayer s;
  s.paint(s.layer().movable_prob, 0, 0, 0, 4.0, 2.0, 1.0f);  // exactly the 32 footprint cells
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), rawParams()).safety, 32.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 2.0, unitWeights(), rawParams()).safety, 32.0 + 2.0 * 32.0);
  // Reference weights and ST-P3's clamp at 100 per waypoint: 32 + 3 * 32 = 128 -> 100.
  PlannerParams reference;
  reference.collision_penalty = 0.0;
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 3.0, reference.weights, reference).safety, 100.0);
}

TEST(CostTerms, CollisionPenaltyForAFootprintOverAnObstacleCellOutsideTheClamp) {
  OneLayer s;
  auto set = [&](double x, double y, float v) {
    const Eigen::Vector2i c = s.scene.grid.cellOf({x, y});
    s.layer().movable_prob(c.x(), c.y()) = v;
  };
  // A: cell (1.75, 0.25), inside the footprint, at the obstacle threshold 0.5; B: (0.25, 2.75),
  // outside even the inflated footprint, at 1.
  set(1.75, 0.25, 0.5f);
  set(0.25, 2.75, 1.0f);
  PlannerParams p;  // the default penalty, 1000, and the clamp at 100
  const double q = 32768.0 / 65535.0, q49 = std::round(0.49 * 65535.0) / 65535.0;
  const auto e = s.terms(at(0, 0), 2.0, unitWeights(), p);
  EXPECT_TRUE(e.collision);
  EXPECT_NEAR(e.safety, q + 2.0 * q + 1000.0, 1e-9);
  // Scaled by the safety weight, and paid once per waypoint however many obstacle cells it covers.
  set(-1.25, -0.25, 1.0f);
  EXPECT_NEAR(s.terms(at(0, 0), 0.0, CostWeights{2, 1, 1, 1, 1, 1}, p).safety, 2.0 * (q + 1.0) + 2000.0,
              1e-9);
  // Below the threshold: no obstacle, no penalty.
  set(1.75, 0.25, 0.49f);
  set(-1.25, -0.25, 0.0f);
  const auto below = s.terms(at(0, 0), 0.0, unitWeights(), p);
  EXPECT_FALSE(below.collision);
  EXPECT_NEAR(below.safety, q49, 1e-9);
  // An obstacle cell in the margin only (B, from (0, 1.5)) costs the margin term, not the penalty.
  const auto beside = s.terms(at(0.0, 1.5), 1.0, unitWeights(), p);
  EXPECT_FALSE(beside.collision);
  EXPECT_NEAR(beside.safety, 1.0 * (q49 + 1.0), 1e-9);
  // Penalty 0 is the reference cost.
  p.collision_penalty = 0.0;
  set(1.75, 0.25, 1.0f);
  const auto reference = s.terms(at(0, 0), 0.0, unitWeights(), p);
  EXPECT_TRUE(reference.collision);
  EXPECT_DOUBLE_EQ(reference.safety, 1.0);
}

TEST(CostTerms, MarginAloneCostsOnlyWhenMoving) {
  OneLayer s;
  // Rows y = 1.25, 1.75 (outside the 0.925 m half width, inside 1.925), x = +-0.25, +-0.75: 8 cells.
  s.paint(s.layer().movable_prob, 0, 1.5, 0, 2.0, 1.0, 0.5f);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), rawParams()).safety, 0.0);
  // 0.5 enters footprint sums as round(0.5 * 65535) / 65535 (cost.hpp).
  EXPECT_NEAR(s.terms(at(0, 0), 4.0, unitWeights(), rawParams()).safety, 4.0 * 8 * 32768.0 / 65535.0, 1e-12);
  EXPECT_FALSE(s.terms(at(0, 0), 4.0, unitWeights(), rawParams()).collision);
}

TEST(CostTerms, FootprintRotatesWithHeading) {
  OneLayer s;
  s.paint(s.layer().movable_prob, 0, 0, 0, 2.0, 4.0, 1.0f);  // a car across the ego: 4 x 8 cells
  // Heading 0 overlaps 4 columns x 4 rows; heading 90 deg all 4 x 8.
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0, 0.0), 0.0, unitWeights(), rawParams()).safety, 16.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0, M_PI / 2), 0.0, unitWeights(), rawParams()).safety, 32.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0, -M_PI / 2), 0.0, unitWeights(), rawParams()).safety, 32.0);
}

TEST(CostTerms, HeadwayLooksTenMetresAheadOnDriveableArea) {
  OneLayer s;
  s.paint(s.layer().movable_prob, 10, 0, 0, 4.0, 2.0, 1.0f);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), rawParams()).headway, 32.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), rawParams()).safety, 0.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0, M_PI / 2), 0.0, unitWeights(), rawParams()).headway, 0.0);
  // Off the driveable area it is not headway.
  s.layer().driveable_prob.setZero();
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), rawParams()).headway, 0.0);
}

TEST(CostTerms, RoadCountsCellsOffTheDriveableSurfaceAndOffTheGrid) {
  OneLayer s;
  s.layer().driveable_prob.setZero();
  s.paint(s.layer().driveable_prob, 0, -25, 0, 200, 50, 1.0f);  // y < 0 driveable
  const PlannerParams p;
  // 16 of the 32 footprint cells (rows y = 0.25, 0.75) are off road, times the reference weight 5 -> 80.
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, p.weights, p).road, 80.0);
  EXPECT_DOUBLE_EQ(s.terms(at(0, -5), 0.0, p.weights, p).road, 0.0);
  // At the grid's edge: x in [47.46, 51.54] -> centres 47.75 .. 51.25, of which 51.25, 50.75, 50.25
  // are off the grid; 3 per row x 4 rows = 12 count as off-road.
  OneLayer edge;
  EXPECT_DOUBLE_EQ(edge.terms(at(49.5, 0), 0.0, unitWeights(), rawParams()).road, 12.0);
}

TEST(CostTerms, UnknownGroundCostsAFractionOfOffRoad) {
  OneLayer s;
  s.layer().driveable_prob.setZero();
  s.paint(s.layer().driveable_prob, 0, -25, 0, 200, 50, 1.0f);  // y < 0 road
  s.layer().known_prob = BevArray::Zero(s.scene.grid.dims.x(), s.scene.grid.dims.y());
  s.paint(s.layer().known_prob, 0, -25, 0, 200, 50, 1.0f);    // the road is known ...
  s.paint(s.layer().known_prob, 0, 0.25, 0, 200, 0.5, 1.0f);  // ... and the row y = 0.25 (sidewalk)
  PlannerParams p = rawParams();
  // Of the 16 footprint cells at y > 0: 8 known off-road (y = 0.25), 8 unknown (y = 0.75).
  p.unknown_road_cost = 0.25;
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), p).road, 8.0 + 0.25 * 8.0);
  p.unknown_road_cost = 1.0;  // unknown counted as off-road: the rule before the tri-state
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), p).road, 16.0);
  p.unknown_road_cost = 0.0;
  EXPECT_DOUBLE_EQ(s.terms(at(0, 0), 0.0, unitWeights(), p).road, 8.0);
  const auto maps = CostMaps::build(s.scene, p);
  ASSERT_TRUE(maps.ok());
  const WaypointMeasures m = maps->waypointMeasures(0, 0.0, 0.0, 1.0, 0.0, p);
  EXPECT_EQ(m.offroad, 8.0);
  EXPECT_EQ(m.unknown, 8.0);
  p.unknown_road_cost = 1.5;
  EXPECT_FALSE(p.isValid().ok());
  EXPECT_NE(p.isValid().message.find("unknown_road_cost"), std::string::npos);
}

TEST(CostTerms, VolumeReadsTheCellUnderTheWaypoint) {
  OneLayer s;
  const Eigen::Vector2i c = s.scene.grid.cellOf({3.1, -2.2});
  s.layer().occupied_prob(c.x(), c.y()) = 0.3f;
  const PlannerParams p;
  EXPECT_NEAR(s.terms(at(3.1, -2.2), 0.0, p.weights, p).volume, 30.0, 1e-5);
  EXPECT_EQ(s.terms(at(3.6, -2.2), 0.0, p.weights, p).volume, 0.0);
}

TEST(CostTerms, CollisionAndClearance) {
  OneLayer s;
  const Eigen::Vector2i c = s.scene.grid.cellOf({5.25, 0.25});
  s.layer().movable_prob(c.x(), c.y()) = 0.9f;
  const PlannerParams p;
  auto e = s.terms(at(0, 0), 0.0, p.weights, p);
  EXPECT_FALSE(e.collision);
  EXPECT_NEAR(e.clearance, 5.25 - 2.042, 1e-12);  // front edge of the footprint at x = 2.042
  e = s.terms(at(4.0, 0), 0.0, p.weights, p);
  EXPECT_TRUE(e.collision);
  EXPECT_EQ(e.clearance, 0.0);
  // Diagonal: corner at (2.042, 0.925) to the centre (5.25, 3.25).
  const Eigen::Vector2i d = s.scene.grid.cellOf({5.25, 3.25});
  s.layer().movable_prob(c.x(), c.y()) = 0.0f;
  s.layer().movable_prob(d.x(), d.y()) = 1.0f;
  EXPECT_NEAR(s.terms(at(0, 0), 0.0, p.weights, p).clearance, std::hypot(5.25 - 2.042, 3.25 - 0.925), 1e-12);
  // Below the collision threshold it is not an obstacle.
  s.layer().movable_prob(d.x(), d.y()) = 0.4f;
  EXPECT_EQ(s.terms(at(0, 0), 0.0, p.weights, p).clearance, p.max_clearance);
}

Trajectory fromX(const std::function<double(double)>& x, const std::function<double(double)>& y) {
  Trajectory t;
  for (int j = 1; j <= 6; ++j) t.waypoints.push_back({0.5 * j, {x(0.5 * j), y(0.5 * j)}, 0.0, 0.0});
  return t;
}

TEST(CostTerms, ComfortPenalisesAccelerationAndJerkAboveLimits) {
  const PlannerParams p;
  double comfort, progress;
  trajectoryTerms(fromX([](double t) { return 10 * t; }, [](double) { return 0.0; }), p.weights, p,
                  std::nullopt, &comfort, &progress);
  EXPECT_DOUBLE_EQ(comfort, 0.0);
  // x = 2.5 t^2: every second difference is a = 5 m/s^2 -> (5 - 3)^2 = 4; no jerk. 0.1 * 4.
  trajectoryTerms(fromX([](double t) { return 2.5 * t * t; }, [](double) { return 0.0; }), p.weights, p,
                  std::nullopt, &comfort, &progress);
  EXPECT_NEAR(comfort, 0.4, 1e-12);
  // x = t^3: largest second difference (27 - 31.25 + 8) / 0.25 = 15 -> (15 - 3)^2 = 144; third
  // differences 6 -> (6 - 1)^2 = 25. 0.1 * (144 + 25).
  trajectoryTerms(fromX([](double t) { return t * t * t; }, [](double) { return 0.0; }), p.weights, p,
                  std::nullopt, &comfort, &progress);
  EXPECT_NEAR(comfort, 16.9, 1e-9);
  // Lateral: y = 2.5 t^2 at constant forward speed -> lateral acceleration 5 -> 4 (the speed's
  // jerk switched off by its limit), and nothing longitudinal.
  PlannerParams no_jerk = p;
  no_jerk.comfort_max_jerk = 1e9;
  trajectoryTerms(fromX([](double t) { return 10 * t; }, [](double t) { return 2.5 * t * t; }), p.weights,
                  no_jerk, std::nullopt, &comfort, &progress);
  EXPECT_NEAR(comfort, 0.4, 1e-12);
}

TEST(CostTerms, ComfortStartsFromThePresentVelocityWhenKnown) {
  const PlannerParams p;
  double comfort, progress;
  const Trajectory t = fromX([](double t) { return 10 * t; }, [](double) { return 0.0; });
  // Cruising at the present speed costs nothing; jumping to 10 m/s from 4 m/s does:
  // (10 - 4) / 0.5 = 12 m/s^2 -> (12 - 3)^2 = 81; jerk (0 - 12) / 0.5 = 24 -> (24 - 1 -> 20)^2 = 400.
  trajectoryTerms(t, p.weights, p, std::nullopt, &comfort, &progress, Eigen::Vector2d(10, 0));
  EXPECT_DOUBLE_EQ(comfort, 0.0);
  trajectoryTerms(t, p.weights, p, std::nullopt, &comfort, &progress, Eigen::Vector2d(4, 0));
  EXPECT_NEAR(comfort, 0.1 * (81 + 400), 1e-9);
}

TEST(CostTerms, ProgressRewardsReachAndPenalisesDistanceToTarget) {
  const PlannerParams p;
  double comfort, progress;
  const Trajectory t = fromX([](double t) { return 10 * t; }, [](double) { return 0.0; });
  trajectoryTerms(t, p.weights, p, std::nullopt, &comfort, &progress);
  EXPECT_DOUBLE_EQ(progress, -0.5 * 30.0);
  trajectoryTerms(t, p.weights, p, Eigen::Vector2d(30, 4), &comfort, &progress);
  EXPECT_DOUBLE_EQ(progress, 0.5 * (16.0 - 30.0));
}

TEST(CostMaps, RejectsBadParamsAndScenes) {
  OneLayer s;
  std::string why;
  PlannerParams bad;
  bad.collision_threshold = NAN;
  why = CostMaps::build(s.scene, bad).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("collision_threshold"), std::string::npos) << why;
  PlannerParams few;
  few.max_layers = 1;
  PlanningScene two = s.scene;
  two.layers.push_back(BevLayer::empty(two.grid, 1.0));
  why = CostMaps::build(two, few).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("at most 1"), std::string::npos) << why;
  s.layer().occupied_prob(0, 0) = 1.5f;
  why = CostMaps::build(s.scene, PlannerParams{}).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("occupied_prob"), std::string::npos) << why;
}

}  // namespace
}  // namespace occ4d::planner
