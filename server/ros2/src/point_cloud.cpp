// sensor_msgs/PointCloud2 samples of a LayerCloud and their DDS writers.

#include "occ4d/ros2/point_cloud.hpp"

#include <cmath>
#include <cstring>

#include "sensor_msgs/msg/PointCloud2.h"

namespace occ4d::ros2 {

const std::vector<PointFieldInfo>& layerFields() {
  static const std::vector<PointFieldInfo> fields = {{"x", 0, kPointFieldFloat32, 1},
                                                     {"y", 4, kPointFieldFloat32, 1},
                                                     {"z", 8, kPointFieldFloat32, 1},
                                                     {"label", 12, kPointFieldUint32, 1},
                                                     {"probability", 16, kPointFieldFloat32, 1},
                                                     {"flow_x", 20, kPointFieldFloat32, 1},
                                                     {"flow_y", 24, kPointFieldFloat32, 1},
                                                     {"flow_z", 28, kPointFieldFloat32, 1},
                                                     {"t", 32, kPointFieldFloat32, 1}};
  return fields;
}

std::vector<uint8_t> packLayer(const LayerCloud& cloud) {
  static_assert(sizeof(float) == 4, "PointCloud2 FLOAT32 fields");
  std::vector<uint8_t> data(cloud.points.size() * kPointStep);
  uint8_t* out = data.data();
  for (const LayerPoint& p : cloud.points) {
    const uint32_t label = p.label;
    const float f[9] = {p.x, p.y, p.z, 0.f, p.probability, p.flow_x, p.flow_y, p.flow_z, p.t};
    std::memcpy(out, f, sizeof f);  // x86/ARM little endian, as is_bigendian = false says
    std::memcpy(out + 12, &label, 4);
    out += kPointStep;
  }
  return data;
}

std::string layerTopic(int step) { return "rt/occ4d/layer_" + std::to_string(step); }

std::string frameIdOf(const std::string& frame) { return frame == "world" ? "occ4d_world" : "occ4d_ego"; }

LayerPublisher::LayerPublisher(dds_entity_t participant) : participant_(participant) {}

LayerPublisher::~LayerPublisher() {
  for (const auto& [step, w] : writers_) dds_delete(w);
}

StatusOr<dds_entity_t> LayerPublisher::writerFor(int step) {
  const auto it = writers_.find(step);
  if (it != writers_.end()) return it->second;
  const std::string name = layerTopic(step);
  const dds_entity_t topic =
      dds_create_topic(participant_, &sensor_msgs_msg_dds__PointCloud2__desc, name.c_str(), nullptr, nullptr);
  if (topic < 0) return Status::error("cannot create topic " + name + ": " + dds_strretcode(topic));
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  const dds_entity_t w = dds_create_writer(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (w < 0) return Status::error("cannot create writer on " + name + ": " + dds_strretcode(w));
  writers_[step] = w;
  return w;
}

Status LayerPublisher::prepare(int steps) {
  for (int step = 0; step < steps; ++step) {
    if (const StatusOr<dds_entity_t> w = writerFor(step); !w.ok()) return w.status();
  }
  return Status::success();
}

Status LayerPublisher::publish(int step, const LayerCloud& cloud, double stamp) {
  const StatusOr<dds_entity_t> writer = writerFor(step);
  if (!writer.ok()) return writer.status();
  const dds_entity_t w = *writer;
  std::vector<uint8_t> data = packLayer(cloud);
  std::string frame_id = frameIdOf(cloud.frame);
  std::vector<std::string> names;
  std::vector<sensor_msgs_msg_dds__PointField_> fields;
  for (const PointFieldInfo& f : layerFields()) names.push_back(f.name);
  for (size_t i = 0; i < layerFields().size(); ++i) {
    const PointFieldInfo& f = layerFields()[i];
    fields.push_back({names[i].data(), f.offset, f.datatype, f.count});
  }
  sensor_msgs_msg_dds__PointCloud2_ msg{};
  const double sec = std::floor(stamp);
  msg.header.stamp.sec = int32_t(sec);
  msg.header.stamp.nanosec = uint32_t(std::min(999999999.0, std::round((stamp - sec) * 1e9)));
  msg.header.frame_id = frame_id.data();
  msg.height = 1;
  msg.width = uint32_t(cloud.points.size());
  msg.fields._buffer = fields.data();
  msg.fields._length = msg.fields._maximum = uint32_t(fields.size());
  msg.fields._release = false;
  msg.is_bigendian = false;
  msg.point_step = kPointStep;
  msg.row_step = kPointStep * msg.width;
  msg.data._buffer = data.data();
  msg.data._length = msg.data._maximum = uint32_t(data.size());
  msg.data._release = false;
  msg.is_dense = true;
  const dds_return_t rc = dds_write(w, &msg);
  if (rc < 0) return Status::error("cannot publish on " + layerTopic(step) + ": " + dds_strretcode(rc));
  return Status::success();
}

}  // namespace occ4d::ros2
