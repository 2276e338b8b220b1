// TopicWriter and the TF, OccupancyGrid, Octomap and PointCloud2 samples (messages.hpp).

#include "occ4d/ros2/messages.hpp"

#include <algorithm>
#include <cmath>

#include "nav_msgs/msg/OccupancyGrid.h"
#include "occ4d/ros2/point_cloud.hpp"
#include "octomap_msgs/msg/Octomap.h"
#include "sensor_msgs/msg/PointCloud2.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace occ4d::ros2 {

RosTime rosTime(double seconds) {
  const double sec = std::floor(seconds);
  return {int32_t(sec), uint32_t(std::min(999999999.0, std::round((seconds - sec) * 1e9)))};
}

StatusOr<std::unique_ptr<TopicWriter>> TopicWriter::create(dds_entity_t participant,
                                                           const dds_topic_descriptor_t* type,
                                                           const std::string& name, Durability durability,
                                                           int depth) {
  const dds_entity_t topic = dds_create_topic(participant, type, name.c_str(), nullptr, nullptr);
  if (topic < 0) return Status::error("cannot create topic " + name + ": " + dds_strretcode(topic));
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(qos, durability == Durability::kTransientLocal ? DDS_DURABILITY_TRANSIENT_LOCAL
                                                                     : DDS_DURABILITY_VOLATILE);
  const dds_entity_t w = dds_create_writer(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (w < 0) return Status::error("cannot create writer on " + name + ": " + dds_strretcode(w));
  return std::unique_ptr<TopicWriter>(new TopicWriter(name, w));
}

TopicWriter::~TopicWriter() { dds_delete(writer_); }

Status TopicWriter::write(Sample sample) {
  last_ = std::move(sample);
  return resend();
}

Status TopicWriter::resend() {
  if (!last_) return Status::success();
  const dds_return_t rc = last_(writer_);
  if (rc < 0) return Status::error("cannot publish on " + name_ + ": " + dds_strretcode(rc));
  return Status::success();
}

bool TopicWriter::readersJoined() {
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(writer_, &st) < 0) return false;
  const bool joined = st.total_count > matched_total_;
  matched_total_ = st.total_count;
  return joined;
}

namespace {

template <class Seq, class T>
void borrow(Seq& seq, std::vector<T>& v) {
  seq._buffer = v.data();
  seq._length = seq._maximum = uint32_t(v.size());
  seq._release = false;
}

builtin_interfaces_msg_dds__Time_ timeOf(RosTime t) { return {t.sec, t.nanosec}; }

}  // namespace

TopicWriter::Sample pointCloudSample(const LayerCloud& cloud, RosTime stamp, std::string frame_id) {
  auto data = std::make_shared<std::vector<uint8_t>>(packLayer(cloud));
  auto names = std::make_shared<std::vector<std::string>>();
  for (const PointFieldInfo& f : layerFields()) names->push_back(f.name);
  const uint32_t width = uint32_t(cloud.points.size());
  return [data, names, width, stamp, frame_id = std::move(frame_id)](dds_entity_t w) mutable {
    std::vector<sensor_msgs_msg_dds__PointField_> fields;
    for (size_t i = 0; i < layerFields().size(); ++i) {
      const PointFieldInfo& f = layerFields()[i];
      fields.push_back({(*names)[i].data(), f.offset, f.datatype, f.count});
    }
    sensor_msgs_msg_dds__PointCloud2_ msg{};
    msg.header.stamp = timeOf(stamp);
    msg.header.frame_id = frame_id.data();
    msg.height = 1;
    msg.width = width;
    borrow(msg.fields, fields);
    msg.is_bigendian = false;
    msg.point_step = kPointStep;
    msg.row_step = kPointStep * width;
    borrow(msg.data, *data);
    msg.is_dense = true;
    return dds_write(w, &msg);
  };
}

TopicWriter::Sample tfSample(std::vector<TransformInfo> transforms) {
  return [transforms = std::move(transforms)](dds_entity_t w) mutable {
    std::vector<geometry_msgs_msg_dds__TransformStamped_> out;
    for (TransformInfo& t : transforms) {
      geometry_msgs_msg_dds__TransformStamped_ m{};
      m.header.stamp = timeOf(t.stamp);
      m.header.frame_id = t.parent.data();
      m.child_frame_id = t.child.data();
      const Eigen::Vector3d p = t.T_parent_child.translation();
      const Eigen::Quaterniond q(t.T_parent_child.rotation());
      m.transform.translation = {p.x(), p.y(), p.z()};
      m.transform.rotation = {q.x(), q.y(), q.z(), q.w()};
      out.push_back(m);
    }
    tf2_msgs_msg_dds__TFMessage_ msg{};
    borrow(msg.transforms, out);
    return dds_write(w, &msg);
  };
}

TopicWriter::Sample gridSample(const GridGeometry& g, std::vector<int8_t> data, RosTime stamp, RosTime valid,
                               std::string frame_id) {
  auto cells = std::make_shared<std::vector<int8_t>>(std::move(data));
  return [g, cells, stamp, valid, frame_id = std::move(frame_id)](dds_entity_t w) mutable {
    nav_msgs_msg_dds__OccupancyGrid_ msg{};
    msg.header.stamp = timeOf(stamp);
    msg.header.frame_id = frame_id.data();
    msg.info.map_load_time = timeOf(valid);
    msg.info.resolution = float(g.resolution);
    msg.info.width = g.width;
    msg.info.height = g.height;
    msg.info.origin.position = {g.origin_x, g.origin_y, 0.0};
    msg.info.origin.orientation = {0.0, 0.0, 0.0, 1.0};
    borrow(msg.data, *cells);
    return dds_write(w, &msg);
  };
}

TopicWriter::Sample octomapSample(std::string binary_data, double resolution, RosTime stamp,
                                  std::string frame_id) {
  auto bytes = std::make_shared<std::vector<int8_t>>(binary_data.begin(), binary_data.end());
  return [bytes, resolution, stamp, frame_id = std::move(frame_id)](dds_entity_t w) mutable {
    std::string id = "OcTree";
    octomap_msgs_msg_dds__Octomap_ msg{};
    msg.header.stamp = timeOf(stamp);
    msg.header.frame_id = frame_id.data();
    msg.binary = true;
    msg.id = id.data();
    msg.resolution = resolution;
    borrow(msg.data, *bytes);
    return dds_write(w, &msg);
  };
}

}  // namespace occ4d::ros2
