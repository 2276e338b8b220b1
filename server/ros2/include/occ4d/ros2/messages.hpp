#pragma once
// The ROS 2 topics besides the PointCloud2 layers -- TF, nav_msgs/OccupancyGrid,
// octomap_msgs/Octomap -- and one writer class for all of them that keeps its last sample, so
// that a reader that joins late (RViz2's default subscription is volatile: it gets nothing that
// was written before it matched) can be sent the current one again (docs/PROTOCOL.md "ROS 2 output").

#include <dds/dds.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/ros2/layer_views.hpp"

namespace occ4d::ros2 {

/// builtin_interfaces/Time of a stamp in seconds (nanosec rounded, never 1e9).
struct RosTime {
  int32_t sec = 0;
  uint32_t nanosec = 0;
};
RosTime rosTime(double seconds);

enum class Durability { kVolatile, kTransientLocal };

/// One DDS writer on one ROS 2 topic (reliable, keep-last `depth`, `durability`), with the last
/// sample written, kept so that it can be written again.
class TopicWriter {
 public:
  /// Writes one sample (the closure owns the buffers the DDS struct points into).
  using Sample = std::function<dds_return_t(dds_entity_t writer)>;

  static StatusOr<std::unique_ptr<TopicWriter>> create(dds_entity_t participant,
                                                       const dds_topic_descriptor_t* type,
                                                       const std::string& name, Durability durability,
                                                       int depth);
  ~TopicWriter();
  TopicWriter(const TopicWriter&) = delete;
  TopicWriter& operator=(const TopicWriter&) = delete;

  const std::string& name() const { return name_; }
  Status write(Sample sample);
  /// Writes the last sample again (nothing before the first write).
  Status resend();
  bool hasSample() const { return bool(last_); }
  /// True when a reader matched this writer since the last call (DDS publication-matched count).
  bool readersJoined();

 private:
  TopicWriter(std::string name, dds_entity_t writer) : name_(std::move(name)), writer_(writer) {}
  std::string name_;
  dds_entity_t writer_;
  Sample last_;
  uint32_t matched_total_ = 0;
};

/// sensor_msgs/PointCloud2 of a cloud (point_cloud.hpp's nine fields).
TopicWriter::Sample pointCloudSample(const LayerCloud& cloud, RosTime stamp, std::string frame_id);

struct TransformInfo {
  std::string parent, child;
  RosTime stamp;
  Eigen::Isometry3d T_parent_child = Eigen::Isometry3d::Identity();
};
/// tf2_msgs/TFMessage, for rt/tf and rt/tf_static.
TopicWriter::Sample tfSample(std::vector<TransformInfo> transforms);

/// nav_msgs/OccupancyGrid; info.map_load_time carries `valid` (the layer's time), header.stamp `stamp`.
TopicWriter::Sample gridSample(const GridGeometry& g, std::vector<int8_t> data, RosTime stamp, RosTime valid,
                               std::string frame_id);

/// octomap_msgs/Octomap with binary = true, id "OcTree".
TopicWriter::Sample octomapSample(std::string binary_data, double resolution, RosTime stamp,
                                  std::string frame_id);

}  // namespace occ4d::ros2
