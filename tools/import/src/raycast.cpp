#include "occ4d/import/raycast.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ4d::import {

void castRay(const GridSpec& g, const Eigen::Vector3d& sensor, const Eigen::Vector3d& ret,
             std::vector<uint8_t>& seen) {
  // Work in cell units: u = (p - origin) / voxel, the grid is the box [0, dims).
  const Eigen::Vector3d org = g.origin.cast<double>(), vs = g.voxel_size.cast<double>();
  const Eigen::Vector3d a = (sensor - org).cwiseQuotient(vs), b = (ret - org).cwiseQuotient(vs);
  const Eigen::Vector3d d = b - a;
  const Eigen::Vector3d hi = g.dims.cast<double>();
  // Clip the segment a + s d, s in [0, 1], to the grid box (slabs).
  double s0 = 0.0, s1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (a[k] < 0.0 || a[k] >= hi[k]) return;
      continue;
    }
    double e0 = (0.0 - a[k]) / d[k], e1 = (hi[k] - a[k]) / d[k];
    if (e0 > e1) std::swap(e0, e1);
    s0 = std::max(s0, e0);
    s1 = std::min(s1, e1);
    if (s0 > s1) return;
  }
  const Eigen::Vector3d p0 = a + s0 * d, p1 = a + s1 * d;
  auto cellOf = [&](const Eigen::Vector3d& p) {
    Eigen::Vector3i c;
    for (int k = 0; k < 3; ++k) c[k] = std::clamp(int(std::floor(p[k])), 0, g.dims[k] - 1);
    return c;
  };
  Eigen::Vector3i c = cellOf(p0);
  const Eigen::Vector3i last = cellOf(p1);
  Eigen::Vector3i step;
  Eigen::Vector3d t_max, t_delta;  // in units of the parameter s of the unclipped segment
  for (int k = 0; k < 3; ++k) {
    if (d[k] > 0) {
      step[k] = 1;
      t_delta[k] = 1.0 / d[k];
      t_max[k] = (double(c[k] + 1) - a[k]) / d[k];
    } else if (d[k] < 0) {
      step[k] = -1;
      t_delta[k] = -1.0 / d[k];
      t_max[k] = (double(c[k]) - a[k]) / d[k];
    } else {
      step[k] = 0;
      t_delta[k] = std::numeric_limits<double>::infinity();
      t_max[k] = std::numeric_limits<double>::infinity();
    }
  }
  // A bound on the steps (Manhattan distance between the end cells) guards against rounding.
  const int max_steps = (last - c).cwiseAbs().sum() + 3;
  for (int n = 0; n <= max_steps; ++n) {
    seen[g.linearIndex(c)] = 1;
    if (c == last) break;
    int k = 0;
    if (t_max[1] < t_max[k]) k = 1;
    if (t_max[2] < t_max[k]) k = 2;
    if (t_max[k] > s1) break;
    c[k] += step[k];
    if (c[k] < 0 || c[k] >= g.dims[k]) break;
    t_max[k] += t_delta[k];
  }
}

std::vector<uint8_t> packMask(const std::vector<uint8_t>& seen) {
  std::vector<uint8_t> out((seen.size() + 7) / 8, 0);
  for (size_t i = 0; i < seen.size(); ++i)
    if (seen[i]) out[i >> 3] |= uint8_t(1u << (i & 7u));
  return out;
}

}  // namespace occ4d::import
