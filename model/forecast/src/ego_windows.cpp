#include "occ4d/forecast/ego_windows.hpp"

#include <cmath>

namespace occ4d::forecast {

ObservedFrame egoWindow(const ForecastResult& result, uint32_t j, const GridSpec& grid) {
  const ForecastFrame& f = result.frame;
  ObservedFrame w;
  w.grid = grid;
  if (j >= f.steps.size()) return w;
  const Eigen::Isometry3d T_world_egoj =
      j < result.T_world_ego_future.size() ? result.T_world_ego_future[j] : f.T_world_ego;
  w.stamp = f.stamp + j * f.dt;
  w.T_world_ego = T_world_egoj;
  w.occupancy.free_probability = f.steps[j].occupancy.free_probability;
  const Eigen::Isometry3f T_egoj_ego0 = (T_world_egoj.inverse() * f.T_world_ego).cast<float>();
  const Eigen::Isometry3f T_ego0_egoj = T_egoj_ego0.inverse();
  const GridSpec& src = f.grid;
  // Inverse mapping: a target cell takes the source voxel its centre falls into. Candidate target
  // cells are those around each source voxel's forward image, wide enough for the size ratio.
  Eigen::Vector3i r;
  for (int a = 0; a < 3; ++a) r[a] = 1 + int(std::ceil(src.voxel_size[a] / grid.voxel_size[a] - 1e-3f));
  for (const VoxelReport& v : f.steps[j].occupancy.voxels) {
    const Eigen::Vector3f p = T_egoj_ego0 * src.centerOfIndex(v.index);
    const Eigen::Vector3i t = grid.cellOf(p);
    for (int dx = -r.x(); dx <= r.x(); ++dx)
      for (int dy = -r.y(); dy <= r.y(); ++dy)
        for (int dz = -r.z(); dz <= r.z(); ++dz) {
          const Eigen::Vector3i c = t + Eigen::Vector3i(dx, dy, dz);
          if (!grid.containsCell(c)) continue;
          const Eigen::Vector3f back = T_ego0_egoj * grid.centerOfCell(c);
          const auto s = src.indexOf(back);
          if (!s || *s != v.index) continue;
          VoxelReport out = v;
          out.index = grid.linearIndex(c);
          out.flow = T_egoj_ego0.linear() * v.flow;
          w.occupancy.voxels.push_back(out);
        }
  }
  return w;
}

std::vector<ObservedFrame> egoWindows(const ForecastResult& result, const GridSpec& grid) {
  std::vector<ObservedFrame> windows;
  for (uint32_t j = 0; j < result.frame.steps.size(); ++j) windows.push_back(egoWindow(result, j, grid));
  return windows;
}

}  // namespace occ4d::forecast
