// occ4d-server with ros2.enabled publishes its layers as sensor_msgs/msg/PointCloud2 that ROS 2
// can read: checked by a plain Cyclone subscriber (no ROS 2 here) built from proto/ros2 — the DDS
// type name ROS 2 matches on, the topic name, the nine export fields and every point's values.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <thread>
#include <tuple>

#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/ros2/point_cloud.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "ros2_test_util.hpp"
#include "sensor_msgs/msg/PointCloud2.h"

namespace occ4d {
namespace {
using namespace std::chrono_literals;

constexpr int kDomainRos2 = occ4d::testing::domains::kRos2;

struct Point {
  float x, y, z;
  uint32_t label;
  float probability, fx, fy, fz, t;
};

// Takes the newest sample with points from `reader`, waiting up to `timeout`.
bool takeCloud(dds_entity_t reader, std::vector<Point>* points, std::string* frame_id,
               std::vector<ros2::PointFieldInfo>* fields, uint32_t* point_step, double* stamp,
               std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const int n = dds_take(reader, samples, info, 1, 1);
    if (n > 0 && info[0].valid_data) {
      const auto* m = static_cast<const sensor_msgs_msg_dds__PointCloud2_*>(samples[0]);
      if (m->width > 0) {
        *frame_id = m->header.frame_id;
        *stamp = m->header.stamp.sec + 1e-9 * m->header.stamp.nanosec;
        *point_step = m->point_step;
        fields->clear();
        for (uint32_t i = 0; i < m->fields._length; ++i) {
          const auto& f = m->fields._buffer[i];
          fields->push_back({f.name, f.offset, f.datatype, f.count});
        }
        EXPECT_FALSE(m->is_bigendian);
        EXPECT_EQ(m->height, 1u);
        EXPECT_EQ(m->row_step, m->point_step * m->width);
        EXPECT_EQ(m->data._length, m->row_step);
        points->resize(m->width);
        for (uint32_t i = 0; i < m->width; ++i)
          std::memcpy(&(*points)[i], m->data._buffer + size_t(i) * m->point_step, 36);
        dds_return_loan(reader, samples, n);
        return true;
      }
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

TEST(Ros2PointCloud, LayersArriveAsRos2PointCloud2) {
  testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainRos2), "--log-level",
                                "info", "--set", "ros2.enabled=true", "--set", "ros2.layers=3", "--set",
                                "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ROS 2: layers", 60s)) << server.output();

  const StatusOr<dds_entity_t> joined = transport::joinDomain(kDomainRos2, true);
  ASSERT_TRUE(joined.ok()) << joined.status().message;
  const dds_entity_t participant = *joined;
  ASSERT_GT(participant, 0);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  std::map<int, dds_entity_t> readers;
  for (int step : {0, 1}) {
    const dds_entity_t topic = dds_create_topic(participant, &sensor_msgs_msg_dds__PointCloud2__desc,
                                                ros2::layerTopic(step).c_str(), nullptr, nullptr);
    ASSERT_GT(topic, 0);
    readers[step] = dds_create_reader(participant, topic, qos, nullptr);
    ASSERT_GT(readers[step], 0);
  }
  dds_delete_qos(qos);
  const dds_entity_t publications =
      dds_create_reader(participant, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  ASSERT_GT(publications, 0);

  // One forecast, two steps: a car of 4 x 2 x 2 voxels at 0.2 m that moves +0.4 m per step, ego at
  // world (5, 0, 0) so ego and world frames differ.
  client::Options o;
  o.domain_id = kDomainRos2;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  const ForecastFrame f = testing::carFrame("ros2-test", 2.0, /*ego_x=*/5.0, /*yaw=*/0.0);
  std::map<int, std::set<std::tuple<int, int, int>>> expected;  // step -> cells
  for (const ForecastStep& s : f.steps)
    for (const VoxelReport& v : s.occupancy.voxels) {
      const Eigen::Vector3i c = f.grid.cellOfIndex(v.index);
      expected[int(s.j)].insert({c.x(), c.y(), c.z()});
    }
  pub.publish(f);

  for (int step : {0, 1}) {
    std::vector<Point> pts;
    std::string frame_id;
    std::vector<ros2::PointFieldInfo> fields;
    uint32_t point_step = 0;
    double stamp = 0;
    ASSERT_TRUE(takeCloud(readers[step], &pts, &frame_id, &fields, &point_step, &stamp, 60s))
        << "no PointCloud2 on " << ros2::layerTopic(step) << "\n"
        << server.output();
    EXPECT_EQ(frame_id, "occ4d_ego");
    EXPECT_NEAR(stamp, 2.0 + 0.5 * step, 1e-6);
    EXPECT_EQ(point_step, 36u);
    const std::vector<std::tuple<std::string, uint32_t, uint8_t>> want = {
        {"x", 0, 7},       {"y", 4, 7},       {"z", 8, 7},       {"label", 12, 6}, {"probability", 16, 7},
        {"flow_x", 20, 7}, {"flow_y", 24, 7}, {"flow_z", 28, 7}, {"t", 32, 7}};
    ASSERT_EQ(fields.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) {
      EXPECT_EQ(fields[i].name, std::get<0>(want[i]));
      EXPECT_EQ(fields[i].offset, std::get<1>(want[i]));
      EXPECT_EQ(fields[i].datatype, std::get<2>(want[i]));
      EXPECT_EQ(fields[i].count, 1u);
    }
    // Ego-frame points: the frame's own cell centres (the newest ego is the frame's ego).
    std::set<std::tuple<int, int, int>> cells;
    for (const Point& p : pts) {
      const Eigen::Vector3i c = f.grid.cellOf(Eigen::Vector3f(p.x, p.y, p.z));
      cells.insert({c.x(), c.y(), c.z()});
      EXPECT_NEAR(p.x, f.grid.centerOfCell(c).x(), 1e-4);
      EXPECT_EQ(p.label, 4u);
      EXPECT_GT(p.probability, 0.5f);
      EXPECT_NEAR(p.fx, -1.f, 1e-4);
      EXPECT_NEAR(p.fy, 0.f, 1e-4);
      EXPECT_NEAR(p.t, 2.0 + 0.5 * step, 1e-5);
    }
    EXPECT_EQ(pts.size(), expected[step].size());
    EXPECT_EQ(cells, expected[step]);
  }

  // The type name ROS 2 matches on, as the server's writer announced it in discovery.
  bool found = false;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (!found && std::chrono::steady_clock::now() < deadline) {
    void* samples[16] = {nullptr};
    dds_sample_info_t info[16];
    const int n = dds_read(publications, samples, info, 16, 16);
    for (int i = 0; i < n; ++i) {
      if (!info[i].valid_data) continue;
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      if (std::string(ep->topic_name) == "rt/occ4d/layer_0") {
        EXPECT_STREQ(ep->type_name, "sensor_msgs::msg::dds_::PointCloud2_");
        found = true;
      }
    }
    if (n > 0) dds_return_loan(publications, samples, n);
    if (!found) std::this_thread::sleep_for(50ms);
  }
  EXPECT_TRUE(found) << "no publication of rt/occ4d/layer_0 discovered";
  dds_delete(participant);
}

// ros2.voxel_stride = 2: one point per 2 x 2 x 2 block of voxels (blocks aligned to the frame's
// origin), the block's most probable voxel at its own centre. The car's 4 x 2 x 2 voxels at ego
// x 1.1..1.7, y 0.1..0.3, z 0.1..0.3 fall into three 0.4 m blocks along x (x / 0.4 = 2, 3, 3, 4).
TEST(Ros2PointCloud, VoxelStrideDownsamplesTheCloud) {
  const int domain = occ4d::testing::domains::kRos2Downsample;
  testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "info",
                                "--set", "ros2.enabled=true", "--set", "ros2.layers=1", "--set",
                                "ros2.voxel_stride=2", "--set", "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ROS 2: layers", 60s)) << server.output();
  const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
  ASSERT_TRUE(joined.ok()) << joined.status().message;
  const dds_entity_t participant = *joined;
  const dds_entity_t reader = testing::makeReader(participant, &sensor_msgs_msg_dds__PointCloud2__desc,
                                                  ros2::layerTopic(0), testing::Subscriber::kLatched);
  client::Options o;
  o.domain_id = domain;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  const ForecastFrame f = testing::carFrame("ros2-stride", 2.0, 5.0, 0.0);
  pub.publish(f);
  std::vector<Point> pts;
  std::string frame_id;
  std::vector<ros2::PointFieldInfo> fields;
  uint32_t point_step = 0;
  double stamp = 0;
  ASSERT_TRUE(takeCloud(reader, &pts, &frame_id, &fields, &point_step, &stamp, 60s)) << server.output();
  ASSERT_EQ(pts.size(), 3u) << "16 voxels in 3 blocks of 2 x 2 x 2";
  std::set<int> blocks;
  for (const Point& p : pts) {
    const Eigen::Vector3i c = f.grid.cellOf(Eigen::Vector3f(p.x, p.y, p.z));
    EXPECT_NEAR(p.x, f.grid.centerOfCell(c).x(), 1e-4) << "a voxel's own centre";
    EXPECT_GE(c.x(), 25);
    EXPECT_LE(c.x(), 28);
    EXPECT_EQ(p.label, 4u);
    blocks.insert(int(std::floor(p.x / 0.4f)));
  }
  EXPECT_EQ(blocks, (std::set<int>{2, 3, 4}));
  dds_delete(participant);
}

}  // namespace
}  // namespace occ4d
