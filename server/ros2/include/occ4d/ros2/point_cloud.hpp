#pragma once
// Time layers as ROS 2 sensor_msgs/msg/PointCloud2 on plain Cyclone DDS, so that `ros2 topic
// echo` and RViz2 on the same DDS domain see them without occ4d linking ROS 2. The DDS types come
// from proto/ros2 (ROS 2's own type names, e.g. sensor_msgs::msg::dds_::PointCloud2_); topics
// follow ROS 2's mapping of /occ4d/layer_<step> to the DDS topic "rt/occ4d/layer_<step>".

#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"

namespace occ4d::ros2 {

// sensor_msgs/msg/PointField datatypes (the message's constants).
inline constexpr uint8_t kPointFieldUint32 = 6;
inline constexpr uint8_t kPointFieldFloat32 = 7;

struct PointFieldInfo {
  std::string name;
  uint32_t offset = 0;
  uint8_t datatype = 0;
  uint32_t count = 1;
};

/// The export's nine fields (docs/EXPORT.md), as in PCD: x y z label probability flow_x flow_y
/// flow_z t, 4 bytes each (label UINT32, the rest FLOAT32), a 36-byte point.
const std::vector<PointFieldInfo>& layerFields();
inline constexpr uint32_t kPointStep = 36;

/// The cloud's points as PointCloud2 `data` (little endian, kPointStep bytes per point).
std::vector<uint8_t> packLayer(const LayerCloud& cloud);

/// ROS 2 topic /occ4d/layer_<step> as a DDS topic name: "rt/occ4d/layer_<step>". step = 0 is the
/// newest layer ("now"), 1 the next future layer, ... (ROS names allow no '-', so no past layers).
std::string layerTopic(int step);
/// The frame_id the clouds carry: "occ4d_ego" (newest ego frame) or "occ4d_world".
std::string frameIdOf(const std::string& frame);

/// The frame_id of step `step`'s messages with ros2.stamp=issue: the base frame for step 0,
/// "<base>_plus_<ms>ms" for a future step (ms = step x layer_dt, rounded), a frame that rt/tf_static
/// ties to the base frame with the identity (the points are in the base frame; the name carries
/// the offset, since the stamp is the present).
std::string stepFrameId(const std::string& base, int step, double layer_dt);

}  // namespace occ4d::ros2
