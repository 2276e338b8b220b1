#pragma once
// What the ROS 2 output makes of a layer besides its points, as plain functions (no DDS): the
// nav_msgs/OccupancyGrid projection, the optional downsampling of the PointCloud2, and the
// octomap_msgs/Octomap binary payload. Unit-tested in tests/ros2/test_ros2_layer_views.cpp.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"

namespace occ4d::ros2 {

/// A 2D grid in the published frame's x-y plane, axis-aligned: cell (i, j) covers
/// [origin_x + i·resolution, +resolution) x [origin_y + j·resolution, +resolution). Only voxels
/// whose centre z lies in [z_min, z_max] count.
struct GridGeometry {
  double origin_x = 0, origin_y = 0;
  double resolution = 0.2;
  uint32_t width = 0, height = 0;
  double z_min = -2, z_max = 3;
};

/// A square of side `size_m` (rounded up to whole cells) centred on (cx, cy).
GridGeometry gridAround(double cx, double cy, double size_m, double resolution, double z_min, double z_max);

inline constexpr int8_t kGridUnknown = -1;
inline constexpr int8_t kGridFree = 0;
inline constexpr int8_t kGridOccupied = 100;

/// OccupancyGrid `data` (row major from cell (0, 0), x fastest): a cell is occupied (100) if any
/// `occupied` voxel of its column lies in the height band, else free (0) if any `free` one does,
/// else unknown (-1). Voxels outside the grid are ignored.
std::vector<int8_t> projectGrid(const LayerCloud& occupied, const LayerCloud& free, const GridGeometry& g);

/// One point per block of stride x stride x stride voxels (blocks of edge stride·resolution,
/// aligned to the frame's origin): the block's most probable voxel, at its own centre, with its
/// own fields. stride 1 returns the cloud as it is.
LayerCloud downsample(const LayerCloud& cloud, int stride);

/// An OcTree of `resolution` holding every `free` point as a free leaf and every `occupied` one as
/// an occupied leaf (occupied wins where both fall into one voxel), pruned losslessly, serialized
/// with OcTree::writeBinaryData: the `data` of octomap_msgs/Octomap with binary = true and
/// id "OcTree" (what octomap_msgs' binaryMapToMsg writes and binaryMsgToMap reads).
struct BinaryOctomap {
  std::string data;
  size_t occupied_voxels = 0;  ///< distinct voxels written occupied
  size_t free_voxels = 0;      ///< distinct voxels written free
};
BinaryOctomap binaryOctomap(const LayerCloud& occupied, const LayerCloud& free, double resolution);

}  // namespace occ4d::ros2
