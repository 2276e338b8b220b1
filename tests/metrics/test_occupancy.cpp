// Hand-computed IoU / mIoU / weighted mIoU_f cases (Drive-OccWorld appendix eqs. 1-3).
#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/metrics/occupancy.hpp"

using namespace occ4d::metrics;

namespace {
SparseLabels L(std::initializer_list<std::pair<uint32_t, int>> v) {
  SparseLabels out;
  for (auto [i, c] : v) out.push_back({i, uint8_t(c)});
  return out;
}
}  // namespace

TEST(ConfusionMatrix, IoUPerClassFromOneFrame) {
  // 10 voxels. gt: 0,1,2 = class 1, 3 = class 2. pred: 1,2,3 = class 1, 4 = class 2.
  ConfusionMatrix cm(3);
  ASSERT_TRUE(
      accumulateFrame(cm, L({{0, 1}, {1, 1}, {2, 1}, {3, 2}}), L({{1, 1}, {2, 1}, {3, 1}, {4, 2}}), 10).ok());
  EXPECT_EQ(cm.total(), 10u);
  EXPECT_EQ(cm.at(0, 0), 5u);  // voxels 5..9
  EXPECT_EQ(cm.at(1, 1), 2u);
  EXPECT_EQ(cm.at(1, 0), 1u);
  EXPECT_EQ(cm.at(2, 1), 1u);
  EXPECT_EQ(cm.at(0, 2), 1u);
  EXPECT_DOUBLE_EQ(cm.iou(1), 2.0 / 4.0);  // TP 2, FN 1 (v0), FP 1 (v3)
  EXPECT_DOUBLE_EQ(cm.iou(2), 0.0);        // TP 0, FN 1, FP 1
  EXPECT_DOUBLE_EQ(cm.iou(0), 5.0 / 7.0);
  EXPECT_DOUBLE_EQ(cm.meanIoU(), 0.25);  // classes 1 and 2, free excluded
}

TEST(ConfusionMatrix, FramesAreSummedBeforeTheIoU) {
  // Frame A gives class-1 IoU 2/4, frame B 1/1; the set IoU is (2+1)/(4+1) = 0.6, not 0.75.
  ConfusionMatrix cm(2);
  ASSERT_TRUE(accumulateFrame(cm, L({{0, 1}, {1, 1}, {2, 1}}), L({{1, 1}, {2, 1}, {3, 1}}), 10).ok());
  ASSERT_TRUE(accumulateFrame(cm, L({{5, 1}}), L({{5, 1}}), 10).ok());
  EXPECT_DOUBLE_EQ(cm.iou(1), 0.6);
}

TEST(ConfusionMatrix, AbsentClassIsSkippedInTheMean) {
  ConfusionMatrix cm(4);
  ASSERT_TRUE(accumulateFrame(cm, L({{0, 1}}), L({{0, 1}, {1, 2}}), 10).ok());
  EXPECT_TRUE(std::isnan(cm.iou(3)));
  EXPECT_DOUBLE_EQ(cm.meanIoU(), (1.0 + 0.0) / 2.0);
}

TEST(ConfusionMatrix, RejectsBadInput) {
  ConfusionMatrix cm(3);
  std::string why;
  why = accumulateFrame(cm, L({{2, 1}, {1, 1}}), {}, 10).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("sorted"), std::string::npos);
  why = accumulateFrame(cm, L({{1, 5}}), {}, 10).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("label"), std::string::npos);
  why = accumulateFrame(cm, L({{10, 1}}), {}, 10).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("outside the grid"), std::string::npos);
  EXPECT_EQ(cm.total(), 0u);  // nothing half-added
}

TEST(ConfusionMatrix, GmoGsoRemapCountsACarPredictedAsTruckAsGmo) {
  ConfusionMatrix cm(17);
  // car (4) -> truck (10): both GMO; sidewalk (13) -> terrain (14): both GSO; car -> vegetation.
  ASSERT_TRUE(accumulateFrame(cm, L({{0, 4}, {1, 13}, {2, 4}}), L({{0, 10}, {1, 14}, {2, 16}}), 10).ok());
  EXPECT_DOUBLE_EQ(cm.iou(4), 0.0);
  const ConfusionMatrix g = cm.remapped(gmoGsoMapping(), 3);
  EXPECT_DOUBLE_EQ(g.iou(1), 1.0 / 2.0);  // GMO: TP v0, FN v2
  EXPECT_DOUBLE_EQ(g.iou(2), 1.0 / 2.0);  // GSO: TP v1, FP v2
  const ConfusionMatrix b = cm.remapped(gmoBinaryMapping(), 2);
  EXPECT_DOUBLE_EQ(b.iou(1), 1.0 / 2.0);
}

TEST(ForecastScores, PresentPooledFutureAndWeightedFuture) {
  // f = 2. Step 0: perfect. Step 1: TP 1, FP 1 -> 1/2. Step 2: TP 1, FP 2, FN 1 -> 1/4.
  ForecastConfusion fc(2, 3);
  ASSERT_TRUE(fc.add(0, L({{0, 1}}), L({{0, 1}}), 10).ok());
  ASSERT_TRUE(fc.add(1, L({{0, 1}}), L({{0, 1}, {1, 1}}), 10).ok());
  ASSERT_TRUE(fc.add(2, L({{0, 1}, {2, 1}}), L({{0, 1}, {3, 1}, {4, 1}}), 10).ok());
  const OccupancyScores s = scoreForecast(fc, 2);
  EXPECT_DOUBLE_EQ(s.miou_present, 1.0);
  EXPECT_DOUBLE_EQ(s.miou_future, 2.0 / 6.0);                     // pooled: TP 2, FP 3, FN 1
  EXPECT_DOUBLE_EQ(s.miou_future_weighted, 0.5 * (0.5 + 0.375));  // eq. 3
  ASSERT_EQ(s.miou_per_step.size(), 3u);
  EXPECT_DOUBLE_EQ(s.miou_per_step[1], 0.5);
  EXPECT_DOUBLE_EQ(s.miou_per_step[2], 0.25);
  // A shorter horizon uses only the first step.
  const OccupancyScores s1 = scoreForecast(fc, 1);
  EXPECT_DOUBLE_EQ(s1.miou_future, 0.5);
  EXPECT_DOUBLE_EQ(s1.miou_future_weighted, 0.5);
  EXPECT_THROW(scoreForecast(fc, 3), std::invalid_argument);
}

TEST(ForecastScores, SetsAddUp) {
  ForecastConfusion a(2, 2), b(2, 2);
  ASSERT_TRUE(a.add(1, L({{0, 1}}), L({{0, 1}}), 4).ok());
  ASSERT_TRUE(b.add(1, L({{0, 1}}), L({{1, 1}}), 4).ok());
  a += b;
  EXPECT_DOUBLE_EQ(a.step(1).iou(1), 1.0 / 3.0);
}
