#include <cmath>

#include "dense_index.hpp"
#include "occ4d/forecast/kinematic.hpp"

namespace occ4d::forecast {

Status StaticForecaster::forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                                  const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const {
  if (Status st = checkRequest(history, action, horizon, grid); !st.ok()) return st;
  const ObservedFrame& present = history.back();
  detail::prepareResult(out, horizon.steps);
  out.frame.source_id = std::string(name());
  out.frame.stamp = present.stamp;
  out.frame.dt = horizon.dt;
  out.frame.T_world_ego = present.T_world_ego;
  out.frame.grid = grid;
  out.T_world_ego_future = egoFuturePoses(history, action, horizon, ego_);

  // The present on the output grid; resampled (highest probability per cell) when grids differ.
  std::vector<VoxelReport> voxels;
  if (present.grid != grid) {
    detail::DenseIndex& map = detail::DenseIndex::forThread(0, grid.numVoxels());
    detail::ClearOnExit clear{map};
    detail::CellMapper mapper(grid);
    const Eigen::Vector3i sub = mapper.subdivisions(present.grid.voxel_size, false);
    for (const VoxelReport& v : present.occupancy.voxels) {
      const Eigen::Vector3f c = present.grid.centerOfIndex(v.index);
      for (int a = 0; a < sub.x(); ++a)
        for (int b = 0; b < sub.y(); ++b)
          for (int e = 0; e < sub.z(); ++e) {
            const Eigen::Vector3f off((a + 0.5f) / sub.x() - 0.5f, (b + 0.5f) / sub.y() - 0.5f,
                                      (e + 0.5f) / sub.z() - 0.5f);
            uint32_t cell;
            if (!mapper.cellOf(c + off.cwiseProduct(present.grid.voxel_size), cell)) continue;
            const uint32_t s = map.get(cell);
            if (s == 0) {
              VoxelReport r = v;
              r.index = cell;
              voxels.push_back(r);
              map.set(cell, uint32_t(voxels.size()));
            } else if (v.probability > voxels[s - 1].probability) {
              const uint32_t keep = voxels[s - 1].index;
              voxels[s - 1] = v;
              voxels[s - 1].index = keep;
            }
          }
    }
  }
  const std::vector<VoxelReport>& src = present.grid == grid ? present.occupancy.voxels : voxels;
  for (uint32_t j = 0; j <= horizon.steps; ++j) {
    out.frame.steps[j].occupancy.free_probability = present.occupancy.free_probability;
    out.frame.steps[j].occupancy.voxels.assign(src.begin(), src.end());
  }
  return {};
}

}  // namespace occ4d::forecast
