#pragma once
// Geometry the real-data import tests (test_real.cpp: nuScenes, test_pandaset.cpp: PandaSet)
// check imported sets with: box membership, class cells, IoU across two grid frames, and the
// length of a ray inside a cell.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_set>
#include <vector>

#include "occ4d/import/input.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/model/grid.hpp"

namespace occ4d::import_checks {

inline bool inBox(const import::InputBox& b, const Eigen::Vector3d& local, double margin) {
  return std::abs(local.x()) <= 0.5 * b.w + margin && std::abs(local.y()) <= 0.5 * b.l + margin &&
         local.z() >= -margin && local.z() <= b.h + margin;
}

/// Cells of the given classes.
template <typename V, typename F>
inline std::unordered_set<uint32_t> cellsOf(const std::vector<V>& v, F&& label_of, int only_class) {
  std::unordered_set<uint32_t> s;
  for (const auto& x : v) {
    const int c = label_of(x);
    if (only_class >= 0 ? c == only_class : isStaticClass(c)) s.insert(x.index);
  }
  return s;
}

/// IoU of two cell sets of grid g given in frames A and B, where both grids overlap: A's cell
/// centres are re-voxelised in B.
inline double worldIoU(const GridSpec& g, const std::unordered_set<uint32_t>& a,
                       const Eigen::Isometry3d& T_world_a, const std::unordered_set<uint32_t>& b,
                       const Eigen::Isometry3d& T_world_b) {
  const Eigen::Isometry3d T_ba = T_world_b.inverse() * T_world_a;
  std::unordered_set<uint32_t> a_in_b;
  for (uint32_t i : a)
    if (auto j = g.indexOf((T_ba * g.centerOfIndex(i).cast<double>()).cast<float>())) a_in_b.insert(*j);
  const Eigen::Isometry3d T_ab = T_ba.inverse();
  size_t inter = 0, uni = 0;
  for (uint32_t j : a_in_b) {
    ++uni;
    if (b.count(j)) ++inter;
  }
  for (uint32_t j : b)
    if (!a_in_b.count(j) && g.contains((T_ab * g.centerOfIndex(j).cast<double>()).cast<float>())) ++uni;
  return uni ? double(inter) / double(uni) : 0.0;
}

inline  /// Length of the part of segment [p, q] inside the axis-aligned box [lo, hi] (slabs).
    double
    segmentInBox(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& lo,
                 const Eigen::Vector3d& hi) {
  const Eigen::Vector3d d = q - p;
  double s0 = 0, s1 = 1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (p[k] < lo[k] || p[k] > hi[k]) return 0.0;
      continue;
    }
    double e0 = (lo[k] - p[k]) / d[k], e1 = (hi[k] - p[k]) / d[k];
    if (e0 > e1) std::swap(e0, e1);
    s0 = std::max(s0, e0);
    s1 = std::min(s1, e1);
    if (s0 >= s1) return 0.0;
  }
  return (s1 - s0) * d.norm();
}

}  // namespace occ4d::import_checks
