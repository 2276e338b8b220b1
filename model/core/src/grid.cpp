#include "occ4d/model/grid.hpp"

#include <cmath>
#include <limits>
#include <sstream>

namespace occ4d {

GridSpec GridSpec::fine() { return GridSpec{}; }

GridSpec GridSpec::coarse() {
  GridSpec g;
  g.voxel_size = {0.512f, 0.512f, 0.5f};
  g.dims = {200, 200, 16};
  return g;
}

Status GridSpec::isValid() const {
  std::ostringstream why;
  if (!origin.allFinite()) why << "grid origin is not finite; ";
  if (!voxel_size.allFinite() || (voxel_size.array() <= 0.0f).any())
    why << "grid voxel_size must be finite and > 0; ";
  if ((dims.array() <= 0).any()) why << "grid dims must all be > 0; ";
  if ((dims.array() > 0).all() && numVoxels() > int64_t(std::numeric_limits<uint32_t>::max()))
    why << "grid has " << numVoxels() << " voxels, more than a uint32 index can address; ";
  const std::string s = why.str();
  if (s.empty()) return Status::success();
  return Status::error(s.substr(0, s.size() - 2));
}

std::optional<uint32_t> GridSpec::indexOf(const Eigen::Vector3f& p_ego) const {
  if (!p_ego.allFinite()) return std::nullopt;
  const Eigen::Vector3i c = cellOf(p_ego);
  if (!containsCell(c)) return std::nullopt;
  return linearIndex(c);
}

Eigen::Vector3i GridSpec::cellOfIndex(uint32_t index) const {
  const int iz = int(index % uint32_t(dims.z()));
  const uint32_t xy = index / uint32_t(dims.z());
  const int iy = int(xy % uint32_t(dims.y()));
  const int ix = int(xy / uint32_t(dims.y()));
  return {ix, iy, iz};
}

}  // namespace occ4d
