// The ROS 2 output's pure parts (server/ros2 layer_views.hpp): the OccupancyGrid projection, the
// PointCloud2 downsampling, and the binary Octomap payload read back by liboctomap's own
// OcTree::readBinaryData (what octomap_msgs' binaryMsgToMap calls).

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <sstream>

#include "occ4d/ros2/layer_views.hpp"

namespace occ4d {
namespace {

LayerPoint at(float x, float y, float z, float p = 0.9f) {
  LayerPoint q;
  q.x = x;
  q.y = y;
  q.z = z;
  q.probability = p;
  return q;
}

TEST(Ros2LayerViews, GridProjectsColumnsWithinTheHeightBand) {
  const ros2::GridGeometry g = ros2::gridAround(0.0, 0.0, 1.0, 0.5, -1.0, 1.0);  // 2 x 2 cells
  ASSERT_EQ(g.width, 2u);
  ASSERT_EQ(g.height, 2u);
  EXPECT_DOUBLE_EQ(g.origin_x, -0.5);
  LayerCloud occupied, free;
  occupied.points = {at(-0.25f, -0.25f, 0.5f),  // cell (0, 0)
                     at(0.25f, -0.25f, 2.0f),   // cell (1, 0) but above the band: ignored
                     at(5.0f, 5.0f, 0.0f)};     // outside the grid: ignored
  free.points = {at(-0.25f, -0.25f, 0.0f),      // cell (0, 0): occupied wins
                 at(0.25f, -0.25f, 0.0f),       // cell (1, 0): free
                 at(-0.25f, 0.25f, -3.0f)};     // cell (0, 1) below the band: stays unknown
  const std::vector<int8_t> data = ros2::projectGrid(occupied, free, g);
  ASSERT_EQ(data.size(), 4u);
  EXPECT_EQ(data[0], ros2::kGridOccupied);
  EXPECT_EQ(data[1], ros2::kGridFree);  // x fastest: index 1 is cell (1, 0)
  EXPECT_EQ(data[2], ros2::kGridUnknown);
  EXPECT_EQ(data[3], ros2::kGridUnknown);
}

TEST(Ros2LayerViews, DownsampleKeepsTheMostProbableVoxelPerBlock) {
  LayerCloud c;
  c.resolution = 0.2;
  // Eight voxels of one 0.4 m block, one voxel of the next block along x.
  for (int i = 0; i < 8; ++i)
    c.points.push_back(at(0.1f + 0.2f * (i & 1), 0.1f + 0.2f * ((i >> 1) & 1), 0.1f + 0.2f * ((i >> 2) & 1),
                          0.6f + 0.01f * i));
  c.points.push_back(at(0.5f, 0.1f, 0.1f, 0.7f));
  EXPECT_EQ(ros2::downsample(c, 1).points.size(), 9u);
  const LayerCloud d = ros2::downsample(c, 2);
  ASSERT_EQ(d.points.size(), 2u);
  EXPECT_FLOAT_EQ(d.points[0].probability, 0.67f);  // the block's most probable, at its own centre
  EXPECT_FLOAT_EQ(d.points[0].x, 0.3f);
  EXPECT_FLOAT_EQ(d.points[1].x, 0.5f);
  EXPECT_EQ(d.resolution, 0.2);
}

TEST(Ros2LayerViews, BinaryOctomapReadsBackWithFreeSpace) {
  // A 10 x 10 x 4 block of free voxels at 0.2 m with 6 occupied ones in it.
  LayerCloud occupied, free;
  occupied.resolution = free.resolution = 0.2;
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 4; ++z) {
        const LayerPoint p = at(0.1f + 0.2f * x, 0.1f + 0.2f * y, 0.1f + 0.2f * z);
        if (z == 1 && y == 3 && x < 6)
          occupied.points.push_back(p);
        else
          free.points.push_back(p);
      }
  const ros2::BinaryOctomap b = ros2::binaryOctomap(occupied, free, 0.2);
  EXPECT_EQ(b.occupied_voxels, 6u);
  EXPECT_EQ(b.free_voxels, 394u);
  ASSERT_FALSE(b.data.empty());

  octomap::OcTree tree(0.2);
  std::istringstream in(b.data);
  tree.readBinaryData(in);
  size_t occ = 0, fre = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const size_t n = size_t(std::lround(std::pow(it.getSize() / 0.2, 3)));  // pruned leaves: 8^k voxels
    (tree.isNodeOccupied(*it) ? occ : fre) += n;
  }
  EXPECT_EQ(occ, 6u);
  EXPECT_EQ(fre, 394u);
  EXPECT_LT(tree.getNumLeafNodes(), 400u) << "free space was not pruned";
  EXPECT_TRUE(tree.isNodeOccupied(tree.search(0.5, 0.7, 0.3)));
  EXPECT_FALSE(tree.isNodeOccupied(tree.search(0.5, 0.7, 0.5)));
  EXPECT_EQ(tree.search(3.0, 3.0, 3.0), nullptr);  // unknown stays unknown
}

}  // namespace
}  // namespace occ4d
