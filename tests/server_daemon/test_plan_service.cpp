// PlanService without DDS: what plan, check and rollout answer on a map, and why they refuse.

#include <gtest/gtest.h>

#include "cancel_book.hpp"
#include "plan_service.hpp"
#include "service_fixture.hpp"

namespace occ4d::server {
namespace {

using Fixture = ServiceFixture;

ServerConfig withPlanner(const std::string& name) {
  ServerConfig c;
  c.planner = name;
  return c;
}

CheckQuery checkOf(const std::vector<Eigen::Vector2d>& positions) {
  CheckQuery q;
  std::vector<CheckWaypoint> w;
  for (size_t j = 0; j < positions.size(); ++j) {
    CheckWaypoint p;
    p.t = 0.5 * double(j + 1);
    p.x = positions[j].x();
    p.y = positions[j].y();
    w.push_back(p);
    q.t_max = p.t;
  }
  q.trajectories.push_back(w);
  return q;
}

TEST(PlanService, AnEmptyMapIsNotReadyForPlanAndCheck) {
  Fixture f;
  const PlanService service(f.map, f.config);
  const PlanOutcome plan = service.plan(PlanQuery{});
  EXPECT_EQ(plan.status, ReplyStatus::kNotReady);
  EXPECT_NE(plan.error.find("no forecast has been fused yet"), std::string::npos) << plan.error;
  const CheckOutcome check = service.check(checkOf({{1, 0}}));
  EXPECT_EQ(check.status, ReplyStatus::kNotReady) << check.error;
  EXPECT_TRUE(check.evaluations.empty());
}

TEST(PlanService, PlansOnTheFusedLayersAndSaysWhereThePlanIs) {
  Fixture f;
  f.fuseDemo();
  const PlanService service(f.map, f.config);
  PlanQuery q;
  q.command = 1;  // forward
  q.ego.speed = 5.0;
  q.top_k = 2;
  const PlanOutcome a = service.plan(q);
  ASSERT_TRUE(a.ok()) << a.error;
  EXPECT_EQ(a.result.best.trajectory.waypoints.size(), 6u) << "every fused future layer, up to 6";
  EXPECT_FALSE(a.result.best.first_collision_t.has_value());
  EXPECT_EQ(a.result.alternatives.size(), 2u);
  EXPECT_GT(a.result.candidates_sampled, 0u);
  EXPECT_DOUBLE_EQ(a.t0, f.map.newestStamp());
  EXPECT_GE(a.plan_ms, 0.0);

  // A horizon past the fused layers is refused with a reason.
  q.horizon_steps = 7;
  const PlanOutcome far = service.plan(q);
  EXPECT_EQ(far.status, ReplyStatus::kBadRequest);
  EXPECT_NE(far.error.find("ask for a shorter horizon"), std::string::npos) << far.error;
}

TEST(PlanService, CheckNamesTheFirstCollisionWithTheLeadCar) {
  Fixture f;
  f.fuseDemo();
  const PlanService service(f.map, f.config);
  std::vector<Eigen::Vector2d> through_car, beside;
  for (int j = 1; j <= 6; ++j) {
    through_car.emplace_back(20.0 + 8.0 * 0.5 * j, 0.0);  // the lead car's centre: (20 + 8 t, 0)
    beside.emplace_back(12.5, -8.0);
  }
  CheckQuery q = checkOf(through_car);
  q.trajectories.push_back(checkOf(beside).trajectories[0]);
  const CheckOutcome a = service.check(q);
  ASSERT_TRUE(a.ok()) << a.error;
  ASSERT_EQ(a.evaluations.size(), 2u);
  ASSERT_TRUE(a.evaluations[0].first_collision_t.has_value());
  EXPECT_DOUBLE_EQ(*a.evaluations[0].first_collision_t, 0.5);
  EXPECT_FALSE(a.evaluations[1].first_collision_t.has_value());
}

TEST(PlanService, ARequestCancelledWhileRunningIsAnsweredAsCancelled) {
  Fixture f;
  f.fuseDemo();
  const PlanService service(f.map, f.config);
  CancelBook book;
  auto control = book.track("alice", 1);
  ASSERT_TRUE(control->start());
  ASSERT_EQ(book.cancel("alice", 1), CancelOutcome::kStopping);
  const PlanOutcome a = service.plan(PlanQuery{}, control.get());
  EXPECT_EQ(a.status, ReplyStatus::kCancelled);
  EXPECT_EQ(a.error, kCancelledWhileRunning);
  // A refused request that was cancelled too is answered as cancelled.
  EXPECT_EQ(PlanService::refused<CheckOutcome>("bad", control.get()).status, ReplyStatus::kCancelled);
  EXPECT_EQ(PlanService::refused<CheckOutcome>("bad").status, ReplyStatus::kBadRequest);
}

TEST(PlanService, RolloutNeedsAForecasterAndObservations) {
  Fixture f;
  f.fuseDemo();
  {
    const PlanService none(f.map, f.config);
    const RolloutOutcome a = none.rollout(RolloutQuery{});
    EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
    EXPECT_NE(a.error.find("config forecaster is 'none'"), std::string::npos) << a.error;
  }
  const auto kinematic = forecast::makeForecaster("kinematic").value();
  ASSERT_TRUE(kinematic);
  std::vector<ObservedFrame> history;
  const PlanService service(f.map, f.config, {kinematic.get(), [&] { return history; }});
  RolloutQuery q;
  q.command = 1;
  q.steps = 2;
  q.ego.speed = 5.0;
  const RolloutOutcome early = service.rollout(q);
  EXPECT_EQ(early.status, ReplyStatus::kNotReady) << early.error;

  for (int i = 0; i < 3; ++i) history.push_back(f.demo.observe(0.5 * i, f.grid));
  const RolloutOutcome a = service.rollout(q);
  ASSERT_TRUE(a.ok()) << a.error;
  EXPECT_EQ(a.result.steps.size(), 2u);
  EXPECT_GE(a.forecast_voxels.size(), a.result.steps.size()) << "one forecast per step planned";
  EXPECT_EQ(a.planner.rfind(service.plannerName(), 0), 0u) << a.planner;

  // A learned planner's rollout on 4-step forecasts ranks 3 s candidates with the last layer
  // held (learned_scorer.hpp) and plans the 4 steps the forecast covers.
  const ServerConfig learned_config = withPlanner("learned");  // PlanService keeps a reference
  const PlanService learned(f.map, learned_config, {kinematic.get(), [&] { return history; }});
  const RolloutOutcome l = learned.rollout(q);
  ASSERT_TRUE(l.ok()) << l.error;
  EXPECT_EQ(l.planner, "learned");
}

// The answers say which planner ranked them (the replies' `planner`): the configured one, or the
// learned one's fallback to the cost on layers it was not trained on.
TEST(PlanService, AnswersNameThePlannerThatScoredThem) {
  std::vector<Eigen::Vector2d> through_car, beside;
  for (int j = 1; j <= 6; ++j) {
    through_car.emplace_back(20.0 + 8.0 * 0.5 * j, 0.0);
    beside.emplace_back(12.5, -8.0);
  }
  CheckQuery check = checkOf(through_car);
  check.trajectories.push_back(checkOf(beside).trajectories[0]);
  PlanQuery q;
  q.command = 1;
  q.ego.speed = 5.0;
  q.top_k = 2;

  Fixture learned(withPlanner("learned"));
  learned.fuseDemo();
  const PlanService learned_service(learned.map, learned.config);
  EXPECT_EQ(learned_service.plannerName(), "learned");
  EXPECT_EQ(learned_service.configuredParams().scorer, planner::Scorer::kLearned);
  const PlanOutcome lp = learned_service.plan(q);
  ASSERT_TRUE(lp.ok()) << lp.error;
  EXPECT_EQ(lp.result.scorer, planner::Scorer::kLearned) << lp.result.scorer_note;
  EXPECT_EQ(lp.planner, "learned");
  EXPECT_FALSE(lp.result.best.first_collision_t.has_value()) << "hard safety keeps the lead car out";
  const CheckOutcome lc = learned_service.check(check);
  ASSERT_TRUE(lc.ok()) << lc.error;
  EXPECT_EQ(lc.planner, "learned");
  ASSERT_EQ(lc.learned_scores.size(), 2u) << "six waypoints on the six layers: scored";
  // Three layers: ranked by the network over 3 s with the last layer held; the plan keeps the
  // three waypoints the layers cover.
  q.horizon_steps = 3;
  const PlanOutcome short_plan = learned_service.plan(q);
  ASSERT_TRUE(short_plan.ok()) << short_plan.error;
  EXPECT_EQ(short_plan.result.scorer, planner::Scorer::kLearned);
  EXPECT_EQ(short_plan.planner, "learned");
  EXPECT_EQ(short_plan.result.best.trajectory.waypoints.size(), 3u);
  const CheckOutcome short_check = learned_service.check(checkOf({{1, 0}, {2, 0}}));
  ASSERT_TRUE(short_check.ok()) << short_check.error;
  EXPECT_TRUE(short_check.learned_scores.empty());
  EXPECT_EQ(short_check.planner.rfind("learned (not scored: ", 0), 0u) << short_check.planner;
  q.horizon_steps = 0;

  Fixture ego(withPlanner("ego-speed"));
  ego.fuseDemo();
  const PlanService ego_service(ego.map, ego.config);
  EXPECT_EQ(ego_service.configuredParams().scorer, planner::Scorer::kCost);
  const PlanOutcome ep = ego_service.plan(q);
  ASSERT_TRUE(ep.ok()) << ep.error;
  EXPECT_EQ(ep.planner, "ego-speed");
  EXPECT_EQ(ep.result.scorer, planner::Scorer::kCost);
  const CheckOutcome ec = ego_service.check(check);
  ASSERT_TRUE(ec.ok()) << ec.error;
  EXPECT_EQ(ec.planner, "ego-speed");
  EXPECT_TRUE(ec.learned_scores.empty());

  // plan_sampler overrides the planner's sampler, and the name says so.
  ServerConfig overridden = withPlanner("ego-speed");
  overridden.plan_sampler = "reference";
  overridden.plan_unknown_road_cost = 1.0;
  Fixture o(overridden);
  const PlanService o_service(o.map, o.config);
  EXPECT_EQ(o_service.plannerName(), "ego-speed, reference sampler");
  EXPECT_DOUBLE_EQ(o_service.configuredParams().accel_max, planner::PlannerParams{}.accel_max);
  EXPECT_DOUBLE_EQ(o_service.configuredParams().unknown_road_cost, 1.0);
}

TEST(PlanService, PlannerLabelDropsTheNotesOwnTail) {
  using planner::Scorer;
  EXPECT_EQ(plannerLabel("ego-speed", Scorer::kCost, Scorer::kCost, ""), "ego-speed");
  EXPECT_EQ(plannerLabel("learned", Scorer::kLearned, Scorer::kLearned, ""), "learned");
  EXPECT_EQ(plannerLabel("learned", Scorer::kLearned, Scorer::kCost, "why: ranked by cost"),
            "learned (ranked by cost: why)");
  EXPECT_EQ(plannerLabel("learned", Scorer::kLearned, Scorer::kCost, "why: not scored", "not scored"),
            "learned (not scored: why)");
}

}  // namespace
}  // namespace occ4d::server
