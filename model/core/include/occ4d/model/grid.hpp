#pragma once
// Voxel grid geometry in the ego (LiDAR) frame of a frame's present timestep.
//
// Linear index convention: numpy C order over (x, y, z), i.e.
//   index = (ix * ny + iy) * nz + iz
// so that a Cam4DOcc-style array of shape (nx, ny, nz) and np.ravel_multi_index agree with it.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>

#include "occ4d/model/status.hpp"

namespace occ4d {

struct GridSpec {
  Eigen::Vector3f origin{-51.2f, -51.2f, -5.0f};  ///< min corner of the grid, ego frame (m)
  Eigen::Vector3f voxel_size{0.2f, 0.2f, 0.2f};   ///< edge lengths (m)
  Eigen::Vector3i dims{512, 512, 40};             ///< voxel counts along x, y, z

  /// Cam4DOcc fine grid: x,y in [-51.2, 51.2) m, z in [-5, 3) m at 0.2 m -> 512 x 512 x 40.
  static GridSpec fine();
  /// World-model native coarse grid: 200 x 200 x 16 at 0.512 m x 0.512 m x 0.5 m, same extent.
  static GridSpec coarse();

  /// nx * ny * nz, saturated at INT64_MAX (2^30 x 2^30 x 16 would wrap to 0 in int64); negative
  /// for a negative dim.
  int64_t numVoxels() const {
    int64_t n = 0;
    if (__builtin_mul_overflow(int64_t(dims.x()) * dims.y(), int64_t(dims.z()), &n)) return INT64_MAX;
    return n;
  }
  Eigen::Vector3f maxCorner() const { return origin + voxel_size.cwiseProduct(dims.cast<float>()); }

  /// Why not, for non-positive or non-finite sizes, or more voxels than a uint32 index holds.
  Status isValid() const;

  bool containsCell(const Eigen::Vector3i& c) const {
    return (c.array() >= 0).all() && (c.array() < dims.array()).all();
  }
  /// Cell containing p_ego (may be outside the grid; check with containsCell). Inline: it is the
  /// inner loop of fusion's resampling and of every coverage test.
  Eigen::Vector3i cellOf(const Eigen::Vector3f& p_ego) const {
    const Eigen::Vector3f rel = (p_ego - origin).cwiseQuotient(voxel_size);
    return {floorToInt(rel.x()), floorToInt(rel.y()), floorToInt(rel.z())};
  }
  static int floorToInt(float v) {
    const int i = static_cast<int>(v);
    return i - (v < static_cast<float>(i));
  }
  std::optional<uint32_t> indexOf(const Eigen::Vector3f& p_ego) const;
  bool contains(const Eigen::Vector3f& p_ego) const { return containsCell(cellOf(p_ego)); }

  uint32_t linearIndex(const Eigen::Vector3i& c) const {
    return uint32_t((int64_t(c.x()) * dims.y() + c.y()) * dims.z() + c.z());
  }
  Eigen::Vector3i cellOfIndex(uint32_t index) const;
  Eigen::Vector3f centerOfCell(const Eigen::Vector3i& c) const {
    return origin + voxel_size.cwiseProduct(c.cast<float>() + Eigen::Vector3f::Constant(0.5f));
  }
  Eigen::Vector3f centerOfIndex(uint32_t index) const { return centerOfCell(cellOfIndex(index)); }

  bool operator==(const GridSpec& o) const {
    return origin == o.origin && voxel_size == o.voxel_size && dims == o.dims;
  }
  bool operator!=(const GridSpec& o) const { return !(*this == o); }
};

}  // namespace occ4d
