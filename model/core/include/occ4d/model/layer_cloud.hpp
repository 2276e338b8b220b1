#pragma once
// A time layer flattened to points: the hand-off from the map (TimeLayeredMap::layerCloud in
// server/core) to what consumes layers as points: export (PCD/PLY/.bt/.ot), render, the ROS 2
// publisher and the planning endpoints. Plain data, so that server/core and server/export do not
// depend on each other.

#include <cstdint>
#include <string>
#include <vector>

namespace occ4d {

struct LayerPoint {
  float x = 0, y = 0, z = 0;                 ///< voxel centre (m) in `frame`
  uint8_t label = 0;                         ///< nuScenes-Occupancy class 1..16
  float probability = 0;                     ///< fused P(occupied)
  float flow_x = 0, flow_y = 0, flow_z = 0;  ///< backward centripetal flow (m) in `frame`
  float t = 0;                               ///< layer time (s, absolute stamp)
};

struct LayerCloud {
  std::vector<LayerPoint> points;
  double resolution = 0.2;      ///< voxel edge (m) the points were sampled at
  std::string frame = "world";  ///< "world", or "ego" (the newest ego frame)
};

}  // namespace occ4d
