#include <gtest/gtest.h>

#include "occ4d/model/fusion.hpp"

using namespace occ4d;

TEST(Fusion, WeightFallsWithHorizon) {
  FusionParams p;
  for (uint32_t j = 1; j < 8; ++j) EXPECT_LT(p.weight(j), p.weight(j - 1));
  EXPECT_DOUBLE_EQ(p.weight(0), p.horizon_weight);
}

TEST(Fusion, LogOddsRuleIsLambdaLPlusWLogit) {
  FusionParams p;
  p.forgetting = 0.6;
  const float L = 1.0f, w = 0.5f, prob = 0.8f;
  EXPECT_NEAR(fuseLogOdds(L, prob, w, p), 0.6f * L + w * std::log(0.8f / 0.2f), 1e-6f);
  EXPECT_FLOAT_EQ(fuseLogOdds(100.f, 0.99f, 1.f, p), p.clamp_max);
  EXPECT_FLOAT_EQ(fuseLogOdds(-100.f, 0.01f, 1.f, p), p.clamp_min);
}

// A forecast made later for the same absolute time has a smaller j, so a larger weight, and the
// older belief has faded by lambda: the newer one decides.
TEST(Fusion, NewerForecastDominatesOlder) {
  FusionParams p;
  VoxelBelief b;
  fuseReport(b, 4, 0.95f, Eigen::Vector3f(1, 0, 0), float(p.weight(3)), p);  // old, j = 3: car
  EXPECT_GT(sigmoid(b.log_odds), 0.5f);
  fuseFree(b, 0.05f, float(p.weight(2)), p);  // newer, j = 2: free
  EXPECT_LT(sigmoid(b.log_odds), 0.5f);

  VoxelBelief c;
  fuseReport(c, 4, 0.9f, Eigen::Vector3f::Zero(), float(p.weight(4)), p);  // old says car
  fuseReport(c, 7, 0.9f, Eigen::Vector3f::Zero(), float(p.weight(1)), p);  // newer says pedestrian
  EXPECT_EQ(c.cls, 7);
}

TEST(Fusion, FlowIsWeightedMeanWithForgetting) {
  FusionParams p;
  p.forgetting = 0.5;
  VoxelBelief b;
  fuseReport(b, 4, 1.0f, Eigen::Vector3f(2, 0, 0), 1.0f, p);
  fuseReport(b, 4, 1.0f, Eigen::Vector3f(0, 2, 0), 1.0f, p);
  // weights: old 0.5, new 1.0 -> (2*0.5, 2*1.0) / 1.5
  EXPECT_NEAR(b.flow.x(), 1.0f / 1.5f, 1e-6f);
  EXPECT_NEAR(b.flow.y(), 2.0f / 1.5f, 1e-6f);
}

TEST(Fusion, ParamsValidateWithMessages) {
  FusionParams p;
  std::string why;
  why = p.isValid().message;
  EXPECT_TRUE(why.empty());
  p.forgetting = 1.5;
  why = p.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("forgetting"), std::string::npos);
}

TEST(TimeKeying, RoundsToNearestLayer) {
  EXPECT_EQ(layerKey(0.0, 0.5), 0);
  EXPECT_EQ(layerKey(0.24, 0.5), 0);
  EXPECT_EQ(layerKey(0.26, 0.5), 1);
  EXPECT_EQ(layerKey(1000.5, 0.5), 2001);
  EXPECT_EQ(layerKey(-0.74, 0.5), -1);
}
