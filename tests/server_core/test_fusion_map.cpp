// The fast fusion path against the naive per-voxel OctoMap reference, and the rule's behaviour.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>

#include "map_test_util.hpp"
#include "occ4d/server/naive_fusion.hpp"
#include "occ4d/server/time_layered_map.hpp"

using namespace occ4d;
using namespace occ4d::server;
using occ4d::testing::pose;
using occ4d::testing::randomFrame;
using occ4d::testing::smallGrid;

namespace {

struct FusionCase {
  const char* name;
  float frame_voxel;  // frame voxel edge; the map is at 0.2 m
  double yaw;         // ego yaw of the frames (rad)
  /// 0: every frame covers its whole grid. Else frames 0, 2, 3 carry an observed-cell mask of
  /// about this fraction (the same on every step, as the server's forecaster sends it, except
  /// frame 3 whose steps have masks of their own) and frame 1 none.
  double observed_fraction = 0.0;
  /// Frames 1 and 3 on a 0.2 m grid instead: coarse and fine frames into the same layers.
  bool mixed = false;
};

void applyMasks(ForecastFrame& f, int frame_number, double fraction) {
  if (fraction <= 0.0 || frame_number == 1) return;
  const std::vector<uint8_t> shared =
      occ4d::testing::randomMask(f.grid, fraction, 900 + uint64_t(frame_number));
  for (size_t s = 0; s < f.steps.size(); ++s)
    f.steps[s].occupancy.observed_mask =
        frame_number == 3 ? occ4d::testing::randomMask(f.grid, fraction, 950 + s) : shared;
}

class FastVsNaive : public ::testing::TestWithParam<FusionCase> {};

// Every voxel any frame covered must have the same belief in both maps (stored or implicit).
TEST_P(FastVsNaive, SameBeliefEverywhereAfterSeveralFrames) {
  const FusionCase c = GetParam();
  MapParams params;
  params.resolution = 0.2;
  params.window_radius = 1000;
  params.history_s = 100;
  TimeLayeredMap fast(params);
  NaiveLayeredMap naive(params);
  const GridSpec grid = smallGrid(c.frame_voxel);
  std::vector<ForecastFrame> frames;
  for (int i = 0; i < 4; ++i) {
    ForecastFrame f = randomFrame(c.mixed && (i % 2) ? smallGrid(0.2f) : grid, 3, 0.08, 100 + uint64_t(i),
                                  pose(0.2 * i, -0.2 * i, c.yaw * (1 + 0.1 * i)), 0.5 * i);
    applyMasks(f, i, c.observed_fraction);
    fast.fuse(f);
    naive.fuse(f);
    frames.push_back(std::move(f));
  }
  size_t compared = 0, occupied = 0;
  for (int64_t k = 0; k <= 5; ++k) {  // stamps 0..1.5 s, steps 0..1 s
    const LayerTree* tree = naive.tree(k);
    ASSERT_NE(tree, nullptr) << "layer " << k;
    for (auto it = tree->begin_leafs(), end = tree->end_leafs(); it != end; ++it) {
      const VoxelBelief nb = it->belief();
      const auto fb = fast.beliefAt(k, it.getKey());
      ASSERT_TRUE(fb.has_value()) << "layer " << k << " voxel covered by naive but unknown in fast";
      ASSERT_NEAR(fb->log_odds, nb.log_odds, 1e-5f);
      if (nb.cls != 0) {
        ++occupied;
        EXPECT_EQ(fb->cls, nb.cls);
        EXPECT_NEAR(fb->class_weight, nb.class_weight, 1e-5f);
        EXPECT_NEAR((fb->flow - nb.flow).norm(), 0.f, 1e-5f);
      }
      ++compared;
    }
  }
  EXPECT_GT(compared, 1000u);
  EXPECT_GT(occupied, 100u);

  // The other way round: every voxel the fast map knows, the naive one knows too. With masks,
  // this is where unobserved space must stay unknown (no node in the naive map).
  const float reach = 0.5f * grid.voxel_size.cwiseProduct(grid.dims.cast<float>()).norm() +
                      1.0f;  // frame 0's grid is the largest
  const LayerTree& keys = *naive.tree(0);
  octomap::OcTreeKey lo, hi;
  ASSERT_TRUE(keys.coordToKeyChecked(octomap::point3d(-reach, -reach, -reach), lo));
  ASSERT_TRUE(keys.coordToKeyChecked(octomap::point3d(reach, reach, reach), hi));
  size_t known = 0, unknown = 0;
  size_t in_grid0 = 0, unknown_in_grid0 = 0;  // layer 0 holds frame 0's step 0 only
  const Eigen::Isometry3f T0_ego_world = frames[0].T_world_ego.inverse().cast<float>();
  for (int64_t k = 0; k <= 5; ++k) {
    const LayerTree* tree = naive.tree(k);
    for (unsigned x = lo[0]; x <= hi[0]; ++x)
      for (unsigned y = lo[1]; y <= hi[1]; ++y)
        for (unsigned z = lo[2]; z <= hi[2]; ++z) {
          const octomap::OcTreeKey key{uint16_t(x), uint16_t(y), uint16_t(z)};
          const bool in_naive = tree->search(key) != nullptr;
          ASSERT_EQ(fast.beliefAt(k, key).has_value(), in_naive)
              << "layer " << k << " key (" << x << ", " << y << ", " << z << "): known in "
              << (in_naive ? "naive only" : "fast only");
          (in_naive ? known : unknown) += 1;
          if (k == 0 && grid.containsCell(frameCellOfMapCenter(T0_ego_world, grid, tree->centerOf(key)))) {
            ++in_grid0;
            if (!in_naive) ++unknown_in_grid0;
          }
        }
  }
  EXPECT_GT(unknown, known / 10);  // the region reaches past the grids (and, masked, into them)
  ASSERT_GT(in_grid0, 1000u);
  if (c.observed_fraction > 0.0)
    EXPECT_GT(double(unknown_in_grid0), 0.2 * double(in_grid0)) << "the mask left too little unobserved";
  else
    EXPECT_EQ(unknown_in_grid0, 0u) << "without a mask the whole grid is covered";
}

INSTANTIATE_TEST_SUITE_P(GridsAndPoses, FastVsNaive,
                         ::testing::Values(FusionCase{"same_size_aligned", 0.2f, 0.0},
                                           FusionCase{"same_size_rotated", 0.2f, 0.4},
                                           FusionCase{"coarse_to_fine_rotated", 0.5f, -0.7},
                                           FusionCase{"coarse_aligned", 0.4f, 0.0},
                                           FusionCase{"masked_same_size_aligned", 0.2f, 0.0, 0.5},
                                           FusionCase{"masked_same_size_rotated", 0.2f, 0.4, 0.6},
                                           FusionCase{"masked_coarse_to_fine_rotated", 0.5f, -0.7, 0.5},
                                           FusionCase{"masked_coarse_aligned", 0.4f, 0.0, 0.3},
                                           FusionCase{"mixed_coarse_and_fine_rotated", 0.5f, 0.3, 0.0, true},
                                           FusionCase{"masked_mixed_coarse_and_fine", 0.5f, -0.2, 0.5, true}),
                         [](const auto& info) { return std::string(info.param.name); });

// A query of many points resolves its time once and descends each layer from where the previous
// point's path left it (TimeLayeredMap::query); a query of one point goes through answerAtTime.
// Both must give the same answers bit for bit, in any point order, on layers and between them,
// and on layer times the naive map's: unknown where it holds no voxel, its probability elsewhere.
TEST_P(FastVsNaive, ManyPointQueriesAnswerAsOnePointAtATimeAndAsTheNaiveMap) {
  const FusionCase c = GetParam();
  MapParams params;
  params.resolution = 0.2;
  // Some points outside the window; frames 0 and 1 evicted leaves around their own ego poses,
  // so the naive map (which keeps them) is compared only well inside.
  params.window_radius = 6.0;
  params.history_s = 100;
  TimeLayeredMap fast(params);
  NaiveLayeredMap naive(params);
  const GridSpec grid = smallGrid(c.frame_voxel);
  for (int i = 0; i < 3; ++i) {
    ForecastFrame f = randomFrame(c.mixed && (i % 2) ? smallGrid(0.2f) : grid, 3, 0.08, 300 + uint64_t(i),
                                  pose(0.2 * i, -0.2 * i, c.yaw * (1 + 0.1 * i)), 0.5 * i);
    applyMasks(f, i, c.observed_fraction);
    fast.fuse(f);
    naive.fuse(f);
  }
  // Voxel centres and points off-centre in grid order over and past the frames, then shuffled.
  std::vector<Eigen::Vector3d> points;
  for (double x = -8.0; x <= 8.0; x += 0.2)
    for (double y = -8.0; y <= 8.0; y += 0.6)
      for (double z = -1.5; z <= 1.5; z += 0.5) points.emplace_back(x + 0.1, y + 0.1, z + 0.1);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-7.0, 7.0);
  for (int i = 0; i < 3000; ++i) points.emplace_back(u(rng), u(rng), 0.3 * u(rng));
  points.emplace_back(std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0);
  points.emplace_back(1e9, 0.0, 0.0);
  std::vector<Eigen::Vector3d> shuffled = points;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  const Eigen::Vector3d ego = fast.newestPose().translation();
  size_t occupied = 0, free = 0, unknown = 0, naive_compared = 0;
  for (const double t : {0.0, 0.5, 1.0, 1.5, 2.0, 0.125, 0.7, 1.25, 0.5 + 1e-8, 1.0 - 1e-8, 3.0, -1.0}) {
    for (const auto* pts : {&points, &shuffled}) {
      const std::vector<PointAnswer> batch = fast.query(*pts, t);
      ASSERT_EQ(batch.size(), pts->size());
      for (size_t i = 0; i < pts->size(); ++i) {
        const PointAnswer one = fast.query({(*pts)[i]}, t)[0];
        const PointAnswer& a = batch[i];
        ASSERT_EQ(a.state, one.state) << "t " << t << " point " << (*pts)[i].transpose();
        ASSERT_EQ(a.probability, one.probability) << "t " << t << " point " << (*pts)[i].transpose();
        ASSERT_EQ(a.cls, one.cls);
        ASSERT_EQ(a.flow_world, one.flow_world);
        (a.state == VoxelState::kOccupied ? occupied : a.state == VoxelState::kFree ? free : unknown) += 1;
        const double k = t / params.layer_dt;
        if (k != std::floor(k) || !(*pts)[i].allFinite() || ((*pts)[i] - ego).head<2>().norm() > 5.4)
          continue;
        const LayerTree* tree = naive.tree(int64_t(k));
        octomap::OcTreeKey key;
        if (!tree ||
            !tree->coordToKeyChecked(
                octomap::point3d(float((*pts)[i].x()), float((*pts)[i].y()), float((*pts)[i].z())), key))
          continue;
        const LayerNode* n = tree->search(key);
        ASSERT_EQ(a.state == VoxelState::kUnknown, n == nullptr) << "t " << t;
        if (n) {
          ASSERT_NEAR(a.probability, sigmoid(n->belief().log_odds), 1e-5f);
        }
        ++naive_compared;
      }
    }
  }
  EXPECT_GT(occupied, 100u);
  EXPECT_GT(free, 1000u);
  EXPECT_GT(unknown, 1000u);
  EXPECT_GT(naive_compared, 10000u);
}

// Free space is applied to stored leaves lazily; when a layer forgets its oldest coverage, every
// leaf that still owes it an update must be brought up to date first. With room for only two
// coverages per layer and seven frames into the same layers, the voxels the first frame reported
// (stored from the start, so no forgotten coverage shaped their prior) must still match the eager
// naive rule exactly.
void checkForgettingKeepsStoredLeavesExact(double observed_fraction, bool mixed = false) {
  MapParams params;
  params.resolution = 0.2;
  params.window_radius = 1000;
  params.history_s = 100;
  params.max_coverages_per_layer = 2;
  TimeLayeredMap fast(params);
  NaiveLayeredMap naive(params), first_only(params);
  for (int i = 0; i < 7; ++i) {
    // Mixed: 0.5 m frames and 0.2 m ones by turns into the same layers.
    const GridSpec grid = smallGrid(mixed && i % 2 == 0 ? 0.5f : 0.2f);
    // Same stamp every time: all frames land in layers 0..2, so each layer sees 7 coverages.
    ForecastFrame f = randomFrame(grid, 3, 0.08, 300 + uint64_t(i), pose(0.1 * i, 0.05 * i, 0.2 * i), 0.0);
    if (observed_fraction > 0.0)
      for (auto& step : f.steps)
        step.occupancy.observed_mask = occ4d::testing::randomMask(grid, observed_fraction, 700 + uint64_t(i));
    fast.fuse(f);
    naive.fuse(f);
    if (i == 0) first_only.fuse(f);
  }
  size_t stored = 0;
  for (int64_t k = 0; k <= 2; ++k) {
    ASSERT_EQ(fast.layers()[size_t(k)].coverages, 2u);
    const LayerTree* first = first_only.tree(k);
    ASSERT_NE(first, nullptr);
    for (auto it = first->begin_leafs(), end = first->end_leafs(); it != end; ++it) {
      if (it->belief().cls == 0) continue;  // not reported by the first frame
      const VoxelBelief nb = *naive.belief(k, it.getKey());
      const auto fb = fast.beliefAt(k, it.getKey());
      ASSERT_TRUE(fb.has_value());
      ASSERT_NEAR(fb->log_odds, nb.log_odds, 1e-5f) << "layer " << k;
      EXPECT_NEAR(fb->class_weight, nb.class_weight, 1e-5f);
      EXPECT_NEAR(fb->flow_weight, nb.flow_weight, 1e-5f);
      ++stored;
    }
  }
  EXPECT_GT(stored, 500u);
}

TEST(FastFusion, ForgettingCoveragesKeepsStoredLeavesExact) { checkForgettingKeepsStoredLeavesExact(0.0); }
TEST(FastFusion, ForgettingMaskedCoveragesKeepsStoredLeavesExact) {
  checkForgettingKeepsStoredLeavesExact(0.5);
}
TEST(FastFusion, ForgettingCoveragesOfCoarseAndFineFramesKeepsStoredLeavesExact) {
  checkForgettingKeepsStoredLeavesExact(0.0, true);
  checkForgettingKeepsStoredLeavesExact(0.4, true);
}

ForecastFrame singleVoxelFrame(double stamp, uint32_t steps, const Eigen::Vector3f& p_ego, uint8_t cls,
                               float prob) {
  ForecastFrame f;
  f.source_id = "t";
  f.stamp = stamp;
  f.dt = 0.5;
  f.grid = GridSpec::coarse();
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy.free_probability = 0.1f;
    if (prob > 0)
      s.occupancy.voxels.push_back({*f.grid.indexOf(p_ego), cls, prob, Eigen::Vector3f(-1, 0, 0)});
    f.steps.push_back(s);
  }
  return f;
}

}  // namespace

TEST(TimeLayers, StepsLandInAbsoluteLayers) {
  TimeLayeredMap map(MapParams{});
  map.fuse(singleVoxelFrame(10.0, 5, {5, 0, 0}, 4, 0.9f));
  const auto layers = map.layers();
  ASSERT_EQ(layers.size(), 5u);
  for (size_t j = 0; j < 5; ++j) {
    EXPECT_EQ(layers[j].key, 20 + int64_t(j));
    EXPECT_DOUBLE_EQ(layers[j].t, 10.0 + 0.5 * double(j));
  }
}

TEST(TimeLayers, TriStateAnswers) {
  TimeLayeredMap map(MapParams{});
  map.fuse(singleVoxelFrame(0.0, 1, {5.1f, 0.1f, 0.1f}, 4, 0.95f));
  const auto a = map.query({{5.1, 0.1, 0.1}, {20.0, 20.0, 0.0}, {60.0, 0.0, 0.0}}, 0.0);
  EXPECT_EQ(a[0].state, VoxelState::kOccupied);
  EXPECT_EQ(a[0].cls, 4);
  EXPECT_GT(a[0].probability, 0.5f);
  EXPECT_EQ(a[1].state, VoxelState::kFree);  // covered by the grid, not listed
  EXPECT_LT(a[1].probability, 0.5f);
  EXPECT_EQ(a[2].state, VoxelState::kUnknown);  // outside the grid: never covered
  // No layer at t = 5 s: beyond the horizon is unknown.
  EXPECT_EQ(map.query({{5.1, 0.1, 0.1}}, 5.0)[0].state, VoxelState::kUnknown);
}

TEST(TimeLayers, NewerForecastDominatesInTheMap) {
  TimeLayeredMap map(MapParams{});
  const Eigen::Vector3f p(5.1f, 0.1f, 0.1f);
  // Issued at t = 0: occupied at t = 1.0 (j = 2).
  map.fuse(singleVoxelFrame(0.0, 3, p, 4, 0.95f));
  EXPECT_EQ(map.query({p.cast<double>()}, 1.0)[0].state, VoxelState::kOccupied);
  // Issued at t = 0.5: free at t = 1.0 (j = 1). The newer, nearer forecast wins.
  map.fuse(singleVoxelFrame(0.5, 2, p, 4, 0.0f));
  EXPECT_EQ(map.query({p.cast<double>()}, 1.0)[0].state, VoxelState::kFree);
}

TEST(TimeLayers, ForgettingControlsHowFastOldBeliefFades) {
  for (double lambda : {0.3, 0.95}) {
    MapParams params;
    params.fusion.forgetting = lambda;
    TimeLayeredMap map(params);
    const Eigen::Vector3f p(5.1f, 0.1f, 0.1f);
    map.fuse(singleVoxelFrame(0.0, 1, p, 4, 0.95f));
    const float before = map.query({p.cast<double>()}, 0.0)[0].probability;
    map.fuse(singleVoxelFrame(0.0, 1, p, 4, 0.0f));
    const float after = map.query({p.cast<double>()}, 0.0)[0].probability;
    const float L_before = logit(before);
    const float L_expected = float(lambda) * L_before + logit(0.1f);
    EXPECT_NEAR(logit(after), std::max(L_expected, params.fusion.clamp_min), 1e-3f) << "lambda " << lambda;
  }
}

TEST(TimeLayers, InterpolatesBetweenLayers) {
  TimeLayeredMap map(MapParams{});
  const Eigen::Vector3f p(5.1f, 0.1f, 0.1f);
  ForecastFrame f = singleVoxelFrame(0.0, 2, p, 4, 0.95f);
  f.steps[1].occupancy.voxels.clear();  // occupied at t = 0, free at t = 0.5
  map.fuse(f);
  const float p0 = map.query({p.cast<double>()}, 0.0)[0].probability;
  const float p1 = map.query({p.cast<double>()}, 0.5)[0].probability;
  const float pm = map.query({p.cast<double>()}, 0.125)[0].probability;
  EXPECT_NEAR(pm, 0.75f * p0 + 0.25f * p1, 1e-5f);
  EXPECT_EQ(map.query({p.cast<double>()}, 0.125)[0].state, VoxelState::kOccupied);
  EXPECT_EQ(map.query({p.cast<double>()}, 0.375)[0].state, VoxelState::kFree);
  EXPECT_EQ(map.query({p.cast<double>()}, 0.75)[0].state, VoxelState::kUnknown);  // past the last layer
}

TEST(TimeLayers, RollingWindowEvictsFarVoxelsAndRetentionDropsOldLayers) {
  MapParams params;
  params.window_radius = 30.0;
  params.history_s = 1.0;
  TimeLayeredMap map(params);
  map.fuse(singleVoxelFrame(0.0, 1, {5.1f, 0.1f, 0.1f}, 4, 0.95f));
  const size_t car_voxels = map.layers()[0].voxels;  // one coarse voxel resampled onto 0.2 m
  ASSERT_GT(car_voxels, 0u);
  // The ego drives 40 m on: the voxel at x = 5 is now 35 m behind, outside the 30 m window.
  ForecastFrame f = singleVoxelFrame(0.5, 1, {5.1f, 0.1f, 0.1f}, 4, 0.95f);
  f.T_world_ego = pose(40, 0, 0);
  map.fuse(f);
  auto layers = map.layers();
  ASSERT_EQ(layers.size(), 2u);
  EXPECT_EQ(layers[0].voxels, 0u);          // evicted from layer t = 0
  EXPECT_EQ(layers[1].voxels, car_voxels);  // the new one at x = 45 stays
  EXPECT_EQ(map.query({{5.1, 0.1, 0.1}}, 0.0)[0].state, VoxelState::kUnknown);
  EXPECT_EQ(map.query({{45.1, 0.1, 0.1}}, 0.5)[0].state, VoxelState::kOccupied);
  // 1.5 s later the t = 0 layer falls out of the 1 s history.
  ForecastFrame g = singleVoxelFrame(1.5, 1, {5.1f, 0.1f, 0.1f}, 4, 0.95f);
  g.T_world_ego = pose(40, 0, 0);
  map.fuse(g);
  layers = map.layers();
  ASSERT_EQ(layers.size(), 2u);
  EXPECT_EQ(layers[0].key, 1);
  EXPECT_EQ(layers[1].key, 3);
}

namespace occ4d::server {
namespace {

// Ego status the planner reads from the map: speed from the two newest frame poses, acceleration
// from the speeds between the three newest (0 until they exist).
TEST(EgoStatus, SpeedAndAccelerationFromTheNewestPoses) {
  MapParams params;
  params.window_radius = 1000;
  TimeLayeredMap map(params);
  const GridSpec grid = occ4d::testing::smallGrid(0.4f);
  auto frameAt = [&](double x, double stamp) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation().x() = x;
    return occ4d::testing::randomFrame(grid, 2, 0.01, 7, T, stamp);
  };
  map.fuse(frameAt(0.0, 10.0));
  EXPECT_EQ(map.egoSpeed(), 0.0);
  EXPECT_EQ(map.egoAcceleration(), 0.0);
  map.fuse(frameAt(4.0, 10.5));  // 8 m/s
  EXPECT_NEAR(map.egoSpeed(), 8.0, 1e-9);
  EXPECT_EQ(map.egoAcceleration(), 0.0);
  map.fuse(frameAt(9.0, 11.0));  // 10 m/s: +2 m/s over 0.5 s
  EXPECT_NEAR(map.egoSpeed(), 10.0, 1e-9);
  EXPECT_NEAR(map.egoAcceleration(), 4.0, 1e-9);
}

}  // namespace
}  // namespace occ4d::server

// LayerSummary::changed_at (what the ROS 2 output republishes by): a frame marks the layers it
// fused into with the map's new version, and only those; a frame that follows the present into
// one layer leaves the others as they were.
TEST(FastFusion, LayersRecordTheVersionThatLastChangedThem) {
  GridSpec grid;
  grid.origin = {-2.f, -2.f, -1.f};
  grid.voxel_size = {0.2f, 0.2f, 0.2f};
  grid.dims = {20, 20, 10};
  MapParams params;
  params.history_s = 10.0;
  TimeLayeredMap map(params);
  auto changedAt = [&map] {
    std::map<int64_t, uint64_t> out;
    for (const LayerSummary& l : map.layers()) out[l.key] = l.changed_at;
    return out;
  };
  map.fuse(occ4d::testing::randomFrame(grid, 2, 0.01, 1, Eigen::Isometry3d::Identity(), 2.0));
  EXPECT_EQ(map.version(), 1u);
  EXPECT_EQ(changedAt(), (std::map<int64_t, uint64_t>{{4, 1}, {5, 1}}));
  // A follower's frame stamped 2.5: step 0 into layer 5, step 1 into a new layer 6; layer 4 stays.
  map.fuse(occ4d::testing::randomFrame(grid, 2, 0.01, 2, Eigen::Isometry3d::Identity(), 2.5),
           FrameClock::kFollowsPresent);
  EXPECT_EQ(changedAt(), (std::map<int64_t, uint64_t>{{4, 1}, {5, 2}, {6, 2}}));
  // Moving the present far enough evicts leaves of the old layers from the rolling window: changed too.
  map.fuse(
      occ4d::testing::randomFrame(grid, 1, 0.01, 3, Eigen::Isometry3d(Eigen::Translation3d(500, 0, 0)), 3.0));
  for (const auto& [key, at] : changedAt()) EXPECT_EQ(at, 3u) << "layer " << key;
}

// Issue 30 D4: the node memory of a frame's new leaves is faulted in before the writer lock
// (NodeArena::prepare, sized from what earlier frames measured). What fuse reports of it: the
// leaves it created, and that preparing happened outside the lock.
TEST(FastFusion, FramesReportTheLeavesTheyCreatedAndPrepareTheirMemoryFirst) {
  MapParams p;
  p.resolution = 0.512;  // the coarse grid's native resolution: one map voxel per frame voxel
  TimeLayeredMap map(p);
  const ForecastFrame first =
      occ4d::testing::randomFrame(GridSpec::coarse(), 1, 0.05, 7, Eigen::Isometry3d::Identity(), 0.0);
  const FuseStats a = map.fuse(first);
  EXPECT_GT(a.map_reports, 20000u);
  EXPECT_EQ(a.new_leaves, a.map_reports) << "an empty layer: every report is a new leaf";
  EXPECT_GE(a.memory_ms, 0.0);
  ForecastFrame again = first;
  again.sequence = 1;
  const FuseStats b = map.fuse(again);  // the same stamp and voxels: the same layer and leaves
  EXPECT_EQ(b.map_reports, a.map_reports);
  EXPECT_EQ(b.new_leaves, 0u);
  // What prepare faulted in waits in the pool for the next arena: asking again maps nothing new.
  const size_t ready = NodeArena::prepare(8u << 20);
  EXPECT_GE(ready, size_t(8u << 20));
  EXPECT_EQ(NodeArena::prepare(8u << 20), ready);
}
