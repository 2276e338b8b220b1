#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/planner/bev.hpp"
#include "occ4d/planner/synthetic.hpp"

namespace occ4d::planner {
namespace {

TEST(Rasterize, MaxPerColumnPerGroup) {
  const BevGrid g;  // 200 x 200 at 0.5 m from -50
  // Two car voxels in one column, a road voxel below, a barrier next to it.
  std::vector<BevVoxel> v = {{{10.25f, 3.25f, -0.5f}, 4, 0.4f},
                             {{10.25f, 3.25f, 0.0f}, 4, 0.7f},
                             {{10.25f, 3.25f, -1.5f}, 11, 0.9f},
                             {{11.25f, 3.25f, 0.0f}, 1, 0.6f}};
  const BevLayer l = rasterizeVoxels(g, 0.5, v, 0.5f);
  const Eigen::Vector2i c = g.cellOf({10.25, 3.25});
  const Eigen::Vector2i b = g.cellOf({11.25, 3.25});
  EXPECT_EQ(l.t, 0.5);
  EXPECT_FLOAT_EQ(l.movable_prob(c.x(), c.y()), 0.7f);
  EXPECT_FLOAT_EQ(l.driveable_prob(c.x(), c.y()), 0.9f);
  EXPECT_FLOAT_EQ(l.occupied_prob(c.x(), c.y()), 0.7f);  // the road is ground, not volume
  EXPECT_FLOAT_EQ(l.movable_prob(b.x(), b.y()), 0.0f);   // barrier is static
  EXPECT_FLOAT_EQ(l.occupied_prob(b.x(), b.y()), 0.6f);
  EXPECT_FLOAT_EQ(l.movable_prob.sum(), 0.7f);
}

TEST(Rasterize, GroundIsKnownWhereAStaticVoxelSaysWhatItIs) {
  const BevGrid g;
  // Sidewalk and a wall say what the ground is; a car alone hides it; an empty column is unknown.
  std::vector<BevVoxel> v = {{{5.25f, 5.25f, -1.75f}, 13, 0.9f},
                             {{6.25f, 5.25f, 0.25f}, 15, 0.8f},
                             {{7.25f, 5.25f, 0.25f}, 4, 1.0f}};
  const BevLayer l = rasterizeVoxels(g, 0.5, v, 0.5f);
  ASSERT_EQ(l.known_prob.rows(), g.dims.x());
  auto known = [&](double x, double y) {
    const Eigen::Vector2i c = g.cellOf({x, y});
    return l.known_prob(c.x(), c.y());
  };
  EXPECT_FLOAT_EQ(known(5.25, 5.25), 0.9f);
  EXPECT_FLOAT_EQ(known(6.25, 5.25), 0.8f);
  EXPECT_FLOAT_EQ(known(7.25, 5.25), 0.0f);
  EXPECT_FLOAT_EQ(known(20.25, -3.25), 0.0f);
  // A hand-made layer knows every cell (known_prob empty), as before the tri-state.
  EXPECT_EQ(BevLayer::empty(g, 0.5).known_prob.size(), 0);
}

TEST(Rasterize, HeightBandDropsOverhangs) {
  const BevGrid g;
  RasterParams rp;
  rp.z_max = 2.0f;
  const BevLayer l = rasterizeVoxels(g, 1.0, {{{5.25f, 0.25f, 2.5f}, 16, 1.0f}}, 0.5f, rp);
  EXPECT_EQ(l.occupied_prob.sum(), 0.0f);
}

TEST(Rasterize, TheEgoDrivesUnderATreeCrown) {
  // Default band: a crown 2.6 m above the road (ego z 0.75) over a road the LiDAR did not see is
  // neither volume nor known ground; a truck's voxel 2.1 m up (ego z 0.25) and a car's roof are.
  const BevGrid g;
  const BevLayer l = rasterizeVoxels(g, 1.0,
                                     {{{5.25f, 0.25f, 0.75f}, 16, 1.0f},
                                      {{5.25f, 3.25f, 0.25f}, 5, 1.0f},
                                      {{5.25f, -3.25f, -0.35f}, 15, 1.0f}},
                                     0.5f);
  const auto at = [&](const BevArray& a, double x, double y) {
    const Eigen::Vector2i c = g.cellOf({x, y});
    return a(c.x(), c.y());
  };
  EXPECT_EQ(at(l.occupied_prob, 5.25, 0.25), 0.0f);
  EXPECT_EQ(at(l.known_prob, 5.25, 0.25), 0.0f);
  EXPECT_EQ(at(l.occupied_prob, 5.25, 3.25), 1.0f);
  EXPECT_EQ(at(l.movable_prob, 5.25, 3.25), 1.0f);
  EXPECT_EQ(at(l.occupied_prob, 5.25, -3.25), 1.0f);
  EXPECT_EQ(at(l.known_prob, 5.25, -3.25), 1.0f);
}

TEST(Rasterize, CoarseGridLeavesNoHoles) {
  // A full slab of 0.512 m voxels (the world model's 200 x 200 grid) must cover every BEV cell.
  const BevGrid g;
  const GridSpec spec = GridSpec::coarse();
  OccupancyGrid occ;
  for (int ix = 0; ix < spec.dims.x(); ++ix)
    for (int iy = 0; iy < spec.dims.y(); ++iy) {
      VoxelReport r;
      r.index = spec.linearIndex({ix, iy, 4});
      r.cls = 11;
      occ.voxels.push_back(r);
    }
  const BevLayer l = rasterizeOccupancy(g, 0.5, spec, occ);
  EXPECT_EQ((l.driveable_prob == 1.0f).count(), g.dims.x() * g.dims.y());
}

TEST(Rasterize, FineVoxelCoversOnlyItsCells) {
  const BevGrid g;
  // A 0.2 m voxel well inside one 0.5 m cell touches only that cell.
  const BevLayer l = rasterizeVoxels(g, 0.5, {{{0.25f, 0.25f, 0.0f}, 7, 1.0f}}, 0.2f);
  EXPECT_EQ((l.movable_prob > 0.0f).count(), 1);
  // Straddling the edge x = 0 it touches both neighbours.
  const BevLayer l2 = rasterizeVoxels(g, 0.5, {{{0.0f, 0.25f, 0.0f}, 7, 1.0f}}, 0.2f);
  EXPECT_EQ((l2.movable_prob > 0.0f).count(), 2);
}

TEST(Scene, ValidationNamesTheProblem) {
  PlanningScene s;
  std::string why;
  why = s.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("no future layers"), std::string::npos);
  s.layers.push_back(BevLayer::empty(s.grid, 0.5));
  why = s.isValid().message;
  EXPECT_TRUE(why.empty()) << why;
  s.layers.push_back(BevLayer::empty(s.grid, 0.5));
  why = s.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("after the previous layer"), std::string::npos);
  s.layers[1].t = 1.0;
  s.layers[1].movable_prob(3, 4) = NAN;
  why = s.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("layer 1 movable_prob"), std::string::npos) << why;
  s.layers[1].movable_prob(3, 4) = 0.0f;
  s.layers[1].driveable_prob = BevArray::Zero(10, 10);
  why = s.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("driveable_prob is 10x10"), std::string::npos) << why;
}

TEST(Synthetic, SceneIsValidAndCarsMove) {
  SyntheticSceneSpec spec;
  const SyntheticScene s = makeSyntheticScene(spec);
  std::string why;
  why = s.scene.isValid().message;
  ASSERT_TRUE(why.empty()) << why;
  ASSERT_EQ(s.scene.layers.size(), 6u);
  EXPECT_GT(s.scene.layers[0].movable_prob.sum(), 100.0f);
  EXPECT_GT((s.scene.layers[0].movable_prob != s.scene.layers[5].movable_prob).count(), 100);
}

}  // namespace
}  // namespace occ4d::planner
