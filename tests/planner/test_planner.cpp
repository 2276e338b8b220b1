#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <thread>

#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/planner/synthetic.hpp"

namespace occ4d::planner {
namespace {

struct Car {
  Eigen::Vector2d p0, v;  // start frame
  double heading;
};

// A straight road |y| < 7 m and cars at constant velocity, all in a "start" frame; the scene is
// rendered in the ego frame T_start_ego, with layer times measured from t0.
PlanningScene roadScene(const std::vector<Car>& cars,
                        const Eigen::Isometry2d& T_start_ego = Eigen::Isometry2d::Identity(),
                        double t0 = 0.0) {
  PlanningScene s;
  const Eigen::Isometry2d T_ego_start = T_start_ego.inverse();
  const double yaw = Eigen::Rotation2Dd(T_ego_start.linear()).angle();
  for (int j = 1; j <= 6; ++j) {
    BevLayer l = BevLayer::empty(s.grid, 0.5 * j);
    // The road: a long rectangle along the start frame's x axis.
    paintRectangle(l.driveable_prob, s.grid, T_ego_start * Eigen::Vector2d(0, 0), yaw, 400, 14, 1.0f);
    for (const Car& c : cars) {
      const Eigen::Vector2d p = T_ego_start * (c.p0 + (t0 + l.t) * c.v);
      paintRectangle(l.movable_prob, s.grid, p, c.heading + yaw, 4.5, 1.9, 1.0f);
      paintRectangle(l.occupied_prob, s.grid, p, c.heading + yaw, 4.5, 1.9, 1.0f);
    }
    s.layers.push_back(std::move(l));
  }
  return s;
}

Trajectory straight(double speed) {
  Trajectory t;
  for (int j = 1; j <= 6; ++j) t.waypoints.push_back({0.5 * j, {speed * 0.5 * j, 0.0}, 0.0, speed});
  return t;
}

TEST(Plan, AvoidsAStoppedCarAhead) {
  const Planner planner;
  const PlanningScene scene = roadScene({{{14, 0}, {0, 0}, 0.0}});
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  const PlanResult r = planner.plan(scene, req);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  EXPECT_EQ(r.candidates_sampled, 1800u);
  EXPECT_EQ(r.candidates_evaluated, 600u);
  ASSERT_EQ(r.best.waypoints.size(), 6u);
  EXPECT_FALSE(r.best.first_collision_t) << "collides at " << *r.best.first_collision_t;
  for (const auto& w : r.best.waypoints) EXPECT_GT(w.clearance, 0.0);
  // Holding 8 m/s straight would hit it.
  CheckInput creq;
  creq.trajectories = {straight(8.0)};
  const CheckResult c = planner.check(scene, creq);
  ASSERT_TRUE(c.status.ok()) << c.status.message;
  EXPECT_TRUE(c.evaluations[0].first_collision_t);
  EXPECT_GT(c.evaluations[0].cost.total(), r.best.cost.total());
  // Alternatives: top_k of them, in cost order, none better than the best.
  ASSERT_EQ(r.alternatives.size(), size_t(planner.params().top_k));
  double prev = r.best.cost.total();
  for (const auto& a : r.alternatives) {
    EXPECT_GE(a.cost.total(), prev);
    prev = a.cost.total();
    EXPECT_NE(a.candidate_index, r.best.candidate_index);
  }
  // The best's per-term costs add up to its per-waypoint terms.
  double safety = 0, road = 0;
  for (const auto& w : r.best.waypoints) safety += w.safety, road += w.road;
  EXPECT_DOUBLE_EQ(safety, r.best.cost.safety);
  EXPECT_DOUBLE_EQ(road, r.best.cost.road);
}

TEST(Plan, DeterministicAndSeedable) {
  const Planner planner;
  const SyntheticScene syn = makeSyntheticScene({});
  PlanInput req;
  req.ego = {6.0, 0.0};
  const PlanResult a = planner.plan(syn.scene, req), b = planner.plan(syn.scene, req);
  ASSERT_TRUE(a.status.ok() && b.status.ok());
  EXPECT_EQ(a.best.candidate_index, b.best.candidate_index);
  EXPECT_EQ(a.best.cost.total(), b.best.cost.total());
  EXPECT_EQ(a.best.trajectory.waypoints.back().p_ego, b.best.trajectory.waypoints.back().p_ego);
  req.seed = 12345;
  const PlanResult c = planner.plan(syn.scene, req);
  ASSERT_TRUE(c.status.ok());
  EXPECT_NE(a.best.trajectory.waypoints.back().p_ego, c.best.trajectory.waypoints.back().p_ego);
}

TEST(Plan, CommandPicksTheSide) {
  const Planner planner;
  PlanningScene scene = roadScene({});
  for (auto& l : scene.layers) l.driveable_prob.setOnes();  // open plaza: nothing forbids turning
  PlanInput req;
  req.ego = {6.0, 0.0};
  req.command = Command::kLeft;
  const PlanResult left = planner.plan(scene, req);
  req.command = Command::kRight;
  const PlanResult right = planner.plan(scene, req);
  ASSERT_TRUE(left.status.ok() && right.status.ok());
  EXPECT_GT(left.best.trajectory.waypoints.back().p_ego.y(), 0.0);
  EXPECT_LT(right.best.trajectory.waypoints.back().p_ego.y(), 0.0);
}

TEST(Plan, PerRequestWeightsChangeTheChoice) {
  const Planner planner;
  const PlanningScene scene = roadScene({{{14, 0}, {0, 0}, 0.0}});
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  // Blind to agents (safety, headway and volume off): progress drives it through the car.
  req.weights = CostWeights{0.0, 0.0, 5.0, 0.0, 0.1, 0.5};
  const PlanResult blind = planner.plan(scene, req);
  ASSERT_TRUE(blind.status.ok()) << blind.status.message;
  EXPECT_TRUE(blind.best.first_collision_t);
  EXPECT_EQ(blind.best.cost.safety, 0.0);
}

TEST(Plan, RejectsBadRequestsWithAClearMessage) {
  const Planner planner;
  const PlanningScene scene = roadScene({});
  PlanInput req;
  req.weights = CostWeights{};
  req.weights->road = NAN;
  PlanResult r = planner.plan(scene, req);
  EXPECT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message.find("weight road must be finite and >= 0"), std::string::npos)
      << r.status.message;
  req.weights->road = -1;
  EXPECT_FALSE(planner.plan(scene, req).status.ok());
  req.weights.reset();
  req.ego.speed = NAN;
  r = planner.plan(scene, req);
  EXPECT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message.find("ego speed"), std::string::npos) << r.status.message;
  req.ego.speed = 5;
  req.top_k = 1000;
  r = planner.plan(scene, req);
  EXPECT_NE(r.status.message.find("top_k"), std::string::npos) << r.status.message;
  req.top_k.reset();
  PlanningScene bad = scene;
  bad.layers[2].movable_prob(5, 5) = NAN;
  r = planner.plan(bad, req);
  EXPECT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message.find("layer 2 movable_prob"), std::string::npos) << r.status.message;

  PlannerParams p;
  p.num_candidates = 1000;  // not a multiple of 3
  EXPECT_THROW(Planner{p}, std::invalid_argument);
}

TEST(Check, FlagsATrajectoryThroughACarAndNamesTheTime) {
  const Planner planner;
  // A car crossing the road (heading +y) reaches (20, 0) at t = 2.0 s, when the ego driving
  // straight at 10 m/s is there too; at 1.5 s and 2.5 s they are apart.
  const PlanningScene scene = roadScene({{{20, -10}, {0, 5}, M_PI / 2}});
  CheckInput req;
  req.trajectories = {straight(10.0), straight(4.0)};
  const CheckResult r = planner.check(scene, req);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  ASSERT_EQ(r.evaluations.size(), 2u);
  const auto& hit = r.evaluations[0];
  ASSERT_TRUE(hit.first_collision_t);
  EXPECT_DOUBLE_EQ(*hit.first_collision_t, 2.0);
  const bool expected[6] = {false, false, false, true, false, false};
  for (int i = 0; i < 6; ++i)
    EXPECT_EQ(hit.waypoints[i].collision, expected[i]) << "t=" << hit.waypoints[i].t;
  EXPECT_EQ(hit.waypoints[3].clearance, 0.0);
  EXPECT_GT(hit.waypoints[2].clearance, 0.0);
  EXPECT_GT(hit.cost.safety, 0.0);
  EXPECT_EQ(hit.candidate_index, -1);
  // The slow one never meets it.
  EXPECT_FALSE(r.evaluations[1].first_collision_t);
}

TEST(Check, HeadingsFromPositionsAndErrors) {
  const Planner planner;
  const PlanningScene scene = roadScene({});
  CheckInput req;
  Trajectory t;
  for (int j = 1; j <= 6; ++j) t.waypoints.push_back({0.5 * j, {0.0, 3.0 * j}, NAN, 0.0});  // sideways
  req.trajectories = {t};
  CheckResult r = planner.check(scene, req);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  EXPECT_NEAR(r.evaluations[0].trajectory.waypoints[0].heading, M_PI / 2, 1e-12);
  // Driving off the 14 m road sideways costs road safety.
  EXPECT_GT(r.evaluations[0].cost.road, 0.0);

  req.trajectories[0].waypoints[2].t = 1.3;
  r = planner.check(scene, req);
  EXPECT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message.find("trajectory 0 waypoint 2 at t=1.3 s matches no layer"), std::string::npos)
      << r.status.message;
  req.trajectories[0].waypoints[2].t = 1.5;
  req.trajectories[0].waypoints[1].p_ego.x() = NAN;
  r = planner.check(scene, req);
  EXPECT_NE(r.status.message.find("waypoint 1 is not finite"), std::string::npos) << r.status.message;
  req.trajectories[0].waypoints[1].p_ego.x() = 0;
  req.weights = CostWeights{};
  req.weights->volume = std::numeric_limits<double>::infinity();
  r = planner.check(scene, req);
  EXPECT_NE(r.status.message.find("weight volume"), std::string::npos) << r.status.message;
}

TEST(Rollout, PlansForecastsAndPlansAgain) {
  const Planner planner;
  // A car stopped 25 m ahead in the ego's lane of a two-lane road.
  const std::vector<Car> cars = {{{25, 0}, {0, 0}, 0.0}};
  int calls = 0;
  std::vector<RolloutAction> seen;
  const ForecastFn forecast = [&](const RolloutAction& a) -> StatusOr<PlanningScene> {
    ++calls;
    seen.push_back(a);
    // The "forecaster" renders the world in the new ego frame, from the new present time.
    return roadScene(cars, a.T_start_ego, a.t);
  };
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  const RolloutResult r = planner.rollout(roadScene(cars), req, 6, forecast);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  EXPECT_EQ(r.steps.size(), 6u);
  EXPECT_EQ(calls, 5);
  ASSERT_EQ(r.executed_start.size(), 6u);
  for (size_t s = 0; s < seen.size(); ++s) {
    EXPECT_EQ(seen[s].step, int(s) + 1);
    EXPECT_NEAR(seen[s].t, 0.5 * (s + 1), 1e-12);
    // Eq. 3-4: the plan's first step is the action's first (dx, dy).
    const Waypoint& first = r.steps[s].plan.best.trajectory.waypoints.front();
    ASSERT_EQ(seen[s].action.trajectory.size(), 6u);
    EXPECT_NEAR((seen[s].action.trajectory[0] - first.p_ego).norm(), 0.0, 1e-12);
    ASSERT_TRUE(seen[s].action.velocity);
    EXPECT_NEAR((*seen[s].action.velocity - first.p_ego / first.t).norm(), 0.0, 1e-12);
    EXPECT_EQ(seen[s].action.command, Command::kForward);
    EXPECT_TRUE(seen[s].T_start_ego.isApprox(r.steps[s + 1].T_start_ego));
  }
  // Executed poses chain up in the start frame and never hit the car.
  for (size_t s = 0; s < r.executed_start.size(); ++s) {
    const Waypoint& w = r.executed_start[s];
    EXPECT_NEAR(w.t, 0.5 * (s + 1), 1e-12);
    const Eigen::Vector2d d = w.p_ego - cars[0].p0;
    EXPECT_FALSE(std::fabs(d.x()) < (4.5 + 4.084) / 2 && std::fabs(d.y()) < (1.9 + 1.85) / 2)
        << "executed pose " << s << " overlaps the car";
  }
  for (const auto& st : r.steps) EXPECT_FALSE(st.plan.best.first_collision_t);
}

TEST(Rollout, ForecastFailureStopsWithTheReason) {
  const Planner planner;
  const ForecastFn fail = [](const RolloutAction&) -> StatusOr<PlanningScene> {
    return Status::error("no history");
  };
  const RolloutResult r = planner.rollout(roadScene({}), PlanInput{}, 3, fail);
  EXPECT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.message, "forecast after rollout step 1 failed: no history");
  EXPECT_EQ(r.steps.size(), 1u);
}

PlannerParams learnedParams() {
  PlannerParams p;
  applyPlannerProfile(PlannerProfile::kLearned, &p);
  return p;
}

TEST(LearnedPlan, NeverPrefersACandidateThroughAForecastObstacle) {
  const Planner planner(learnedParams());
  // A stopped car 25 m ahead and a car alongside: many candidates cover one of them, not all.
  const PlanningScene scene = roadScene({{{25, 0}, {0, 0}, 0.0}, {{2, 3.5}, {8, 0}, 0.0}});
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  req.top_k = 20;
  const PlanResult r = planner.plan(scene, req);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  EXPECT_EQ(r.scorer, Scorer::kLearned);
  EXPECT_TRUE(r.scorer_note.empty());
  ASSERT_GT(r.candidates_colliding, 0u);
  ASSERT_LT(r.candidates_colliding, 600u);
  // More than top_k + 1 safe candidates: only those are measured and scored.
  ASSERT_GT(600u - r.candidates_colliding, 21u);
  EXPECT_EQ(r.candidates_costed, 600u - r.candidates_colliding);
  EXPECT_FALSE(r.best.first_collision_t) << "collides at " << *r.best.first_collision_t;
  // The alternatives come in the planner's order: every safe one before any colliding one.
  bool seen_colliding = false;
  for (const TrajectoryEvaluation& e : r.alternatives) {
    if (e.first_collision_t) seen_colliding = true;
    if (seen_colliding) {
      EXPECT_TRUE(e.first_collision_t.has_value());
    }
  }
}

TEST(LearnedPlan, ScoresOnlyTheSafestGroupsAsIfAllWereScored) {
  // The planner measures and scores only the candidates of the fewest colliding waypoints that can
  // fill the top_k + 1 places. Its answer must be the one of scoring every candidate: the same
  // candidates in the same order, on scenes with traffic (synthetic scenes: 12 cars with forecast
  // halos) and top_k from 0 to more than the safe candidates.
  const PlannerParams params = learnedParams();
  const Planner planner(params);
  const StatusOr<std::shared_ptr<const LearnedScorer>> scorer = LearnedScorer::builtin();
  ASSERT_TRUE(scorer.ok()) << scorer.status().message;
  size_t cases = 0, cases_past_the_safe_group = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    SyntheticSceneSpec spec;
    spec.seed = seed;
    const PlanningScene scene = makeSyntheticScene(spec).scene;
    const StatusOr<CostMaps> maps = CostMaps::build(scene, params);
    ASSERT_TRUE(maps.ok()) << maps.status().message;
    for (const std::optional<Command> command :
         {std::optional<Command>{}, std::optional<Command>{Command::kForward}}) {
      PlanInput req;
      req.ego = {4.0 + 3.0 * double(seed), 0.0};
      req.command = command;
      const auto candidates = sampleCandidates(req.ego, maps->layerTimes(), params, params.seed);
      const auto [begin, end] = commandRange(candidates.size(), command);
      std::vector<float> rows;
      std::vector<int> colliding, fast;
      learnedScorerFeatures(*maps, candidates, begin, end, req.ego, command, params, &rows, &colliding);
      std::vector<const Trajectory*> trajectories;
      for (size_t k = begin; k < end; ++k) trajectories.push_back(&candidates[k].trajectory);
      learnedScorerCollisions(*maps, trajectories, params, &fast);
      ASSERT_EQ(fast, colliding) << "the hard safety pass counts as the measures do";
      const StatusOr<std::vector<float>> scores = (*scorer)->score(rows);
      ASSERT_TRUE(scores.ok());
      std::vector<size_t> all(end - begin);
      std::iota(all.begin(), all.end(), size_t(0));
      std::sort(all.begin(), all.end(), [&](size_t a, size_t b) {
        if (colliding[a] != colliding[b]) return colliding[a] < colliding[b];
        if ((*scores)[a] != (*scores)[b]) return (*scores)[a] > (*scores)[b];
        return a < b;
      });
      const size_t safe = size_t(std::count(colliding.begin(), colliding.end(), 0));
      for (const int top_k : {0, 3, 20, 100}) {
        req.top_k = top_k;
        const PlanResult r = planner.plan(*maps, req);
        ASSERT_TRUE(r.status.ok()) << r.status.message;
        ASSERT_EQ(r.alternatives.size(), size_t(top_k));
        EXPECT_EQ(r.best.candidate_index, int(begin + all[0])) << "seed " << seed << " top_k " << top_k;
        for (size_t i = 0; i < r.alternatives.size(); ++i)
          EXPECT_EQ(r.alternatives[i].candidate_index, int(begin + all[i + 1]))
              << "seed " << seed << " top_k " << top_k << " place " << i + 1;
        EXPECT_LE(r.candidates_costed, end - begin);
        ++cases;
        if (size_t(top_k) + 1 > safe) ++cases_past_the_safe_group;
      }
    }
  }
  EXPECT_EQ(cases, 48u);
  EXPECT_GE(cases_past_the_safe_group, 8u) << "some cases must need the colliding groups too";
}

TEST(LearnedPlan, ScoresDoNotDependOnHowManyRowsPassTogether) {
  // The scorer pads every pass to a bucket of rows; a row's score must not depend on the rows it
  // passes with, or on the padding: one row alone, the same row among 300 and among 1800.
  const StatusOr<std::shared_ptr<const LearnedScorer>> scorer = LearnedScorer::builtin();
  ASSERT_TRUE(scorer.ok()) << scorer.status().message;
  const size_t F = size_t(LearnedScorerLayout::kFeatures);
  std::vector<float> rows(1800 * F);
  for (size_t i = 0; i < rows.size(); ++i) rows[i] = float(std::sin(0.37 * double(i)));
  const StatusOr<std::vector<float>> all = (*scorer)->score(rows);
  ASSERT_TRUE(all.ok()) << all.status().message;
  ASSERT_EQ(all->size(), 1800u);
  for (const size_t n : {size_t(1), size_t(127), size_t(128), size_t(300)}) {
    const std::vector<float> head(rows.begin(), rows.begin() + std::ptrdiff_t(n * F));
    const StatusOr<std::vector<float>> some = (*scorer)->score(head);
    ASSERT_TRUE(some.ok()) << some.status().message;
    ASSERT_EQ(some->size(), n) << "one score per row given, none for the padding";
    for (size_t k = 0; k < n; ++k) EXPECT_FLOAT_EQ((*some)[k], (*all)[k]) << n << " rows, row " << k;
  }
  EXPECT_EQ(LearnedScorer::passRows(1), 128u);
  EXPECT_EQ(LearnedScorer::passRows(600), 640u);
  EXPECT_EQ(LearnedScorer::passRows(1800), 1920u);
}

TEST(LearnedPlan, FootprintObstacleTestIsTheMeasuresObstacleCount) {
  // footprintCoversObstacle stands in for waypointMeasures(...).obstacle > 0 in the hard safety
  // pass: equal on poses all over a scene with traffic, whatever the collision threshold.
  for (const double threshold : {0.5, 1e-6}) {
    PlannerParams params = learnedParams();
    params.collision_threshold = threshold;
    SyntheticSceneSpec spec;
    spec.seed = 2;
    const StatusOr<CostMaps> maps = CostMaps::build(makeSyntheticScene(spec).scene, params);
    ASSERT_TRUE(maps.ok()) << maps.status().message;
    size_t hits = 0, poses = 0;
    for (double x = -30.0; x <= 40.0; x += 0.37)
      for (double y = -20.0; y <= 20.0; y += 0.41) {
        const double heading = 0.3 * std::sin(x * 0.7 + y);
        const double ch = std::cos(heading), sh = std::sin(heading);
        for (size_t j = 0; j < maps->numLayers(); j += 2) {
          const bool m = maps->waypointMeasures(j, x, y, ch, sh, params).obstacle > 0;
          ASSERT_EQ(maps->footprintCoversObstacle(j, x, y, ch, sh, params), m)
              << x << " " << y << " layer " << j;
          hits += m;
          ++poses;
        }
      }
    EXPECT_GT(hits, 100u) << "the scene must have obstacles under some poses";
    EXPECT_LT(hits, poses / 2);
  }
}

TEST(LearnedPlan, HardSafetyLengthensTheMetricBoxByHalfACell) {
  // One obstacle cell whose centre lies 0.1 m beyond the front of the box the collision metric
  // scores at the first waypoint: the object's own edge can reach into that box (the cell marks
  // only where its centre is), so the hard safety test lengthens the box by half a cell.
  PlannerParams params = learnedParams();
  const PlanningScene base = roadScene({});
  PlanningScene scene = base;
  const Eigen::Vector2d cell =
      scene.grid.centerOf(scene.grid.cellOf({10.0, 0.1}).x(), scene.grid.cellOf({10.0, 0.1}).y());
  scene.layers[0].movable_prob(scene.grid.cellOf(cell).x(), scene.grid.cellOf(cell).y()) = 1.0f;
  // Straight at 8 m/s, the first waypoint placed so that the metric box (centre
  // safety_extend_ahead ahead) ends 0.1 m short of the cell's centre.
  const double x1 = cell.x() - 0.1 - params.safety_extend_ahead - 0.5 * params.ego_length;
  Trajectory t;
  for (int j = 1; j <= 6; ++j) t.waypoints.push_back({0.5 * j, {x1 + 4.0 * (j - 1), 0.0}, 0.0, 8.0});
  const std::vector<const Trajectory*> trajectories = {&t};
  EgoState ego;
  ego.speed = 8.0;
  auto flaggedWaypoints = [&](const PlannerParams& p) {
    const StatusOr<CostMaps> maps = CostMaps::build(scene, p);
    EXPECT_TRUE(maps.ok());
    std::vector<float> rows;
    std::vector<int> colliding;
    learnedScorerFeatures(*maps, trajectories, ego, Command::kForward, p, &rows, &colliding);
    return colliding.at(0);
  };
  EXPECT_EQ(flaggedWaypoints(params), 1) << "the lengthened box covers the cell";
  params.safety_extend_length = 0.0;
  EXPECT_EQ(flaggedWaypoints(params), 0) << "the metric's own box does not";
  params.safety_extend_length = -0.1;
  EXPECT_NE(params.isValid().message.find("safety_extend_length"), std::string::npos);
}

TEST(LearnedPlan, AnotherEgoSizeSharesTheSamplesAndPlansAsAFreshPlanner) {
  // The server keeps one planner and derives one per ego size: it must plan exactly as a planner
  // made from scratch with that size, before and after the shared cache holds the candidates.
  const Planner base(learnedParams());
  const PlanningScene scene = roadScene({{{25, 0}, {0, 0}, 0.0}, {{2, 3.5}, {8, 0}, 0.0}});
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  const PlanResult warm = base.plan(scene, req);  // fills the shared sample cache
  ASSERT_TRUE(warm.status.ok()) << warm.status.message;
  PlannerParams big = learnedParams();
  big.ego_length = 6.0;
  big.ego_width = 2.5;
  const PlanResult derived = base.withEgoSize(6.0, 2.5).plan(scene, req);
  const PlanResult fresh = Planner(big).plan(scene, req);
  ASSERT_TRUE(derived.status.ok() && fresh.status.ok());
  EXPECT_EQ(derived.best.candidate_index, fresh.best.candidate_index);
  EXPECT_EQ(derived.best.cost.total(), fresh.best.cost.total());
  EXPECT_EQ(derived.candidates_colliding, fresh.candidates_colliding);
  EXPECT_NE(derived.candidates_colliding, warm.candidates_colliding);  // the size did reach the test
  EXPECT_THROW(base.withEgoSize(-1.0, 2.0), std::invalid_argument);
}

TEST(LearnedPlan, ChecksScoreAsPlansDoShortForecastsHoldTheLastLayer) {
  const Planner planner(learnedParams());
  const PlanningScene scene = roadScene({});
  PlanInput req;
  req.ego = {8.0, 0.0};
  req.command = Command::kForward;
  const PlanResult r = planner.plan(scene, req);
  ASSERT_TRUE(r.status.ok()) << r.status.message;
  // check scores the plan's own best with the same number plan ranked it by.
  CheckInput creq;
  creq.trajectories = {r.best.trajectory, straight(8.0)};
  creq.ego = req.ego;
  const CheckResult c = planner.check(scene, creq);
  ASSERT_TRUE(c.status.ok()) << c.status.message;
  EXPECT_EQ(c.scorer, Scorer::kLearned);
  ASSERT_EQ(c.learned_scores.size(), 2u);
  for (double v : c.learned_scores) EXPECT_TRUE(std::isfinite(v));
  // Four layers (a 2 s forecast): the candidates are ranked over 3 s with the last layer held and
  // the plan keeps the four waypoints the layers cover; its first waypoints are the 3 s plan's.
  PlanningScene short_scene = scene;
  short_scene.layers.resize(4);
  const PlanResult s = planner.plan(short_scene, req);
  ASSERT_TRUE(s.status.ok()) << s.status.message;
  EXPECT_EQ(s.scorer, Scorer::kLearned);
  ASSERT_EQ(s.best.waypoints.size(), 4u);
  ASSERT_EQ(s.best.trajectory.waypoints.size(), 4u);
  EXPECT_EQ(s.best.trajectory.waypoints.back().t, 2.0);
  // Checks are scored over the 6 layers only (a client trajectory cannot be extended): said so.
  CheckInput short_check;
  short_check.trajectories = {s.best.trajectory};
  const CheckResult sc = planner.check(short_scene, short_check);
  ASSERT_TRUE(sc.status.ok()) << sc.status.message;
  EXPECT_TRUE(sc.learned_scores.empty());
  EXPECT_NE(sc.scorer_note.find("6 layers"), std::string::npos) << sc.scorer_note;
  // Layers that are not 0.5 s apart: ranked by cost, and said so.
  PlanningScene odd = scene;
  for (size_t j = 0; j < odd.layers.size(); ++j) odd.layers[j].t = 0.4 * double(j + 1);
  const PlanResult o = planner.plan(odd, req);
  ASSERT_TRUE(o.status.ok()) << o.status.message;
  EXPECT_EQ(o.scorer, Scorer::kCost);
  EXPECT_NE(o.scorer_note.find("0.5 s apart"), std::string::npos) << o.scorer_note;
  // A model that is not one is refused with the reason.
  const auto bad = LearnedScorer::create("not an onnx model");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message.find("ONNX"), std::string::npos) << bad.status().message;
}

TEST(LearnedPlan, ProfilesByName) {
  for (const char* name : {"reference", "ego-speed", "learned"}) {
    const auto p = plannerProfileFromName(name);
    ASSERT_TRUE(p) << name;
    EXPECT_EQ(plannerProfileName(*p), name);
  }
  EXPECT_FALSE(plannerProfileFromName("fast"));
  PlannerParams p;
  applyPlannerProfile(PlannerProfile::kLearned, &p);
  EXPECT_EQ(p.scorer, Scorer::kLearned);
  EXPECT_EQ(p.random_speed_probability, 0.0);
  applyPlannerProfile(PlannerProfile::kReference, &p);
  EXPECT_EQ(p.scorer, Scorer::kCost);
  EXPECT_EQ(p.accel_max, PlannerParams{}.accel_max);
}

TEST(Plan, SharedPlannerAndMapsAcrossThreads) {
  // The cost planner and the learned one (whose scorer hands each thread its own network).
  for (const PlannerParams& params : {PlannerParams{}, learnedParams()}) {
    const Planner planner(params);
    const SyntheticScene syn = makeSyntheticScene({});
    const auto maps = planner.prepare(syn.scene);
    ASSERT_TRUE(maps.ok()) << maps.status().message;
    PlanInput req;
    req.ego = {7.0, 0.0};
    const PlanResult ref = planner.plan(*maps, req);
    std::vector<PlanResult> out(4);
    std::vector<std::thread> th;
    for (int k = 0; k < 4; ++k) th.emplace_back([&, k] { out[k] = planner.plan(*maps, req); });
    for (auto& t : th) t.join();
    for (const auto& o : out) {
      ASSERT_TRUE(o.status.ok());
      EXPECT_EQ(o.scorer, params.scorer);
      EXPECT_EQ(o.best.candidate_index, ref.best.candidate_index);
      EXPECT_EQ(o.best.cost.total(), ref.best.cost.total());
    }
  }
}

}  // namespace
}  // namespace occ4d::planner
