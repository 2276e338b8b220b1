#include "occ4d/scene/box_scene.hpp"

#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::scene {

BoxScene BoxScene::demo() {
  BoxScene s;
  s.ego_speed = 5.0;
  s.boxes.push_back({"lead_car", 4, {20.0, 0.0}, {8.0, 0.0}, {4.4, 1.9, 1.6}, -1.9});
  s.boxes.push_back({"oncoming_car", 4, {45.0, 3.5}, {-10.0, 0.0}, {4.6, 1.9, 1.5}, -1.9});
  s.boxes.push_back({"pedestrian", 7, {30.0, -6.0}, {0.0, 1.4}, {0.6, 0.6, 1.8}, -1.9});
  s.boxes.push_back({"parked_truck", 10, {-15.0, -5.0}, {0.0, 0.0}, {8.0, 2.5, 3.2}, -1.9});
  return s;
}

Eigen::Isometry3d BoxScene::egoPoseAt(double t) const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(ego_speed * t, 0.0, 0.0);
  return T;
}

OccupancyGrid BoxScene::occupancyAt(double t, double dt, const Eigen::Isometry3d& T_world_ego,
                                    const GridSpec& grid) const {
  OccupancyGrid occ;
  occ.free_probability = 0.05f;
  const Eigen::Isometry3d T_ego_world = T_world_ego.inverse();
  std::vector<int32_t> owner(size_t(grid.numVoxels()), -1);
  auto fill_box = [&](const Eigen::Vector3d& lo_w, const Eigen::Vector3d& hi_w, uint8_t cls,
                      const Eigen::Vector3d& center_prev_w, int32_t id) {
    // Box corners to ego cells, then test each cell centre (the box is axis-aligned in the world).
    Eigen::AlignedBox3f cells;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d c((i & 1) ? hi_w.x() : lo_w.x(), (i & 2) ? hi_w.y() : lo_w.y(),
                              (i & 4) ? hi_w.z() : lo_w.z());
      cells.extend(grid.cellOf((T_ego_world * c).cast<float>()).cast<float>());
    }
    const Eigen::Vector3i a = cells.min().cast<int>().cwiseMax(0);
    const Eigen::Vector3i b = cells.max().cast<int>().cwiseMin(grid.dims - Eigen::Vector3i::Ones());
    for (int x = a.x(); x <= b.x(); ++x)
      for (int y = a.y(); y <= b.y(); ++y)
        for (int z = a.z(); z <= b.z(); ++z) {
          const Eigen::Vector3i cell(x, y, z);
          const Eigen::Vector3d p_w = T_world_ego * grid.centerOfCell(cell).cast<double>();
          if ((p_w.array() < lo_w.array()).any() || (p_w.array() > hi_w.array()).any()) continue;
          const uint32_t idx = grid.linearIndex(cell);
          if (owner[idx] >= 0) continue;
          owner[idx] = id;
          // Backward centripetal flow: to the instance's centre one step earlier, in the ego frame.
          const Eigen::Vector3d flow_w = center_prev_w - p_w;
          const Eigen::Vector3f flow_e = (T_ego_world.linear() * flow_w).cast<float>();
          occ.voxels.push_back({idx, cls, isMovableClass(cls) ? 0.95f : 0.9f,
                                isMovableClass(cls) ? flow_e : Eigen::Vector3f::Zero()});
        }
  };
  for (size_t i = 0; i < boxes.size(); ++i) {
    const MovingBox& b = boxes[i];
    const Eigen::Vector2d c = b.centerAt(t), c_prev = b.centerAt(t - dt);
    const Eigen::Vector3d half(0.5 * b.size.x(), 0.5 * b.size.y(), 0.5 * b.size.z());
    // Axis-aligned with the world; boxes moving along y are rotated by swapping length and width.
    const bool along_y = std::abs(b.velocity_world.y()) > std::abs(b.velocity_world.x());
    const Eigen::Vector3d h = along_y ? Eigen::Vector3d(half.y(), half.x(), half.z()) : half;
    const Eigen::Vector3d center(c.x(), c.y(), b.z_bottom + half.z());
    const Eigen::Vector3d center_prev(c_prev.x(), c_prev.y(), b.z_bottom + half.z());
    fill_box(center - h, center + h, b.cls, center_prev, int32_t(i));
  }
  if (ground) {
    // Road surface: one voxel layer at z = -2 m, |y| < 7 m, the whole grid length.
    const Eigen::Vector3d lo_w(-1e6, -7.0, -2.0), hi_w(1e6, 7.0, -2.0 + 0.99 * grid.voxel_size.z());
    const Eigen::Vector3d ego_w = T_world_ego.translation();
    const double reach = 0.5 * grid.voxel_size.x() * grid.dims.x() * 1.5;
    fill_box({ego_w.x() - reach, lo_w.y(), lo_w.z()}, {ego_w.x() + reach, hi_w.y(), hi_w.z()},
             uint8_t(SemanticClass::kDriveableSurface), Eigen::Vector3d::Zero(), int32_t(boxes.size()));
  }
  std::sort(occ.voxels.begin(), occ.voxels.end(),
            [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
  return occ;
}

ForecastFrame BoxScene::forecast(double t0, uint32_t f, double dt, const GridSpec& grid,
                                 const std::string& source_id, uint64_t seq) const {
  ForecastFrame frame;
  frame.source_id = source_id;
  frame.sequence = seq;
  frame.stamp = t0;
  frame.dt = dt;
  frame.grid = grid;
  frame.T_world_ego = egoPoseAt(t0);
  for (uint32_t j = 0; j <= f; ++j) {
    ForecastStep step;
    step.j = j;
    step.occupancy = occupancyAt(t0 + j * dt, dt, frame.T_world_ego, grid);
    frame.steps.push_back(std::move(step));
  }
  return frame;
}

ObservedFrame BoxScene::observe(double t, const GridSpec& grid) const {
  ObservedFrame obs;
  obs.stamp = t;
  obs.T_world_ego = egoPoseAt(t);
  obs.grid = grid;
  obs.occupancy = occupancyAt(t, 0.5, obs.T_world_ego, grid);
  return obs;
}

}  // namespace occ4d::scene
