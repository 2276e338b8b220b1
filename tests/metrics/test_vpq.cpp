// VPQ_f on hand-made instances (Drive-OccWorld appendix eq. 4; Cam4DOcc's matching rules).
#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/metrics/vpq.hpp"

using namespace occ4d;
using namespace occ4d::metrics;

namespace {

// A row of 1 m voxels along x: voxel i has its centre at x = i + 0.5.
GridSpec row(int n) {
  GridSpec g;
  g.origin = {0.f, 0.f, 0.f};
  g.voxel_size = {1.f, 1.f, 1.f};
  g.dims = {n, 1, 1};
  return g;
}

std::vector<InstanceVoxel> gtSpan(uint32_t id, uint32_t a, uint32_t b) {
  std::vector<InstanceVoxel> v;
  for (uint32_t i = a; i <= b; ++i) v.push_back({i, id});
  return v;
}

struct Pred {
  std::vector<MovableVoxel> voxels;
  std::vector<uint32_t> ids;
  void span(uint32_t id, uint32_t a, uint32_t b) {
    for (uint32_t i = a; i <= b; ++i) {
      voxels.push_back({i, 1.0f, Eigen::Vector3f::Zero()});
      ids.push_back(id);
    }
  }
};

template <typename T>
void concat(std::vector<T>& a, const std::vector<T>& b) {
  a.insert(a.end(), b.begin(), b.end());
}

}  // namespace

TEST(VpqMatch, TruePositiveFalsePositiveFalseNegative) {
  std::vector<InstanceVoxel> gt = gtSpan(1, 0, 9);
  concat(gt, gtSpan(2, 30, 34));  // never predicted: FN
  Pred p;
  p.span(5, 0, 9);    // exact: TP with IoU 1
  p.span(6, 20, 22);  // nothing there: FP
  std::map<uint32_t, uint32_t> mapping;
  const PanopticCounts c = matchFrame(gt, p.voxels, p.ids, mapping, 0.2f);
  EXPECT_EQ(c.tp, 1);
  EXPECT_EQ(c.fp, 1);
  EXPECT_EQ(c.fn, 1);
  EXPECT_DOUBLE_EQ(c.iou_sum, 1.0);
  EXPECT_DOUBLE_EQ(c.iou_sum / c.denominator(), 1.0 / 2.0);  // 1 / (1 + 0.5 + 0.5)
  EXPECT_EQ(mapping.at(1), 5u);
}

TEST(VpqMatch, IoUMustBeStrictlyAboveTwoTenths) {
  std::map<uint32_t, uint32_t> m1, m2;
  Pred at;  // 2 of 10 voxels: IoU exactly 0.2 -> no match
  at.span(7, 0, 1);
  const PanopticCounts edge = matchFrame(gtSpan(1, 0, 9), at.voxels, at.ids, m1, 0.2f);
  EXPECT_EQ(edge.tp, 0);
  EXPECT_EQ(edge.fp, 1);
  EXPECT_EQ(edge.fn, 1);
  Pred above;  // 2 of 8 voxels: IoU 0.25 -> match
  above.span(7, 0, 1);
  const PanopticCounts ok = matchFrame(gtSpan(1, 0, 7), above.voxels, above.ids, m2, 0.2f);
  EXPECT_EQ(ok.tp, 1);
  EXPECT_EQ(ok.fp + ok.fn, 0);
  EXPECT_DOUBLE_EQ(ok.iou_sum, 0.25);
}

TEST(VpqMatch, IdSwitchCountsAsFalsePositiveAndFalseNegative) {
  std::map<uint32_t, uint32_t> mapping;
  Pred f0, f1, f2;
  f0.span(5, 0, 9);
  f1.span(7, 0, 9);  // same voxels, another id: not temporally consistent
  f2.span(7, 0, 9);  // from now on 7 is the track
  const PanopticCounts c0 = matchFrame(gtSpan(1, 0, 9), f0.voxels, f0.ids, mapping, 0.2f);
  const PanopticCounts c1 = matchFrame(gtSpan(1, 0, 9), f1.voxels, f1.ids, mapping, 0.2f);
  const PanopticCounts c2 = matchFrame(gtSpan(1, 0, 9), f2.voxels, f2.ids, mapping, 0.2f);
  EXPECT_EQ(c0.tp, 1);
  EXPECT_EQ(c1.tp, 0);
  EXPECT_EQ(c1.fp, 1);
  EXPECT_EQ(c1.fn, 1);
  EXPECT_DOUBLE_EQ(c1.iou_sum, 0.0);
  EXPECT_EQ(c2.tp, 1);
  EXPECT_EQ(mapping.at(1), 7u);
}

TEST(VpqMatch, OneToOneWhenTwoPredictionsOverlapOneInstance) {
  // gt 0..9; pred A = 0..4 (IoU 0.5), pred B = 5..9 (IoU 0.5): only one may match.
  Pred p;
  p.span(1, 0, 4);
  p.span(2, 5, 9);
  std::map<uint32_t, uint32_t> m;
  const PanopticCounts c = matchFrame(gtSpan(1, 0, 9), p.voxels, p.ids, m, 0.2f);
  EXPECT_EQ(c.tp, 1);
  EXPECT_EQ(c.fp, 1);
  EXPECT_EQ(c.fn, 0);
}

TEST(VpqCentres, ThresholdNmsAndMerging) {
  const GridSpec g = row(40);
  VpqParams p;
  p.nms_kernel = 7;
  // A soft peak: one centre at the maximum.
  std::vector<MovableVoxel> peak;
  const float probs[] = {0.2f, 0.5f, 0.9f, 0.5f, 0.2f};
  for (int i = 0; i < 5; ++i) peak.push_back({uint32_t(10 + i), probs[i], Eigen::Vector3f::Zero()});
  auto c = findInstanceCentres(g, peak, p);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_FLOAT_EQ(c[0].x(), 12.5f);
  // At the threshold (not above it) there is no centre.
  std::vector<MovableVoxel> faint = {{5, 0.1f, Eigen::Vector3f::Zero()}};
  EXPECT_TRUE(findInstanceCentres(g, faint, p).empty());
  // Two maxima 3 m apart (kernel 1: no suppression) merge into their mean; 5 m apart they stay.
  p.nms_kernel = 1;
  std::vector<MovableVoxel> two = {{10, 0.9f, Eigen::Vector3f::Zero()}, {13, 0.8f, Eigen::Vector3f::Zero()}};
  p.merge_distance = 4.0f;
  c = findInstanceCentres(g, two, p);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_FLOAT_EQ(c[0].x(), 12.0f);
  p.merge_distance = 2.0f;
  EXPECT_EQ(findInstanceCentres(g, two, p).size(), 2u);
  // A flat plateau (hard labels) is one blob, one centre at its middle.
  std::vector<MovableVoxel> flat;
  for (uint32_t i = 20; i < 26; ++i) flat.push_back({i, 1.0f, Eigen::Vector3f::Zero()});
  p.nms_kernel = 7;
  c = findInstanceCentres(g, flat, p);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_FLOAT_EQ(c[0].x(), 23.0f);
  // At most max_centres.
  p.nms_kernel = 1;
  p.merge_distance = 0.5f;
  p.max_centres = 2;
  std::vector<MovableVoxel> many;
  for (uint32_t i = 0; i < 10; ++i) many.push_back({i * 3, 0.5f + 0.01f * float(i), Eigen::Vector3f::Zero()});
  c = findInstanceCentres(g, many, p);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c[0].x(), 27.5f);  // the strongest first
}

namespace {
// Voxels a..b with backward flow pointing at x = target (the instance centre one frame earlier).
void blob(std::vector<MovableVoxel>& v, uint32_t a, uint32_t b, float target) {
  for (uint32_t i = a; i <= b; ++i)
    v.push_back({i, 1.0f, Eigen::Vector3f(target - (float(i) + 0.5f), 0.f, 0.f)});
}
}  // namespace

TEST(VpqSample, FlowPropagatesIdsAndScoresAPerfectForecast) {
  const GridSpec g = row(40);
  // Present: A at 2..5 (centre 4.0), B at 20..23 (centre 22.0). Next frame: A moved by 2 m.
  std::vector<std::vector<MovableVoxel>> pred(2);
  blob(pred[0], 2, 5, 4.0f);
  blob(pred[0], 20, 23, 22.0f);
  blob(pred[1], 4, 7, 4.0f);
  blob(pred[1], 20, 23, 22.0f);
  const auto ids = predictInstances(g, pred, VpqParams{});
  ASSERT_EQ(ids.size(), 2u);
  EXPECT_NE(ids[0][0], 0u);
  EXPECT_NE(ids[0][0], ids[0][4]);
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(ids[1][i], ids[0][0]);  // A keeps its id
  for (size_t i = 4; i < 8; ++i) EXPECT_EQ(ids[1][i], ids[0][4]);  // B keeps its id

  std::vector<std::vector<InstanceVoxel>> gt(2);
  gt[0] = gtSpan(11, 2, 5);
  concat(gt[0], gtSpan(12, 20, 23));
  gt[1] = gtSpan(11, 4, 7);
  concat(gt[1], gtSpan(12, 20, 23));
  VpqAccumulator acc;
  const PanopticCounts c = acc.addSample(g, gt, pred);
  EXPECT_EQ(c.tp, 4);
  EXPECT_DOUBLE_EQ(acc.vpq(), 1.0);

  // Wrong flow for B in the future (it points at A's old centre): B's voxels take A's id, the
  // merged instance matches A with IoU 0.5, and B is missed.
  std::vector<std::vector<MovableVoxel>> bad = pred;
  bad[1].clear();
  blob(bad[1], 4, 7, 4.0f);
  blob(bad[1], 20, 23, 4.0f);
  VpqAccumulator acc2;
  const PanopticCounts c2 = acc2.addSample(g, gt, bad);
  EXPECT_EQ(c2.tp, 3);
  EXPECT_EQ(c2.fn, 1);
  EXPECT_EQ(c2.fp, 0);
  EXPECT_NEAR(acc2.vpq(), 2.5 / 3.5, 1e-12);

  // A sample with no instance anywhere has no VPQ and does not pull the mean down.
  acc2.addSample(g, {{}, {}}, {{}, {}});
  EXPECT_EQ(acc2.samplesSkipped(), 1);
  EXPECT_NEAR(acc2.vpq(), 2.5 / 3.5, 1e-12);
}
