#pragma once
// The slow, obvious reference for TimeLayeredMap::fuse: for every map voxel whose centre lies in
// a frame's grid, look up its frame cell and apply the fusion rule with OctoMap's own
// search()/setNodeValue(), one voxel at a time. Free space is stored explicitly; a voxel whose
// cell a step neither reports nor observed (its observed_mask) is not touched by that step.
// Used by tests (equality with the fast path) and by occ4d-bench fusion (the baseline).

#include <map>
#include <memory>
#include <optional>

#include "occ4d/model/frame.hpp"
#include "occ4d/server/layer_tree.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

class NaiveLayeredMap {
 public:
  explicit NaiveLayeredMap(MapParams params) : params_(std::move(params)) {}

  /// Returns the number of per-voxel updates made.
  size_t fuse(const ForecastFrame& frame);

  std::optional<VoxelBelief> belief(int64_t layer_key, const octomap::OcTreeKey& key) const;
  const LayerTree* tree(int64_t layer_key) const;

 private:
  MapParams params_;
  std::map<int64_t, std::unique_ptr<LayerTree>> layers_;
};

}  // namespace occ4d::server
