#include "occ4d/forecast/ego_windows.hpp"

#include <cmath>

#include "dense_index.hpp"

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
  const GridSpec& src = f.grid;
  // Forward mapping with sub-samples: a rotated source lattice sampled at half a voxel (or finer
  // when the target grid is finer) puts a sample into every target cell it covers, so rotated
  // windows have no holes; cells hit by several source voxels keep the most probable one.
  const float yaw = std::atan2(T_egoj_ego0.linear()(1, 0), T_egoj_ego0.linear()(0, 0));
  detail::CellMapper mapper(grid);
  const Eigen::Vector3i sub = mapper.subdivisions(src.voxel_size, std::abs(yaw) > 1e-6f);
  detail::DenseIndex& map = detail::DenseIndex::forThread(0, grid.numVoxels());
  detail::ClearOnExit clear{map};
  std::vector<VoxelReport>& out = w.occupancy.voxels;
  out.reserve(f.steps[j].occupancy.voxels.size() * 11 / 10);
  const Eigen::Matrix3f R = T_egoj_ego0.linear();
  for (const VoxelReport& v : f.steps[j].occupancy.voxels) {
    const Eigen::Vector3f c = src.centerOfIndex(v.index);
    const Eigen::Vector3f flow = R * v.flow;
    for (int a = 0; a < sub.x(); ++a)
      for (int b = 0; b < sub.y(); ++b)
        for (int e = 0; e < sub.z(); ++e) {
          const Eigen::Vector3f off((a + 0.5f) / sub.x() - 0.5f, (b + 0.5f) / sub.y() - 0.5f,
                                    (e + 0.5f) / sub.z() - 0.5f);
          uint32_t cell;
          if (!mapper.cellOf(T_egoj_ego0 * (c + off.cwiseProduct(src.voxel_size)), cell)) continue;
          const uint32_t s = map.get(cell);
          if (s == 0) {
            VoxelReport r = v;
            r.index = cell;
            r.flow = flow;
            out.push_back(r);
            map.set(cell, uint32_t(out.size()));
          } else if (v.probability > out[s - 1].probability) {
            out[s - 1] = v;
            out[s - 1].index = cell;
            out[s - 1].flow = flow;
          }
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
