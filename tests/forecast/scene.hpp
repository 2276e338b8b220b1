#pragma once
// Test scenes: oriented boxes voxelised into observed frames, with backward centripetal flow to
// a known previous centre, seen from a known ego pose. Ground truth is exact by construction.

#include <Eigen/Geometry>
#include <cmath>
#include <optional>
#include <ostream>
#include <set>
#include <vector>

#include "occ4d/model/frame.hpp"

namespace occ4d {
// Readable parameter names in ctest ("fine"/"coarse" grids).
inline void PrintTo(const GridSpec& g, std::ostream* os) {
  *os << g.dims.x() << "x" << g.dims.y() << "x" << g.dims.z();
}
}  // namespace occ4d

namespace occ4d::test {

struct Box {
  int cls = 4;
  Eigen::Vector2d centre_world = Eigen::Vector2d::Zero();
  double yaw = 0.0;                     ///< world frame
  Eigen::Vector3d size{4.4, 1.8, 1.6};  ///< length, width, height
  double z_min = -1.5;                  ///< world z of the bottom (ground below)
  Eigen::Vector3d centre3() const { return {centre_world.x(), centre_world.y(), z_min + 0.5 * size.z()}; }
};

inline Eigen::Isometry3d planarPose(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

/// Ego-frame cell indices whose centres fall inside `b`.
inline std::vector<uint32_t> boxCells(const GridSpec& g, const Eigen::Isometry3d& T_world_ego, const Box& b) {
  std::vector<uint32_t> cells;
  const Eigen::Isometry3d T_ego_world = T_world_ego.inverse();
  const Eigen::Vector3d c_ego = T_ego_world * b.centre3();
  const double r = 0.5 * std::hypot(b.size.x(), b.size.y()) + 0.5;
  const Eigen::Vector3i lo = g.cellOf((c_ego - Eigen::Vector3d(r, r, 0.5 * b.size.z() + 0.5)).cast<float>());
  const Eigen::Vector3i hi = g.cellOf((c_ego + Eigen::Vector3d(r, r, 0.5 * b.size.z() + 0.5)).cast<float>());
  for (int ix = std::max(0, lo.x()); ix <= std::min(g.dims.x() - 1, hi.x()); ++ix)
    for (int iy = std::max(0, lo.y()); iy <= std::min(g.dims.y() - 1, hi.y()); ++iy)
      for (int iz = std::max(0, lo.z()); iz <= std::min(g.dims.z() - 1, hi.z()); ++iz) {
        const Eigen::Vector3i c(ix, iy, iz);
        const Eigen::Vector3d p_world = T_world_ego * g.centerOfCell(c).cast<double>();
        const Eigen::Vector2d d = Eigen::Rotation2Dd(-b.yaw) * (p_world.head<2>() - b.centre_world);
        if (std::abs(d.x()) <= 0.5 * b.size.x() && std::abs(d.y()) <= 0.5 * b.size.y() &&
            p_world.z() >= b.z_min && p_world.z() <= b.z_min + b.size.z())
          cells.push_back(g.linearIndex(c));
      }
  return cells;
}

/// Adds `b` to `f`, each voxel's flow pointing at `prev_centre_world` (its own centre if none).
inline void addBox(ObservedFrame& f, const Box& b,
                   std::optional<Eigen::Vector3d> prev_centre_world = std::nullopt, bool with_flow = true) {
  const Eigen::Vector3d target_ego = f.T_world_ego.inverse() * prev_centre_world.value_or(b.centre3());
  for (uint32_t idx : boxCells(f.grid, f.T_world_ego, b)) {
    VoxelReport v;
    v.index = idx;
    v.cls = uint8_t(b.cls);
    v.probability = 1.0f;
    if (with_flow) v.flow = (target_ego - f.grid.centerOfIndex(idx).cast<double>()).cast<float>();
    f.occupancy.voxels.push_back(v);
  }
}

/// A flat world-frame ground patch (class 11) and a pole (class 15) as static structure.
inline void addStatic(ObservedFrame& f, const Eigen::Vector2d& pole_world) {
  const GridSpec& g = f.grid;
  std::set<uint32_t> seen;
  for (const auto& v : f.occupancy.voxels) seen.insert(v.index);
  Box ground;
  ground.cls = 11;
  ground.size = {30.0, 30.0, 0.4};
  ground.z_min = -2.0;
  ground.centre_world = (f.T_world_ego * Eigen::Vector3d::Zero()).head<2>();
  Box pole;
  pole.cls = 15;
  pole.centre_world = pole_world;
  pole.size = {0.8, 0.8, 4.0};
  pole.z_min = -1.8;
  for (const Box* b : {&ground, &pole})
    for (uint32_t idx : boxCells(g, f.T_world_ego, *b)) {
      if (!seen.insert(idx).second) continue;
      VoxelReport v;
      v.index = idx;
      v.cls = uint8_t(b->cls);
      f.occupancy.voxels.push_back(v);
    }
}

/// Mean position (ego frame of `grid`) of listed voxels that pass `keep`.
template <class Pred>
inline std::optional<Eigen::Vector3d> meanOf(const std::vector<VoxelReport>& voxels, const GridSpec& grid,
                                             Pred keep) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& v : voxels)
    if (keep(v)) s += grid.centerOfIndex(v.index).cast<double>(), ++n;
  if (n == 0) return std::nullopt;
  return s / n;
}

}  // namespace occ4d::test

#include <functional>

namespace occ4d::test {

/// An object whose box at time t is known; hidden in the listed history frames (occlusion).
struct Actor {
  std::function<Box(double t)> at;
  std::set<int> hidden_in_frames;
  bool with_flow = true;
};

/// History of `n` frames at times (k - n + 1) * dt (the present is t = 0), the ego at
/// ego_at(t); each actor's flow points at its centre one frame earlier. Static ground and a pole.
inline std::vector<ObservedFrame> makeHistory(
    const GridSpec& g, int n, double dt, const std::function<Eigen::Isometry3d(double)>& ego_at,
    const std::vector<Actor>& actors,
    std::optional<Eigen::Vector2d> pole_world = Eigen::Vector2d(12.0, -8.0)) {
  std::vector<ObservedFrame> h;
  for (int k = 0; k < n; ++k) {
    ObservedFrame f;
    f.grid = g;
    f.stamp = 100.0 + (k - n + 1) * dt;
    const double t = (k - n + 1) * dt;
    f.T_world_ego = ego_at(t);
    for (const Actor& a : actors) {
      if (a.hidden_in_frames.count(k)) continue;
      addBox(f, a.at(t), a.at(t - dt).centre3(), a.with_flow);
    }
    if (pole_world) addStatic(f, *pole_world);
    h.push_back(std::move(f));
  }
  return h;
}

/// Intersection over union of two index sets.
inline double iou(const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) {
  std::set<uint32_t> sa(a.begin(), a.end()), sb(b.begin(), b.end());
  size_t inter = 0;
  for (uint32_t x : sa) inter += sb.count(x);
  const size_t uni = sa.size() + sb.size() - inter;
  return uni ? double(inter) / double(uni) : 1.0;
}

}  // namespace occ4d::test
