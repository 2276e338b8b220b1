#include "occ4d/server/naive_fusion.hpp"

namespace occ4d::server {

size_t NaiveLayeredMap::fuse(const ForecastFrame& frame) {
  const Eigen::Isometry3f T_world_ego = frame.T_world_ego.cast<float>();
  const Eigen::Isometry3f T_ego_world = T_world_ego.inverse();
  const Eigen::Matrix3f R_world_ego = T_world_ego.linear();
  Eigen::AlignedBox3f box;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f lo = frame.grid.origin, hi = frame.grid.maxCorner();
    box.extend(T_world_ego * Eigen::Vector3f((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                                             (i & 4) ? hi.z() : lo.z()));
  }
  size_t updates = 0;
  std::vector<int32_t> report_of_cell(size_t(frame.grid.numVoxels()), -1);
  for (const ForecastStep& step : frame.steps) {
    const int64_t layer_key = layerKey(frame.stamp + double(step.j) * frame.dt, params_.layer_dt);
    auto& tree = layers_[layer_key];
    if (!tree) {
      tree = std::make_unique<LayerTree>(params_.resolution);
      tree->setClampingThresMin(1e-6);  // the fusion rule clamps; OctoMap must not clamp again
      tree->setClampingThresMax(1.0 - 1e-6);
    }
    const float w = float(params_.fusion.weight(step.j));
    octomap::OcTreeKey lo{0, 0, 0}, hi{0, 0, 0};
    if (!tree->coordToKeyChecked(octomap::point3d(box.min().x(), box.min().y(), box.min().z()), lo) ||
        !tree->coordToKeyChecked(octomap::point3d(box.max().x(), box.max().y(), box.max().z()), hi))
      continue;  // a grid reaching past the octree's addressable range: the reference does not cover it
    for (size_t i = 0; i < step.occupancy.voxels.size(); ++i)
      report_of_cell[step.occupancy.voxels[i].index] = int32_t(i);
    for (unsigned kx = lo[0]; kx <= hi[0]; ++kx)
      for (unsigned ky = lo[1]; ky <= hi[1]; ++ky)
        for (unsigned kz = lo[2]; kz <= hi[2]; ++kz) {
          const octomap::OcTreeKey key{uint16_t(kx), uint16_t(ky), uint16_t(kz)};
          const Eigen::Vector3f center = tree->centerOf(key);
          const Eigen::Vector3i cell = frameCellOfMapCenter(T_ego_world, frame.grid, center);
          if (!frame.grid.containsCell(cell)) continue;
          const LayerNode* existing = tree->search(key);
          VoxelBelief b = existing ? existing->belief() : VoxelBelief{};
          const uint32_t index = frame.grid.linearIndex(cell);
          const int32_t r = report_of_cell[index];
          if (r >= 0) {
            const VoxelReport& v = step.occupancy.voxels[size_t(r)];
            fuseReport(b, v.cls, v.probability, R_world_ego * v.flow, w, params_.fusion);
          } else if (step.occupancy.observed(index)) {
            fuseFree(b, step.occupancy.free_probability, w, params_.fusion);
          } else {
            continue;  // unobserved and not reported: this step says nothing about the voxel
          }
          LayerNode* n = tree->setNodeValue(key, b.log_odds, /*lazy_eval=*/true);
          n->setBelief(b);
          ++updates;
        }
    for (const VoxelReport& v : step.occupancy.voxels) report_of_cell[v.index] = -1;
  }
  return updates;
}

std::optional<VoxelBelief> NaiveLayeredMap::belief(int64_t layer_key, const octomap::OcTreeKey& key) const {
  const LayerTree* t = tree(layer_key);
  if (!t) return std::nullopt;
  const LayerNode* n = t->search(key);
  if (!n) return std::nullopt;
  return n->belief();
}

const LayerTree* NaiveLayeredMap::tree(int64_t layer_key) const {
  auto it = layers_.find(layer_key);
  return it == layers_.end() ? nullptr : it->second.get();
}

}  // namespace occ4d::server
