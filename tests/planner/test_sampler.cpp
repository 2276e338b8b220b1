#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "occ4d/planner/trajectory.hpp"

namespace occ4d::planner {
namespace {

std::vector<double> horizon(int n, double dt = 0.5) {
  std::vector<double> t;
  for (int j = 1; j <= n; ++j) t.push_back(j * dt);
  return t;
}

TEST(Sampler, DeterministicPerSeedAndDifferentAcrossSeeds) {
  const PlannerParams p;
  const EgoState ego{6.0, 0.01};
  const auto a = sampleCandidates(ego, horizon(6), p, 7);
  const auto b = sampleCandidates(ego, horizon(6), p, 7);
  const auto c = sampleCandidates(ego, horizon(6), p, 8);
  ASSERT_EQ(a.size(), 1800u);
  ASSERT_EQ(b.size(), 1800u);
  size_t differ = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].trajectory.waypoints.size(), 6u);
    for (size_t j = 0; j < 6; ++j) {
      EXPECT_EQ(a[i].trajectory.waypoints[j].p_ego, b[i].trajectory.waypoints[j].p_ego);
      EXPECT_EQ(a[i].trajectory.waypoints[j].heading, b[i].trajectory.waypoints[j].heading);
    }
    differ += a[i].trajectory.waypoints.back().p_ego != c[i].trajectory.waypoints.back().p_ego;
  }
  EXPECT_GT(differ, 1700u);
}

TEST(Sampler, EgoSpeedProfileStartsEveryCandidateAtTheEgoSpeed) {
  PlannerParams p;
  applySamplerProfile(SamplerProfile::kEgoSpeed, &p);
  EXPECT_EQ(p.random_speed_probability, 0.0);
  EXPECT_EQ(p.accel_min, kEgoSpeedAccelMin);
  EXPECT_EQ(p.accel_max, kEgoSpeedAccelMax);
  const EgoState ego{6.0, 0.0};
  const auto ego_speed = sampleCandidates(ego, horizon(6), p, 7);
  // From 6 m/s with a in [-3, 2] m/s^2: after 0.5 s between 4.5 and 7 m/s.
  double lo = 1e9, hi = -1e9;
  for (const Candidate& c : ego_speed) {
    const Waypoint& w = c.trajectory.waypoints[0];
    EXPECT_GE(w.speed, 4.5 - 1e-9);
    EXPECT_LE(w.speed, 7.0 + 1e-9);
    lo = std::min(lo, w.speed), hi = std::max(hi, w.speed);
  }
  EXPECT_LT(lo, 4.7);  // the whole range is drawn
  EXPECT_GT(hi, 6.8);
  // The reference draws 80 % of the start speeds from U(0, 15): many are far from 6 m/s.
  applySamplerProfile(SamplerProfile::kReference, &p);
  EXPECT_EQ(p.accel_min, PlannerParams{}.accel_min);
  EXPECT_EQ(p.random_speed_probability, PlannerParams{}.random_speed_probability);
  int far = 0;
  for (const Candidate& c : sampleCandidates(ego, horizon(6), p, 7))
    far += c.trajectory.waypoints[0].speed > 10.0 || c.trajectory.waypoints[0].speed < 1.0;
  EXPECT_GT(far, 400);
}

TEST(Sampler, ProfileNames) {
  for (SamplerProfile s : {SamplerProfile::kReference, SamplerProfile::kEgoSpeed})
    EXPECT_EQ(samplerProfileFromName(samplerProfileName(s)), s);
  EXPECT_EQ(samplerProfileName(SamplerProfile::kEgoSpeed), "ego-speed");
  EXPECT_FALSE(samplerProfileFromName("fast"));
  EXPECT_FALSE(samplerProfileFromName(""));
}

TEST(Sampler, ShapesFollowTheStp3Mix) {
  const PlannerParams p;
  const auto cands = sampleCandidates({8.0, 0.0}, horizon(6), p, 3);
  std::map<CandidateShape, int> count;
  int mirrored = 0;
  for (const auto& c : cands) {
    ++count[c.shape];
    mirrored += c.mirrored;
    for (const auto& wp : c.trajectory.waypoints) {
      EXPECT_GE(wp.speed, 0.0);
      EXPECT_TRUE(wp.p_ego.allFinite());
    }
    if (c.shape == CandidateShape::kStraight)
      for (const auto& wp : c.trajectory.waypoints) {
        EXPECT_EQ(wp.p_ego.y(), 0.0);
        EXPECT_EQ(wp.heading, 0.0);
      }
  }
  EXPECT_EQ(count[CandidateShape::kStraight], 360);  // 20 %
  EXPECT_EQ(mirrored, 720);                          // half of the 80 % curves
  const int curves = count[CandidateShape::kCircle] + count[CandidateShape::kClothoid];
  ASSERT_EQ(curves, 1440);
  // Circles with p = 0.2: 288 expected, binomial sd 15.
  EXPECT_NEAR(count[CandidateShape::kCircle], 288, 60);
}

TEST(Sampler, SortedByFinalLateralOffsetAndCommandThirds) {
  const PlannerParams p;
  const auto cands = sampleCandidates({5.0, 0.0}, horizon(6), p, 11);
  for (size_t i = 1; i < cands.size(); ++i)
    EXPECT_GE(cands[i - 1].trajectory.waypoints.back().p_ego.y(),
              cands[i].trajectory.waypoints.back().p_ego.y());

  const auto [l0, l1] = commandRange(cands.size(), Command::kLeft);
  const auto [f0, f1] = commandRange(cands.size(), Command::kForward);
  const auto [r0, r1] = commandRange(cands.size(), Command::kRight);
  EXPECT_EQ(l0, 0u);
  EXPECT_EQ(l1, 600u);
  EXPECT_EQ(f0, 600u);
  EXPECT_EQ(f1, 1200u);
  EXPECT_EQ(r0, 1200u);
  EXPECT_EQ(r1, 1800u);
  EXPECT_EQ(commandRange(cands.size(), std::nullopt), std::make_pair(size_t(0), size_t(1800)));
  for (size_t i = l0; i < l1; ++i) EXPECT_GT(cands[i].trajectory.waypoints.back().p_ego.y(), 0.0) << i;
  for (size_t i = r0; i < r1; ++i) EXPECT_LT(cands[i].trajectory.waypoints.back().p_ego.y(), 0.0) << i;
  // Every straight candidate is in the forward third.
  for (size_t i = 0; i < cands.size(); ++i)
    if (cands[i].shape == CandidateShape::kStraight) {
      EXPECT_TRUE(i >= f0 && i < f1) << i;
    }
}

TEST(Sampler, CurvesBendWithTheEgoCurvatureAndMirroredOnesTheOtherWay) {
  const PlannerParams p;
  for (double kappa : {0.05, -0.05}) {
    const auto cands = sampleCandidates({7.0, kappa}, horizon(6), p, 5);
    for (const auto& c : cands) {
      if (c.shape == CandidateShape::kStraight) continue;
      const double y = c.trajectory.waypoints.back().p_ego.y();
      const double side = (kappa > 0 ? 1.0 : -1.0) * (c.mirrored ? -1.0 : 1.0);
      EXPECT_GT(side * y, 0.0);
    }
  }
}

TEST(Sampler, PositionsFollowHeadings) {
  // With dense times, consecutive positions must advance along the mean heading: this checks the
  // closed-form circle and clothoid placement (Fresnel) against the heading law theta(s).
  const PlannerParams p;
  std::vector<double> dense;
  for (int i = 1; i <= 300; ++i) dense.push_back(0.01 * i);
  const auto cands = sampleCandidates({9.0, 0.02}, dense, p, 17);
  int checked = 0;
  for (const auto& c : cands) {
    const auto& w = c.trajectory.waypoints;
    // From step 20 on the arc length travelled dominates the step, so the chord of a clothoid
    // deviates from the mean of its end headings by c ds^2 / 8 <= |dh| / 80; circles and lines
    // have no deviation at all. A wrong curvature rate or Fresnel scaling is off by O(|dh|).
    for (size_t i = 20; i < w.size(); ++i) {
      const Eigen::Vector2d d = w[i].p_ego - w[i - 1].p_ego;
      if (d.norm() < 1e-3) continue;
      const double dh = w[i].heading - w[i - 1].heading;
      if (std::fabs(dh) > 0.2) continue;  // tight spirals: too few samples per turn
      const double mean = 0.5 * (w[i].heading + w[i - 1].heading);
      const double err = std::remainder(std::atan2(d.y(), d.x()) - mean, 2 * M_PI);
      ASSERT_LT(std::fabs(err), 1e-7 + std::fabs(dh) / 40) << "shape " << int(c.shape) << " step " << i;
      ++checked;
    }
  }
  EXPECT_GT(checked, 100000);
}

TEST(Sampler, BrakingStopsInsteadOfReversing) {
  PlannerParams p;
  p.accel_min = -3.0;
  p.accel_max = -3.0;
  p.random_speed_probability = 0.0;  // all start at v0
  const auto cands = sampleCandidates({3.0, 0.0}, horizon(6), p, 1);
  for (const auto& c : cands) {
    if (c.shape != CandidateShape::kStraight) continue;
    // v0 = 3, a = -3: stops after 1 s at 1.5 m and stays there.
    EXPECT_NEAR(c.trajectory.waypoints[1].p_ego.x(), 1.5, 1e-12);
    EXPECT_NEAR(c.trajectory.waypoints[5].p_ego.x(), 1.5, 1e-12);
    EXPECT_EQ(c.trajectory.waypoints[5].speed, 0.0);
  }
}

TEST(Sampler, HeadingsFromPositions) {
  Trajectory t;
  t.waypoints = {{0.5, {1, 0}, NAN, 0}, {1.0, {2, 1}, NAN, 0}, {1.5, {2, 1}, NAN, 0}};
  fillHeadingsFromPositions(t);
  EXPECT_NEAR(t.waypoints[0].heading, 0.0, 1e-12);
  EXPECT_NEAR(t.waypoints[1].heading, M_PI / 4, 1e-12);
  EXPECT_NEAR(t.waypoints[2].heading, M_PI / 4, 1e-12);  // standing still keeps the heading
}

}  // namespace
}  // namespace occ4d::planner
