// OccupancyGrid projection, downsampling and the binary Octomap payload (layer_views.hpp).

#include "occ4d/ros2/layer_views.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <tuple>

namespace occ4d::ros2 {

GridGeometry gridAround(double cx, double cy, double size_m, double resolution, double z_min, double z_max) {
  GridGeometry g;
  g.resolution = resolution;
  g.width = g.height = uint32_t(std::max(1.0, std::ceil(size_m / resolution - 1e-9)));
  g.origin_x = cx - 0.5 * g.width * resolution;
  g.origin_y = cy - 0.5 * g.height * resolution;
  g.z_min = z_min;
  g.z_max = z_max;
  return g;
}

namespace {

/// The cell index of a point, or -1 outside the grid or the height band.
int64_t cellIndex(const LayerPoint& p, const GridGeometry& g) {
  if (p.z < g.z_min || p.z > g.z_max) return -1;
  const double fx = std::floor((double(p.x) - g.origin_x) / g.resolution);
  const double fy = std::floor((double(p.y) - g.origin_y) / g.resolution);
  if (fx < 0 || fy < 0 || fx >= g.width || fy >= g.height) return -1;
  return int64_t(fy) * g.width + int64_t(fx);
}

}  // namespace

std::vector<int8_t> projectGrid(const LayerCloud& occupied, const LayerCloud& free, const GridGeometry& g) {
  std::vector<int8_t> data(size_t(g.width) * g.height, kGridUnknown);
  for (const LayerPoint& p : free.points)
    if (const int64_t i = cellIndex(p, g); i >= 0 && data[size_t(i)] == kGridUnknown)
      data[size_t(i)] = kGridFree;
  for (const LayerPoint& p : occupied.points)
    if (const int64_t i = cellIndex(p, g); i >= 0) data[size_t(i)] = kGridOccupied;
  return data;
}

LayerCloud downsample(const LayerCloud& cloud, int stride) {
  if (stride <= 1) return cloud;
  const double block = cloud.resolution * stride;
  std::map<std::tuple<int64_t, int64_t, int64_t>, size_t> best;  // block -> index of its point
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const LayerPoint& p = cloud.points[i];
    const auto b = std::make_tuple(int64_t(std::floor(p.x / block)), int64_t(std::floor(p.y / block)),
                                   int64_t(std::floor(p.z / block)));
    const auto [it, inserted] = best.emplace(b, i);
    if (!inserted && p.probability > cloud.points[it->second].probability) it->second = i;
  }
  LayerCloud out;
  out.resolution = cloud.resolution;
  out.frame = cloud.frame;
  std::vector<size_t> keep;
  keep.reserve(best.size());
  for (const auto& [b, i] : best) keep.push_back(i);
  std::sort(keep.begin(), keep.end());  // the cloud's own order
  for (const size_t i : keep) out.points.push_back(cloud.points[i]);
  return out;
}

BinaryOctomap binaryOctomap(const LayerCloud& occupied, const LayerCloud& free, double resolution) {
  octomap::OcTree tree(resolution);
  // One value per state, so that eight equal siblings prune into one leaf (binary trees keep
  // only the state: readBinaryData sets the clamping thresholds).
  const float occupied_L = tree.getClampingThresMaxLog();
  const float free_L = tree.getClampingThresMinLog();
  octomap::KeySet occ_keys, free_keys;
  BinaryOctomap out;
  for (const LayerPoint& p : occupied.points) {
    octomap::OcTreeKey k;
    if (!tree.coordToKeyChecked(p.x, p.y, p.z, k)) continue;
    if (occ_keys.insert(k).second) tree.setNodeValue(k, occupied_L, true);
  }
  for (const LayerPoint& p : free.points) {
    octomap::OcTreeKey k;
    if (!tree.coordToKeyChecked(p.x, p.y, p.z, k)) continue;
    if (occ_keys.count(k) || !free_keys.insert(k).second) continue;
    tree.setNodeValue(k, free_L, true);
  }
  out.occupied_voxels = occ_keys.size();
  out.free_voxels = free_keys.size();
  if (tree.size() == 0) return out;
  tree.updateInnerOccupancy();
  tree.prune();
  std::ostringstream s;
  tree.writeBinaryData(s);
  out.data = s.str();
  return out;
}

}  // namespace occ4d::ros2
