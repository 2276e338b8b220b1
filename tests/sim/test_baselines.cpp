// The evaluator's floor and ceiling on simulated sets: the oracle scores 100 on every IoU metric
// and 0 on L2 and collisions; the static baseline falls with the horizon on a moving scene.
#include <gtest/gtest.h>

#include <cmath>

#include "evaluation.hpp"

using namespace occ4d;
using namespace occ4d::sim;

namespace {
eval::MethodReport evaluate(eval::Baseline b, int future, int n) {
  SequenceParams p;
  p.future = future;
  p.scene.min_vehicles = 8;
  eval::MethodEvaluation e(b == eval::Baseline::kOracle ? "oracle" : "static");
  for (int i = 0; i < n; ++i) {
    const SequenceData gt = generateSequence(p, 123, uint64_t(i));
    std::string why;
    why = e.add(gt, eval::makeBaseline(gt, b)).message;
    EXPECT_TRUE(why.empty()) << why;
  }
  return e.report();
}
}  // namespace

TEST(Baselines, OracleIsTheCeiling) {
  const eval::MethodReport r = evaluate(eval::Baseline::kOracle, 6, 4);
  EXPECT_EQ(r.sequences, 4);
  for (const metrics::OccupancyScores* s : {&r.inflated, &r.fine_gmo_gso, &r.fine_semantic}) {
    EXPECT_DOUBLE_EQ(s->miou_present, 1.0);
    EXPECT_DOUBLE_EQ(s->miou_future, 1.0);
    EXPECT_DOUBLE_EQ(s->miou_future_weighted, 1.0);
  }
  for (const auto* h : {&r.planning.l2_noavg, &r.planning.l2_temavg, &r.planning.collision_noavg,
                        &r.planning.collision_temavg}) {
    EXPECT_DOUBLE_EQ(h->at1, 0.0);
    EXPECT_DOUBLE_EQ(h->at2, 0.0);
    EXPECT_DOUBLE_EQ(h->at3, 0.0);
  }
  // VPQ_f goes through centre NMS, flow grouping and propagation even for the ground truth, so it
  // is reported rather than assumed: high, but not necessarily 100.
  // The ground-truth ego seldom overlaps another agent (agents brake for it and never start on
  // top of each other); the few overlaps are lane changes cutting in, excluded from the rate.
  EXPECT_LE(r.planning.excluded_steps, 2);
  EXPECT_GT(r.vpq_samples, 0);
  EXPECT_GT(r.vpq, 0.6);
  EXPECT_LE(r.vpq, 1.0);
}

TEST(Baselines, StaticFallsWithTheHorizon) {
  const eval::MethodReport r = evaluate(eval::Baseline::kStatic, 6, 4);
  const auto& steps = r.inflated.miou_per_step;
  ASSERT_EQ(steps.size(), 7u);
  EXPECT_DOUBLE_EQ(steps[0], 1.0);  // the present is the ground truth
  EXPECT_LT(steps[1], 1.0);
  EXPECT_LT(steps[6], steps[1]);
  EXPECT_LT(steps[3], steps[1]);
  EXPECT_LT(r.inflated.miou_future, 0.8);
  EXPECT_LT(r.inflated.miou_future, r.inflated.miou_future_weighted);  // near steps count more
  // The static world stays where it is in the present frame; movable objects do not.
  EXPECT_GT(r.fine_gmo_gso.iou_future[2], 0.95);
  EXPECT_LT(r.fine_gmo_gso.iou_future[1], 0.8);
  // An ego that stands still: L2 grows with time.
  EXPECT_GT(r.planning.l2_noavg.at3, r.planning.l2_noavg.at1);
  EXPECT_GT(r.planning.l2_noavg.at1, 0.5);
  const eval::MethodReport o = evaluate(eval::Baseline::kOracle, 6, 4);
  EXPECT_LT(r.vpq, o.vpq);
}
