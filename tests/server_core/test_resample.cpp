// resampleStep against its definition: every map key whose centre's frame cell (as
// frameCellOfMapCenter names it) is a reported cell, found by testing every key in the frame's
// bounding box; sorted by morton code (and FrameResampler's parts and order, which fusion uses). Poses cover
// the separable (yaw-only) path and the general one, and positions that straddle the key-space midpoint
// (where all 16 key bits flip).

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <tuple>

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

  // The frame's resampler (as fusion runs it: on two threads, the step in parts) gives the same
  // reports, in its own order: the parts have disjoint keys and together are the whole step.
  const FrameResampler resampler(grid, T_world_ego, keys, {&step}, 2);
  EXPECT_EQ(resampler.separable(), c.pitch == 0.0);
  std::vector<KeyedReport> whole, all_parts;
  resampler.resample(0, whole);
  constexpr size_t kParts = 3;
  std::vector<std::vector<KeyedReport>> parts(kParts);
  for (size_t part = 0; part < kParts; ++part) {
    resampler.resample(0, parts[part], part, kParts);
    all_parts.insert(all_parts.end(), parts[part].begin(), parts[part].end());
  }
  // Each of them in order. Separable path: blocks of map columns in morton order, a block's
  // reports by kz, then by column in morton order; general path: morton order.
  auto separable_order = [](const KeyedReport& r) {
    constexpr unsigned b = FrameResampler::kBlockBits;
    const uint64_t block = mortonOf(octomap::OcTreeKey(uint16_t(r.key[0] >> b), uint16_t(r.key[1] >> b), 0));
    return std::make_tuple(block, r.key[2], mortonOf(octomap::OcTreeKey(r.key[0], r.key[1], 0)));
  };
  parts.push_back(whole);
  for (const std::vector<KeyedReport>& v : parts)
    for (size_t i = 1; i < v.size(); ++i) {
      if (resampler.separable())
        ASSERT_LT(separable_order(v[i - 1]), separable_order(v[i]))
            << "report " << i << " out of block order";
      else
        ASSERT_LT(v[i - 1].morton, v[i].morton) << "report " << i << " out of morton order";
    }
  for (std::vector<KeyedReport>* v : {&whole, &all_parts}) {
    std::sort(v->begin(), v->end(),
              [](const KeyedReport& a, const KeyedReport& b) { return a.morton < b.morton; });
    ASSERT_EQ(v->size(), got.size());
    for (size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ((*v)[i].morton, got[i].morton) << "a key missing, repeated or in two parts";
      ASSERT_EQ((*v)[i].morton, mortonOf((*v)[i].key));
      EXPECT_EQ((*v)[i].cls, got[i].cls);
      EXPECT_EQ((*v)[i].probability, got[i].probability);
      EXPECT_EQ((*v)[i].logit_probability, got[i].logit_probability);
      EXPECT_EQ((*v)[i].flow_world, got[i].flow_world);
    }
  }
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
