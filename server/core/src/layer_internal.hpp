#pragma once
// Internals of TimeLayeredMap shared by its .cpp files.

#include <vector>

#include "occ4d/server/resample.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

/// What one fused frame step left in a layer: enough to evaluate its free-space update later.
struct Coverage {
  Eigen::Isometry3f T_ego_world;
  GridSpec grid;
  float weight = 1.0f;
  float free_probability = 0.1f;
  Eigen::AlignedBox3f world_box;

  bool contains(const Eigen::Vector3f& center_world) const {
    return world_box.contains(center_world) &&
           grid.containsCell(frameCellOfMapCenter(T_ego_world, grid, center_world));
  }

  /// Whether contains() holds for no, some or every point of a world box (conservative: kAll and
  /// kNone only with a margin of 1e-3 cells, far above float rounding; the rest is kPartial).
  BoxCoverage classify(const Eigen::AlignedBox3f& box) const {
    if (!world_box.intersects(box)) return BoxCoverage::kNone;
    const Eigen::Vector3f half = 0.5f * box.sizes();
    const Eigen::Vector3f rel = (T_ego_world * box.center() - grid.origin).cwiseQuotient(grid.voxel_size);
    const Eigen::Vector3f ext = (T_ego_world.linear().cwiseAbs() * half).cwiseQuotient(grid.voxel_size);
    const Eigen::Array3f lo = (rel - ext).array(), hi = (rel + ext).array();
    const Eigen::Array3f dims = grid.dims.cast<float>().array();
    constexpr float kMargin = 1e-3f;
    if ((hi < -kMargin).any() || (lo > dims + kMargin).any()) return BoxCoverage::kNone;
    if ((lo >= kMargin).all() && (hi <= dims - kMargin).all() && world_box.contains(box)) return BoxCoverage::kAll;
    return BoxCoverage::kPartial;
  }
};

inline Eigen::AlignedBox3f worldBoxOf(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego) {
  Eigen::AlignedBox3f box;
  const Eigen::Vector3f lo = grid.origin, hi = grid.maxCorner();
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f corner((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
    box.extend(T_world_ego * corner);
  }
  return box;
}

struct TimeLayeredMap::Layer {
  int64_t key = 0;
  double t = 0.0;
  std::unique_ptr<LayerTree> tree;
  std::vector<Coverage> coverages;  // oldest first

  /// Implicit belief of a voxel that is not stored: the rule folded over the coverages.
  float implicitLogOdds(const Eigen::Vector3f& center_world, const FusionParams& fp, bool* covered) const {
    float L = 0.0f;
    bool any = false;
    for (const Coverage& c : coverages) {
      if (!c.contains(center_world)) continue;
      L = fuseLogOdds(L, c.free_probability, c.weight, fp);
      any = true;
    }
    if (covered) *covered = any;
    return L;
  }
};

}  // namespace occ4d::server
