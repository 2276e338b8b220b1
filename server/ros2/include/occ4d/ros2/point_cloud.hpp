#pragma once
// Time layers as ROS 2 sensor_msgs/msg/PointCloud2 on plain Cyclone DDS, so that `ros2 topic
// echo` and RViz2 on the same DDS domain see them without occ4d linking ROS 2. The DDS types come
// from proto/ros2 (ROS 2's own type names, e.g. sensor_msgs::msg::dds_::PointCloud2_); topics
// follow ROS 2's mapping of /occ4d/layer_<step> to the DDS topic "rt/occ4d/layer_<step>".

#include <dds/dds.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/model/status.hpp"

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

/// One DataWriter per layer topic on a participant the caller owns. Reliable, keep-last 1,
/// transient-local: RViz2's default PointCloud2 subscription (reliable, volatile) and best-effort
/// ones both match, and a subscriber that joins late gets the current layer at once.
class LayerPublisher {
 public:
  explicit LayerPublisher(dds_entity_t participant);
  ~LayerPublisher();
  LayerPublisher(const LayerPublisher&) = delete;
  LayerPublisher& operator=(const LayerPublisher&) = delete;

  /// Creates the writers of steps 0..steps-1 now, so subscribers match them before data flows.
  Status prepare(int steps);
  /// Publishes `cloud` on layerTopic(step), stamped `stamp` (s). Why not on failure.
  Status publish(int step, const LayerCloud& cloud, double stamp);

 private:
  StatusOr<dds_entity_t> writerFor(int step);
  dds_entity_t participant_;
  std::map<int, dds_entity_t> writers_;
};

}  // namespace occ4d::ros2
