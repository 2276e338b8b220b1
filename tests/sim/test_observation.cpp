// The observation model on a hand-made scene: occlusion, range, noise off/on.
#include <gtest/gtest.h>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/observation.hpp"

using namespace occ4d;
using namespace occ4d::sim;

namespace {
std::vector<SemanticVoxel> sorted(std::vector<SemanticVoxel> v) {
  std::sort(v.begin(), v.end(),
            [](const SemanticVoxel& a, const SemanticVoxel& b) { return a.index < b.index; });
  return v;
}
bool has(const std::vector<ObservedVoxel>& v, uint32_t idx) {
  for (const auto& o : v)
    if (o.index == idx) return true;
  return false;
}
}  // namespace

TEST(Observation, WallHidesWhatIsBehindItButNotTheOtherSide) {
  const GridSpec g = GridSpec::coarse();
  std::vector<SemanticVoxel> truth;
  // A wall 10 m ahead (x = 10, y in [-3, 3], z in [-1.5, 1]), a car voxel behind it at x = 20,
  // one at x = -20 (behind the ego, nothing in between), and one beyond the sensor's range.
  for (float y = -3.f; y <= 3.f; y += 0.5f)
    for (float z = -1.5f; z <= 1.0f; z += 0.5f)
      truth.push_back({*g.indexOf({10.f, y, z}), uint8_t(SemanticClass::kManmade)});
  const uint32_t hidden = *g.indexOf({20.f, 0.f, 0.f});
  const uint32_t visible = *g.indexOf({-20.f, 0.f, 0.f});
  const uint32_t far = *g.indexOf({48.f, 40.f, 0.f});
  truth.push_back({hidden, uint8_t(SemanticClass::kCar)});
  truth.push_back({visible, uint8_t(SemanticClass::kCar)});
  truth.push_back({far, uint8_t(SemanticClass::kCar)});
  truth = sorted(truth);
  ObservationParams p;
  p.dropout = p.far_dropout = p.false_positive_rate = 0.0;
  Rng rng(1, 2);
  const auto obs = observe(g, truth, {}, Eigen::Vector3f::Zero(), -1.84f, p, rng);
  EXPECT_FALSE(has(obs, hidden));
  EXPECT_TRUE(has(obs, visible));
  EXPECT_FALSE(has(obs, far));
  EXPECT_TRUE(has(obs, *g.indexOf({10.f, 0.f, 0.f})));  // the wall's face itself
  // Without occlusion the hidden voxel is reported.
  p.occlusion = false;
  EXPECT_TRUE(has(observe(g, truth, {}, Eigen::Vector3f::Zero(), -1.84f, p, rng), hidden));
}

TEST(Observation, OffReportsTheTruthExactly) {
  const GridSpec g = GridSpec::coarse();
  const auto truth = sorted({{*g.indexOf({5.f, 1.f, -1.f}), 4}, {*g.indexOf({30.f, -2.f, -1.f}), 11}});
  const std::vector<MovableFlow> flows = {
      {truth[0].label == 4 ? truth[0].index : truth[1].index, {1.f, 2.f, 0.f}}};
  ObservationParams p;
  p.enabled = false;
  Rng rng(3, 4);
  const auto obs = observe(g, truth, flows, Eigen::Vector3f::Zero(), -1.84f, p, rng);
  ASSERT_EQ(obs.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(obs[i].index, truth[i].index);
    EXPECT_EQ(obs[i].probability, 1.0f);
  }
}

TEST(Observation, NoiseDropsAddsAndPerturbs) {
  const GridSpec g = GridSpec::coarse();
  // A flat open field of ground and a row of cars: no occlusion to speak of.
  std::vector<SemanticVoxel> truth;
  std::vector<MovableFlow> flows;
  for (float x = -40.f; x < 40.f; x += 0.512f)
    for (float y = -40.f; y < 40.f; y += 0.512f) truth.push_back({*g.indexOf({x, y, -1.9f}), 11});
  for (float x = 5.f; x < 40.f; x += 2.f) truth.push_back({*g.indexOf({x, 8.f, -1.f}), 4});
  truth = sorted(truth);
  for (const auto& v : truth)
    if (v.label == 4) flows.push_back({v.index, {0.5f, 0.f, 0.f}});
  ObservationParams p;
  p.false_positive_rate = 0.01;
  Rng rng(5, 6);
  const auto obs = observe(g, truth, flows, Eigen::Vector3f::Zero(), -1.84f, p, rng);
  size_t in_truth = 0, ghosts = 0;
  double flow_err = 0.0;
  int movable = 0;
  for (const auto& o : obs) {
    const bool t =
        std::binary_search(truth.begin(), truth.end(), SemanticVoxel{o.index, 0},
                           [](const SemanticVoxel& a, const SemanticVoxel& b) { return a.index < b.index; });
    (t ? in_truth : ghosts)++;
    EXPECT_GT(o.probability, 0.0f);
    EXPECT_LE(o.probability, 1.0f);
    if (t && o.cls == 4) {
      flow_err += (o.flow - Eigen::Vector3f(0.5f, 0.f, 0.f)).norm();
      ++movable;
    }
  }
  EXPECT_LT(in_truth, truth.size());  // dropout and range
  EXPECT_GT(in_truth, truth.size() / 2);
  EXPECT_GT(ghosts, 0u);
  ASSERT_GT(movable, 0);
  EXPECT_GT(flow_err / movable, 0.02);  // sd 0.1 per axis
  EXPECT_LT(flow_err / movable, 0.5);
  for (size_t i = 1; i < obs.size(); ++i) ASSERT_LT(obs[i - 1].index, obs[i].index);
}

TEST(Observation, ANamedLidarSeesTheGroundInRingsThatThinWithRange) {
  // A lane of road ahead (x 2..40 m, y -1..1 m): the voxel model sees all of it; nuScenes'
  // HDL-32E (beams 1.33 deg apart, 1.84 m up) sees only the cells its rings cross, so that
  // beyond ~12 m most of the lane is unseen, and more of it is seen near than far; the Pandar64's
  // fine beams near the horizon see more of the far road than the HDL-32E does.
  const GridSpec g = GridSpec::coarse();
  std::vector<SemanticVoxel> truth;
  for (float x = 2.f; x < 40.f; x += 0.512f)
    for (float y = -1.f; y <= 1.f; y += 0.512f) truth.push_back({*g.indexOf({x, y, -1.9f}), 11});
  truth = sorted(truth);
  ObservationParams p;
  p.dropout = p.far_dropout = p.false_positive_rate = 0.0;
  const auto seenIn = [&](SensorModel s, float x0, float x1) {
    p.sensor = s;
    Rng rng(7, 8);
    int n = 0;
    for (const auto& o : observe(g, truth, {}, Eigen::Vector3f::Zero(), -1.84f, p, rng)) {
      const float x = g.centerOfIndex(o.index).x();
      n += x >= x0 && x < x1;
    }
    return n;
  };
  int all_far = 0;
  for (const auto& v : truth) {
    const float x = g.centerOfIndex(v.index).x();
    all_far += x >= 16.f && x < 40.f;
  }
  EXPECT_EQ(seenIn(SensorModel::kVoxel, 16.f, 40.f), all_far);
  const int hdl_far = seenIn(SensorModel::kNuScenes32, 16.f, 40.f);
  EXPECT_GT(hdl_far, 0);
  EXPECT_LT(hdl_far, all_far / 3);
  EXPECT_GT(seenIn(SensorModel::kNuScenes32, 4.f, 10.f), seenIn(SensorModel::kNuScenes32, 10.f, 16.f));
  EXPECT_GT(seenIn(SensorModel::kPandar64, 16.f, 40.f), hdl_far);
  EXPECT_EQ(sensorFromName("nuscenes32"), SensorModel::kNuScenes32);
  EXPECT_FALSE(sensorFromName("hdl64").has_value());
  EXPECT_EQ(sensorBeamElevations(SensorModel::kNuScenes32).size(), 32u);
  EXPECT_EQ(sensorBeamElevations(SensorModel::kPandar64).size(), 64u);
}
