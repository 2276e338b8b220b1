// PlanService without DDS: what plan, check and rollout answer on a map, and why they refuse.

#include <gtest/gtest.h>

#include "cancel_book.hpp"
#include "plan_service.hpp"
#include "service_fixture.hpp"

namespace occ4d::server {
namespace {

using Fixture = ServiceFixture;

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
  const PlanAnswer plan = service.plan(PlanQuery{});
  EXPECT_EQ(plan.status, ReplyStatus::kNotReady);
  EXPECT_NE(plan.error.find("no forecast has been fused yet"), std::string::npos) << plan.error;
  const CheckAnswer check = service.check(checkOf({{1, 0}}));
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
  const PlanAnswer a = service.plan(q);
  ASSERT_TRUE(a.ok()) << a.error;
  EXPECT_EQ(a.result.best.trajectory.waypoints.size(), 6u) << "every fused future layer, up to 6";
  EXPECT_FALSE(a.result.best.first_collision_t.has_value());
  EXPECT_EQ(a.result.alternatives.size(), 2u);
  EXPECT_GT(a.result.candidates_sampled, 0u);
  EXPECT_DOUBLE_EQ(a.t0, f.map.newestStamp());
  EXPECT_GE(a.plan_ms, 0.0);

  // A horizon past the fused layers is refused with a reason.
  q.horizon_steps = 7;
  const PlanAnswer far = service.plan(q);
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
  const CheckAnswer a = service.check(q);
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
  const PlanAnswer a = service.plan(PlanQuery{}, control.get());
  EXPECT_EQ(a.status, ReplyStatus::kCancelled);
  EXPECT_EQ(a.error, kCancelledWhileRunning);
  // A refused request that was cancelled too is answered as cancelled.
  EXPECT_EQ(PlanService::refused<CheckAnswer>("bad", control.get()).status, ReplyStatus::kCancelled);
  EXPECT_EQ(PlanService::refused<CheckAnswer>("bad").status, ReplyStatus::kBadRequest);
}

TEST(PlanService, RolloutNeedsAForecasterAndObservations) {
  Fixture f;
  f.fuseDemo();
  {
    const PlanService none(f.map, f.config);
    const RolloutAnswer a = none.rollout(RolloutQuery{});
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
  const RolloutAnswer early = service.rollout(q);
  EXPECT_EQ(early.status, ReplyStatus::kNotReady) << early.error;

  for (int i = 0; i < 3; ++i) history.push_back(f.demo.observe(0.5 * i, f.grid));
  const RolloutAnswer a = service.rollout(q);
  ASSERT_TRUE(a.ok()) << a.error;
  EXPECT_EQ(a.result.steps.size(), 2u);
  EXPECT_GE(a.forecast_voxels.size(), a.result.steps.size()) << "one forecast per step planned";
}

}  // namespace
}  // namespace occ4d::server
