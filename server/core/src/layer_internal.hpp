#pragma once
// Internals of TimeLayeredMap shared by its .cpp files.

#include <memory>
#include <vector>

#include "occ4d/server/resample.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

/// What one fused frame step left in a layer: enough to evaluate its free-space update later.
struct Coverage {
  /// World point -> frame cell units (rel = A p + b; the cell is floor(rel)), the same transform
  /// resampling uses, precomputed: this test runs for every pending coverage of every report.
  Eigen::Matrix3f A;
  Eigen::Vector3f b;
  Eigen::Vector3i dims;
  float free_increment = 0.0f;  ///< w_j * logit(free probability), as fuseFree adds it
  Eigen::AlignedBox3f world_box;
  uint32_t seq = 0;  ///< order among the layer's coverages (1, 2, ...)
  /// The step's observed-cell mask (OccupancyGrid::observed_mask, validated to one bit per cell),
  /// shared by the steps and layers of one frame that carry the same one; null: every cell.
  std::shared_ptr<const std::vector<uint8_t>> mask;
  static Coverage of(const Eigen::Isometry3f& T_world_ego, const GridSpec& grid, float free_increment,
                     const Eigen::AlignedBox3f& world_box, uint32_t seq,
                     std::shared_ptr<const std::vector<uint8_t>> mask = nullptr) {
    const CellTransform ct = cellTransformOf(grid, T_world_ego);
    return {ct.A, ct.b, grid.dims, free_increment, world_box, seq, std::move(mask)};
  }

  /// Whether the step observed the map voxel centred at `center_world`: its frame cell is in the
  /// grid and in the mask. (Reported cells are observed too, but their map voxels are stored
  /// leaves marked current through this coverage, so they never ask.)
  bool contains(const Eigen::Vector3f& center_world) const {
    if (!world_box.contains(center_world)) return false;
    const Eigen::Vector3f rel = A * center_world + b;
    const int x = GridSpec::floorToInt(rel.x()), y = GridSpec::floorToInt(rel.y()),
              z = GridSpec::floorToInt(rel.z());
    if (!(x >= 0 && y >= 0 && z >= 0 && x < dims.x() && y < dims.y() && z < dims.z())) return false;
    if (!mask) return true;
    const uint64_t i = (uint64_t(x) * uint64_t(dims.y()) + uint64_t(y)) * uint64_t(dims.z()) + uint64_t(z);
    return (((*mask)[size_t(i >> 3)] >> (i & 7u)) & 1u) != 0;
  }
};

inline Eigen::AlignedBox3f worldBoxOf(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego) {
  Eigen::AlignedBox3f box;
  const Eigen::Vector3f lo = grid.origin, hi = grid.maxCorner();
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f corner((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                                 (i & 4) ? hi.z() : lo.z());
    box.extend(T_world_ego * corner);
  }
  return box;
}

/// One time layer. Free space is applied lazily: a frame step updates only the leaves it
/// reports; a stored leaf's belief is its last explicit update (through coverage `fused_seq`)
/// followed by the free-space update of every later coverage that contains it, in order. That is
/// exactly the eager per-voxel rule, at a cost per frame proportional to its reports instead of
/// to everything the layer stores.
struct TimeLayeredMap::Layer {
  int64_t key = 0;
  double t = 0.0;
  std::unique_ptr<LayerTree> tree;
  std::vector<Coverage> coverages;  // oldest first, increasing seq
  uint32_t next_seq = 1;
  /// Every stored leaf is current through at least this coverage (so it may be forgotten).
  uint32_t all_current_through = 0;
  /// The map version (TimeLayeredMap::version) of the last frame that changed this layer.
  uint64_t changed_at = 0;

  /// Implicit belief of a voxel that is not stored: the rule folded over the coverages.
  float implicitLogOdds(const Eigen::Vector3f& center_world, const FusionParams& fp, bool* covered) const {
    float L = 0.0f;
    bool any = false;
    for (const Coverage& c : coverages) {
      if (!c.contains(center_world)) continue;
      L = fuseLogOddsIncrement(L, c.free_increment, fp);
      any = true;
    }
    if (covered) *covered = any;
    return L;
  }

  /// The current belief of a stored leaf (see above).
  VoxelBelief beliefOf(const LayerNode& leaf, const Eigen::Vector3f& center_world,
                       const FusionParams& fp) const {
    VoxelBelief b = leaf.belief();
    for (const Coverage& c : coverages)
      if (c.seq > leaf.fused_seq && c.contains(center_world)) fuseFreeIncrement(b, c.free_increment, fp);
    return b;
  }

  /// Remembers a fused step's coverage, forgetting the oldest beyond `max_coverages`; before a
  /// coverage some leaf still owes an update to is forgotten, every leaf is brought up to date.
  void addCoverage(const Coverage& c, size_t max_coverages, const FusionParams& fp) {
    coverages.push_back(c);
    if (coverages.size() <= max_coverages) return;
    if (coverages.front().seq > all_current_through) {
      const uint32_t newest = coverages.back().seq;
      tree->forEachLeaf([&](const octomap::OcTreeKey& key, LayerNode& leaf) {
        if (leaf.fused_seq >= newest) return;
        leaf.setBelief(beliefOf(leaf, tree->centerOf(key), fp));
        leaf.fused_seq = newest;
      });
      all_current_through = newest;
    }
    coverages.erase(coverages.begin());
  }
};

}  // namespace occ4d::server
