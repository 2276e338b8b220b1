// resampleStep against its definition: every map key whose centre's frame cell (as
// frameCellOfMapCenter names it) is a reported cell, found by testing every key in the frame's
// bounding box; sorted by morton code. Poses cover the separable (yaw-only) path and the general
// one, and positions that straddle the key-space midpoint (where all 16 key bits flip).

#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "map_test_util.hpp"
#include "occ4d/server/resample.hpp"
#include "occ4d/server/time_layered_map.hpp"

using namespace occ4d;
using namespace occ4d::server;

namespace {

struct ResampleCase {
  const char* name;
  float frame_voxel;
  double map_res;
  double x, y, z;     // ego position (m)
  double yaw, pitch;  // rad
};

class ResampleVsDefinition : public ::testing::TestWithParam<ResampleCase> {};

TEST_P(ResampleVsDefinition, SameKeysAndReportsInMortonOrder) {
  const ResampleCase c = GetParam();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(c.x, c.y, c.z);
  T.linear() = (Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(c.pitch, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  const GridSpec grid = occ4d::testing::smallGrid(c.frame_voxel);
  const ForecastFrame f = occ4d::testing::randomFrame(grid, 1, 0.2, 7, T, 0.0);
  const ForecastStep& step = f.steps[0];
  const Eigen::Isometry3f T_world_ego = T.cast<float>();
  EXPECT_EQ(isGravityAligned(T_world_ego), c.pitch == 0.0);

  LayerTree keys(c.map_res);
  std::vector<KeyedReport> got;
  resampleStep(step, grid, T_world_ego, keys, got);

  // The definition, by brute force over every key of the frame's world bounding box.
  std::map<uint32_t, const VoxelReport*> reported;
  for (const VoxelReport& v : step.occupancy.voxels) reported[v.index] = &v;
  Eigen::AlignedBox3f box;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f lo = grid.origin, hi = grid.maxCorner();
    box.extend(T_world_ego * Eigen::Vector3f((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                                             (i & 4) ? hi.z() : lo.z()));
  }
  octomap::OcTreeKey lo, hi;
  ASSERT_TRUE(keys.coordToKeyChecked(octomap::point3d(box.min().x(), box.min().y(), box.min().z()), lo));
  ASSERT_TRUE(keys.coordToKeyChecked(octomap::point3d(box.max().x(), box.max().y(), box.max().z()), hi));
  const Eigen::Isometry3f T_ego_world = T_world_ego.inverse();
  std::map<uint64_t, const VoxelReport*> expected;
  for (unsigned kx = lo[0]; kx <= hi[0]; ++kx)
    for (unsigned ky = lo[1]; ky <= hi[1]; ++ky)
      for (unsigned kz = lo[2]; kz <= hi[2]; ++kz) {
        const octomap::OcTreeKey k{uint16_t(kx), uint16_t(ky), uint16_t(kz)};
        const Eigen::Vector3i cell = frameCellOfMapCenter(T_ego_world, grid, keys.centerOf(k));
        if (!grid.containsCell(cell)) continue;
        auto it = reported.find(grid.linearIndex(cell));
        if (it != reported.end()) expected[mortonOf(k)] = it->second;
      }

  ASSERT_GT(expected.size(), 5u);  // the fine-into-coarse case has few map voxels; the rest hundreds
  ASSERT_EQ(got.size(), expected.size());
  auto e = expected.begin();
  for (size_t i = 0; i < got.size(); ++i, ++e) {
    ASSERT_EQ(got[i].morton, e->first) << "report " << i << " out of morton order or a different key";
    ASSERT_EQ(got[i].morton, mortonOf(got[i].key));
    EXPECT_EQ(got[i].cls, e->second->cls);
    EXPECT_EQ(got[i].probability, e->second->probability);
    EXPECT_EQ(got[i].logit_probability, logit(e->second->probability));
    EXPECT_LT((got[i].flow_world - T_world_ego.linear() * e->second->flow).norm(), 1e-6f);
  }

  // The frame-wide column table (built for frames of several steps) gives the same.
  const FrameResampler with_table(grid, T_world_ego, keys, {&step}, 2);
  std::vector<KeyedReport> tabled;
  with_table.resample(step, tabled);
  ASSERT_EQ(tabled.size(), got.size());
  for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(tabled[i].morton, got[i].morton);

  // Parts of a step (as fusion prepares them in parallel) have disjoint keys and together are the
  // whole step.
  const size_t n = step.occupancy.voxels.size();
  std::vector<KeyedReport> first, second;
  resampleStep(step, grid, T_world_ego, keys, first, 0, n / 3);
  resampleStep(step, grid, T_world_ego, keys, second, n / 3, n);
  std::vector<uint64_t> parts;
  for (const auto& r : first) parts.push_back(r.morton);
  for (const auto& r : second) parts.push_back(r.morton);
  std::sort(parts.begin(), parts.end());
  ASSERT_EQ(parts.size(), got.size());
  EXPECT_TRUE(std::adjacent_find(parts.begin(), parts.end()) == parts.end()) << "a key in both parts";
  for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(parts[i], got[i].morton);
}

INSTANTIATE_TEST_SUITE_P(
    PosesAndGrids, ResampleVsDefinition,
    ::testing::Values(ResampleCase{"same_size_aligned_at_origin", 0.2f, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0},
                      ResampleCase{"same_size_yawed_at_origin", 0.2f, 0.2, 0.03, -0.07, 0.0, 0.5, 0.0},
                      ResampleCase{"coarse_yawed_far", 0.512f, 0.2, 1234.5, -987.6, 3.1, -2.2, 0.0},
                      ResampleCase{"fine_into_coarse_yawed", 0.1f, 0.4, -0.3, 0.2, 0.0, 1.0, 0.0},
                      ResampleCase{"native_coarse_yawed_midpoint", 0.512f, 0.512, 0.1, 0.1, 0.0, 0.3, 0.0},
                      ResampleCase{"pitched_general_path", 0.4f, 0.2, 0.0, 0.0, 0.0, 0.4, 0.05},
                      ResampleCase{"pitched_far", 0.2f, 0.2, 409.6, 819.2, 0.0, -0.8, -0.1}),
    [](const auto& info) { return std::string(info.param.name); });

}  // namespace
