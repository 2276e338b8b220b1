#pragma once
// Pull resampling of a forecast step onto map keys (the first half of fast fusion): every map
// voxel whose centre falls in a reported frame cell takes that cell's report, so rotated or
// coarser frames leave no holes and no map voxel is reported twice.

#include <Eigen/Geometry>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/server/layer_tree.hpp"

namespace occ4d::server {

/// True when the ego frame's z axis is the world's (the rotation is a yaw only, exactly); such
/// frames take the faster separable path.
bool isGravityAligned(const Eigen::Isometry3f& T_world_ego);

/// One step's occupied voxels pulled onto map keys (flow rotated to the world), sorted by morton
/// code. The frame cell of a map voxel is the one frameCellOfMapCenter names. `keys` supplies the
/// map's key arithmetic only. `out` is overwritten (its capacity reused). Only the step's voxels
/// [first, last) are resampled (all by default), so that parts of a step can be prepared in
/// parallel; their outputs have disjoint keys.
void resampleStep(const ForecastStep& step, const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                  const LayerTree& keys, std::vector<KeyedReport>& out, size_t first = 0,
                  size_t last = size_t(-1));

}  // namespace occ4d::server
