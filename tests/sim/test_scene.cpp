// The simulator's ground truth: determinism, label validity, flow and action definitions.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/rng.hpp"
#include "occ4d/sim/scene.hpp"
#include "occ4d/sim/sequence.hpp"

using namespace occ4d;
using namespace occ4d::sim;

namespace {
SequenceParams smallParams() {
  SequenceParams p;
  p.grid = GridSpec::coarse();
  return p;
}

bool sameFrames(const SequenceData& a, const SequenceData& b) {
  if (a.frames.size() != b.frames.size() || a.observed.size() != b.observed.size()) return false;
  for (size_t i = 0; i < a.frames.size(); ++i) {
    const auto &fa = a.frames[i], &fb = b.frames[i];
    if (fa.semantics.size() != fb.semantics.size() || fa.movable.size() != fb.movable.size()) return false;
    for (size_t k = 0; k < fa.semantics.size(); ++k)
      if (fa.semantics[k].index != fb.semantics[k].index || fa.semantics[k].label != fb.semantics[k].label)
        return false;
    for (size_t k = 0; k < fa.movable.size(); ++k)
      if (fa.movable[k].index != fb.movable[k].index || fa.movable[k].instance != fb.movable[k].instance ||
          fa.movable[k].flow != fb.movable[k].flow)
        return false;
  }
  for (size_t i = 0; i < a.observed.size(); ++i) {
    if (a.observed[i].voxels.size() != b.observed[i].voxels.size()) return false;
    for (size_t k = 0; k < a.observed[i].voxels.size(); ++k)
      if (a.observed[i].voxels[k].index != b.observed[i].voxels[k].index ||
          a.observed[i].voxels[k].flow != b.observed[i].voxels[k].flow)
        return false;
  }
  return a.ego_trajectory == b.ego_trajectory;
}
}  // namespace

TEST(Sequence, SameSeedSameSequenceOtherSeedOther) {
  const SequenceParams p = smallParams();
  const SequenceData a = generateSequence(p, 42, 3), b = generateSequence(p, 42, 3);
  EXPECT_TRUE(sameFrames(a, b));
  EXPECT_FALSE(sameFrames(a, generateSequence(p, 43, 3)));
  EXPECT_FALSE(sameFrames(a, generateSequence(p, 42, 4)));
}

class SequenceLayouts : public ::testing::TestWithParam<RoadLayout> {};

TEST_P(SequenceLayouts, LabelsAreValidSortedAndConsistent) {
  SequenceParams p = smallParams();
  p.scene.layout = GetParam();
  p.future = 6;
  for (uint64_t idx = 0; idx < 3; ++idx) {
    const SequenceData s = generateSequence(p, 7, idx);
    EXPECT_EQ(s.layout, layoutName(GetParam()));
    ASSERT_EQ(s.frames.size(), 9u);
    ASSERT_EQ(s.observed.size(), 3u);
    ASSERT_EQ(s.ego_trajectory.size(), 6u);
    ASSERT_EQ(s.actions.size(), 6u);
    std::set<int> classes;
    for (const FrameData& f : s.frames) {
      ASSERT_FALSE(f.semantics.empty());
      for (size_t k = 0; k < f.semantics.size(); ++k) {
        ASSERT_GE(f.semantics[k].label, 1);
        ASSERT_LE(f.semantics[k].label, 16);
        if (k) {
          ASSERT_LT(f.semantics[k - 1].index, f.semantics[k].index);
        }
        classes.insert(f.semantics[k].label);
        // Fine-grained movable voxels lie inside their object's box (the inflated label).
        if (isMovableClass(f.semantics[k].label)) {
          auto it = std::lower_bound(f.movable.begin(), f.movable.end(), f.semantics[k].index,
                                     [](const MovableLabel& m, uint32_t i) { return m.index < i; });
          ASSERT_TRUE(it != f.movable.end() && it->index == f.semantics[k].index);
        }
      }
      for (size_t k = 0; k < f.movable.size(); ++k) {
        ASSERT_TRUE(isMovableClass(f.movable[k].cls));
        ASSERT_GT(f.movable[k].instance, 0u);
        if (k) {
          ASSERT_LT(f.movable[k - 1].index, f.movable[k].index);
        }
      }
    }
    EXPECT_TRUE(classes.count(int(SemanticClass::kDriveableSurface)));
    EXPECT_TRUE(classes.count(int(SemanticClass::kSidewalk)));
  }
}

INSTANTIATE_TEST_SUITE_P(AllLayouts, SequenceLayouts,
                         ::testing::Values(RoadLayout::kStraight, RoadLayout::kCurve,
                                           RoadLayout::kIntersection),
                         [](const ::testing::TestParamInfo<RoadLayout>& info) {
                           return layoutName(info.param);
                         });

TEST(Sequence, BackwardCentripetalFlowPointsAtThePreviousCentre) {
  SequenceParams p = smallParams();
  p.scene.min_vehicles = 10;
  const SequenceData s = generateSequence(p, 5, 0);
  int checked = 0, moving = 0;
  for (size_t fi = 1; fi < s.frames.size(); ++fi) {
    const FrameData& f = s.frames[fi];
    std::map<uint32_t, std::vector<Eigen::Vector3f>> targets;
    for (const MovableLabel& m : f.movable)
      targets[m.instance].push_back(s.grid.centerOfIndex(m.index) + m.flow);
    for (const auto& [id, t] : targets) {
      // Every voxel of an instance points at the same place: the instance's centre at t - dt.
      for (const auto& q : t) ASSERT_LT((q - t.front()).norm(), 1e-3f);
      // Which is the centroid of its box one frame earlier, up to the voxel rasterisation.
      Eigen::Vector3f c = Eigen::Vector3f::Zero();
      int n = 0;
      bool at_edge = false;
      for (const MovableLabel& m : s.frames[fi - 1].movable)
        if (m.instance == id) {
          c += s.grid.centerOfIndex(m.index), ++n;
          const Eigen::Vector3i cell = s.grid.cellOfIndex(m.index);
          at_edge = at_edge || cell.x() < 2 || cell.y() < 2 || cell.x() >= s.grid.dims.x() - 2 ||
                    cell.y() >= s.grid.dims.y() - 2;
        }
      // Skip boxes cut by the grid's edge, too small for a meaningful centroid, or sharing voxels
      // with another box (the lower id keeps them): their voxel centroid is not their centre.
      if (n < 8 || at_edge || std::abs(int(t.size()) - n) > n / 5) continue;
      c /= float(n);
      EXPECT_LT((c - t.front()).head<2>().norm(), 0.8f) << "instance " << id;
      ++checked;
      Eigen::Vector3f now = Eigen::Vector3f::Zero();
      for (const MovableLabel& m : f.movable)
        if (m.instance == id) now += s.grid.centerOfIndex(m.index);
      if ((now / float(t.size()) - c).norm() > 1.0f) ++moving;
    }
  }
  EXPECT_GT(checked, 10);
  EXPECT_GT(moving, 3);  // the scene moves
}

TEST(Sequence, ActionsAndCommandFollowTheEgoTrajectory) {
  const SequenceParams p = smallParams();
  for (uint64_t idx = 0; idx < 4; ++idx) {
    const SequenceData s = generateSequence(p, 11, idx);
    // Chaining the per-step deltas (each in the previous ego frame) reproduces the trajectory.
    Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
    for (size_t j = 0; j < s.actions.size(); ++j) {
      const EgoAction& a = s.actions[j];
      const double dyaw = a.curvature * a.delta.norm();
      Eigen::Isometry2d step = Eigen::Isometry2d::Identity();
      step.translation() = a.delta;
      step.linear() = Eigen::Rotation2Dd(dyaw).toRotationMatrix();
      T = T * step;
      EXPECT_LT((T.translation() - s.ego_trajectory[j]).norm(), 1e-6);
      EXPECT_NEAR((a.velocity * s.dt - a.delta).norm(), 0.0, 1e-9);
    }
    EXPECT_EQ(s.command, commandFromTrajectory(s.ego_trajectory));
    EXPECT_TRUE(s.frameAt(0)->T_world_ego.isApprox(s.T_world_present));
  }
}

TEST(Command, StP3LabelsFromTheFinalLateralOffset) {
  EXPECT_EQ(commandFromTrajectory({{5, 0}, {10, 2.5}}), Command::kLeft);
  EXPECT_EQ(commandFromTrajectory({{5, 0}, {10, -2.5}}), Command::kRight);
  EXPECT_EQ(commandFromTrajectory({{5, 3}, {10, 1.9}}), Command::kForward);
  EXPECT_EQ(commandFromTrajectory({{10, 2.0}}), Command::kForward);  // at +-2 m exactly: forward
}

TEST(Sequence, FineGridWorks) {
  SequenceParams p;
  p.grid = GridSpec::fine();
  p.future = 2;
  const SequenceData s = generateSequence(p, 1, 0);
  ASSERT_EQ(s.frames.size(), 5u);
  for (const FrameData& f : s.frames) {
    ASSERT_GT(f.semantics.size(), 262144u / 2);  // at least half the columns have ground
    for (const auto& v : f.semantics) ASSERT_LT(int64_t(v.index), p.grid.numVoxels());
  }
  // The ego sits 1.84 m above the ground: the road under it is in the voxel layer at z ~ -1.9 m.
  const auto road = p.grid.indexOf({1.0f, 0.1f, -1.9f});
  ASSERT_TRUE(road.has_value());
  const auto& sem = s.frameAt(0)->semantics;
  auto it = std::lower_bound(sem.begin(), sem.end(), *road,
                             [](const SemanticVoxel& v, uint32_t i) { return v.index < i; });
  ASSERT_TRUE(it != sem.end() && it->index == *road);
  EXPECT_EQ(it->label, uint8_t(SemanticClass::kDriveableSurface));
}

TEST(SequenceParams, RejectsBadSettings) {
  SequenceParams p;
  std::string why;
  why = p.isValid().message;
  EXPECT_TRUE(why.empty()) << why;
  p.future = 0;
  p.scene.max_vehicles = -1;
  why = p.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("future"), std::string::npos);
  EXPECT_NE(why.find("vehicles"), std::string::npos);
}

TEST(SceneParams, TrafficSpeedScaleSlowsVehiclesAndCyclistsOnly) {
  // The same seed with traffic at 0.2x: the vehicles' and cyclists' mean speed over the scene
  // falls to about a fifth (they brake for each other, so not exactly), pedestrians keep theirs,
  // and scale 1 is the default scene drawn identically.
  auto meanSpeeds = [](double scale, double* traffic, double* walkers) {
    SceneParams p;
    p.traffic_speed_scale = scale;
    double sum_t = 0.0, sum_w = 0.0;
    int n_t = 0, n_w = 0;
    for (uint64_t stream = 0; stream < 6; ++stream) {
      Rng rng(11, stream);
      const Scene s = Scene::generate(p, rng, -1.0, 2.0, 0.1);
      for (size_t i = 0; i < s.agents().size(); ++i) {
        const AgentKind k = s.agents()[i].kind;
        if (k == AgentKind::kParked) continue;
        for (double t = -1.0; t <= 2.0; t += 0.5) {
          const double v = s.agentAt(i, t).speed;
          if (k == AgentKind::kPedestrian) {
            sum_w += v, ++n_w;
          } else {
            sum_t += v, ++n_t;
          }
        }
      }
    }
    ASSERT_GT(n_t, 0);
    ASSERT_GT(n_w, 0);
    *traffic = sum_t / n_t;
    *walkers = sum_w / n_w;
  };
  double traffic_1 = 0.0, walkers_1 = 0.0, traffic_02 = 0.0, walkers_02 = 0.0;
  ASSERT_NO_FATAL_FAILURE(meanSpeeds(1.0, &traffic_1, &walkers_1));
  ASSERT_NO_FATAL_FAILURE(meanSpeeds(0.2, &traffic_02, &walkers_02));
  EXPECT_GT(traffic_1, 3.0);
  EXPECT_LT(traffic_02, 0.3 * traffic_1);
  EXPECT_GT(traffic_02, 0.1 * traffic_1);
  EXPECT_NEAR(walkers_02, walkers_1, 0.05 * walkers_1);

  SequenceParams def = smallParams(), one = smallParams();
  one.scene.traffic_speed_scale = 1.0;
  EXPECT_TRUE(sameFrames(generateSequence(def, 5, 1), generateSequence(one, 5, 1)));
  one.scene.traffic_speed_scale = 0.01;
  EXPECT_NE(one.isValid().message.find("traffic_speed_scale"), std::string::npos);
}
