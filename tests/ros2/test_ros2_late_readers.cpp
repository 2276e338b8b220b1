// issue 28 item 3, with a plain Cyclone subscriber built from proto/ros2 (the IDL written from the
// official ROS 2 definitions): TF on rt/tf and rt/tf_static; issue-time stamps with the offset in
// the frame id; readers with RViz2's and `ros2 topic echo`'s QoS that join after the layers (and
// the future OccupancyGrid) went out get them within about one period (ros2.rate_hz); a frame that
// changes one layer republishes that layer only.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>

#include "../integration/test_domains.hpp"
#include "nav_msgs/msg/OccupancyGrid.h"
#include "occ4d/client/publisher.hpp"
#include "occ4d/ros2/point_cloud.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "ros2_test_util.hpp"
#include "sensor_msgs/msg/PointCloud2.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace occ4d {
namespace {
using namespace std::chrono_literals;
using testing::Subscriber;
using Cloud = sensor_msgs_msg_dds__PointCloud2_;
using Tf = tf2_msgs_msg_dds__TFMessage_;
using Grid = nav_msgs_msg_dds__OccupancyGrid_;

constexpr int kDomain = testing::domains::kRos2LateReaders;
constexpr double kYaw = 0.3;

struct CloudSeen {
  std::string frame_id;
  double stamp = 0;
  uint32_t width = 0;
  float first_t = 0;
};

bool takeCloud(dds_entity_t r, CloudSeen* seen, std::chrono::milliseconds timeout) {
  return testing::takeUntil<Cloud>(
      r,
      [&](const Cloud& m) {
        seen->frame_id = m.header.frame_id;
        seen->stamp = testing::secondsOf(m.header.stamp.sec, m.header.stamp.nanosec);
        seen->width = m.width;
        if (m.width > 0) std::memcpy(&seen->first_t, m.data._buffer + 32, 4);
        return true;
      },
      timeout);
}

TEST(Ros2LateReaders, TfIssueStampsLateReadersAndOnlyChangedLayers) {
  const double rate_hz = 1.0;
  testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain), "--log-level", "info",
                                "--set", "ros2.enabled=true", "--set", "ros2.layers=2", "--set",
                                "ros2.rate_hz=1", "--set", "ros2.stamp=issue", "--set", "ros2.grid=true",
                                "--set", "ros2.grid_t=0.5", "--set", "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ROS 2: layers", 60s)) << server.output();
  const StatusOr<dds_entity_t> joined = transport::joinDomain(kDomain, true);
  ASSERT_TRUE(joined.ok()) << joined.status().message;
  const dds_entity_t p = *joined;
  // A latched reader from the start only tells when the layers went out.
  const dds_entity_t early = testing::makeReader(p, &sensor_msgs_msg_dds__PointCloud2__desc,
                                                 ros2::layerTopic(1), Subscriber::kLatched);

  client::Options o;
  o.domain_id = kDomain;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  pub.publish(testing::carFrame("ros2-late", 2.0, 5.0, kYaw));
  CloudSeen first;
  ASSERT_TRUE(takeCloud(early, &first, 60s)) << "no layer published\n" << server.output();

  // Join late: RViz2-style and echo-style readers of both layers, tf2's listeners.
  const auto joined_at = std::chrono::steady_clock::now();
  std::map<std::pair<int, Subscriber>, dds_entity_t> layer;
  for (int step : {0, 1})
    for (Subscriber s : {Subscriber::kRviz, Subscriber::kEcho})
      layer[{step, s}] =
          testing::makeReader(p, &sensor_msgs_msg_dds__PointCloud2__desc, ros2::layerTopic(step), s);
  std::map<int, uint32_t> width;  // step -> points the late readers got
  const dds_entity_t grid_future = testing::makeReader(p, &nav_msgs_msg_dds__OccupancyGrid__desc,
                                                       "rt/occ4d/grid_future", Subscriber::kRviz);
  const dds_entity_t tf =
      testing::makeReader(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf", Subscriber::kTfListener);
  const dds_entity_t tf_static =
      testing::makeReader(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf_static", Subscriber::kTfStatic);

  // Readers that joined are served on the ~5 Hz tick that notices them (0.2 s here); discovery on
  // a loaded 2-core machine takes its time, so the bound is one period plus slack.
  const auto bound = std::chrono::milliseconds(int(1000 / rate_hz)) + 2s;
  for (auto& [which, r] : layer) {
    CloudSeen seen;
    ASSERT_TRUE(takeCloud(r, &seen, 60s)) << "late reader of step " << which.first << " got nothing";
    const auto after = std::chrono::steady_clock::now() - joined_at;
    std::printf("late %s reader of step %d: first sample %lld ms after joining\n",
                which.second == Subscriber::kRviz ? "RViz2-style" : "echo-style", which.first,
                static_cast<long long>(std::chrono::duration_cast<std::chrono::milliseconds>(after).count()));
    EXPECT_LT(after, bound) << "step " << which.first << " arrived "
                            << std::chrono::duration_cast<std::chrono::milliseconds>(after).count()
                            << " ms after joining";
    // Issue-time stamps: every layer at the present (the frame's 2.0 s), the offset in the frame id
    // and each point's t field.
    EXPECT_NEAR(seen.stamp, 2.0, 1e-6);
    EXPECT_EQ(seen.frame_id, which.first == 0 ? "occ4d_ego" : "occ4d_ego_plus_500ms");
    EXPECT_GT(seen.width, 0u);
    width[which.first] = seen.width;
    EXPECT_NEAR(seen.first_t, 2.0 + 0.5 * which.first, 1e-5);
  }
  // The future grid likewise: stamped at the present, its offset in the frame id, its own time in
  // info.map_load_time.
  ASSERT_TRUE(testing::takeUntil<Grid>(
      grid_future,
      [&](const Grid& m) {
        EXPECT_STREQ(m.header.frame_id, "occ4d_ego_plus_500ms");
        EXPECT_NEAR(testing::secondsOf(m.header.stamp.sec, m.header.stamp.nanosec), 2.0, 1e-6);
        EXPECT_NEAR(testing::secondsOf(m.info.map_load_time.sec, m.info.map_load_time.nanosec), 2.5, 1e-6);
        return true;
      },
      bound))
      << "late RViz2-style reader of rt/occ4d/grid_future got nothing";
  // TF: occ4d_world -> occ4d_ego at the present, the frame's pose.
  ASSERT_TRUE(testing::takeUntil<Tf>(
      tf,
      [&](const Tf& m) {
        EXPECT_EQ(m.transforms._length, 1u);
        if (m.transforms._length != 1) return true;
        const auto& t = m.transforms._buffer[0];
        EXPECT_STREQ(t.header.frame_id, "occ4d_world");
        EXPECT_STREQ(t.child_frame_id, "occ4d_ego");
        EXPECT_NEAR(testing::secondsOf(t.header.stamp.sec, t.header.stamp.nanosec), 2.0, 1e-6);
        EXPECT_NEAR(t.transform.translation.x, 5.0, 1e-9);
        EXPECT_NEAR(t.transform.translation.y, 0.0, 1e-9);
        EXPECT_NEAR(t.transform.rotation.z, std::sin(kYaw / 2), 1e-9);
        EXPECT_NEAR(t.transform.rotation.w, std::cos(kYaw / 2), 1e-9);
        return true;
      },
      bound))
      << "no TF on rt/tf";
  // tf_static: the future step's frame is the ego frame (identity), named with its offset.
  ASSERT_TRUE(testing::takeUntil<Tf>(
      tf_static,
      [&](const Tf& m) {
        EXPECT_EQ(m.transforms._length, 1u);
        if (m.transforms._length != 1) return true;
        const auto& t = m.transforms._buffer[0];
        EXPECT_STREQ(t.header.frame_id, "occ4d_ego");
        EXPECT_STREQ(t.child_frame_id, "occ4d_ego_plus_500ms");
        EXPECT_EQ(t.transform.translation.x, 0.0);
        EXPECT_EQ(t.transform.rotation.w, 1.0);
        return true;
      },
      bound))
      << "no TF on rt/tf_static";

  // Only changed layers: wait until the resends for the late readers are over (2.5 periods with
  // nothing on the layer topics and rt/tf), then a second source adds to the now layer only. Its frames
  // follow the present (the present, the pose and TF stay as they are); stamped 1.5 s, its step 0
  // goes to the past layer (not published) and its step 1 to the now layer: the car again and a
  // row of 16 more voxels.
  const auto quiet_deadline = std::chrono::steady_clock::now() + 60s;
  while (std::chrono::steady_clock::now() < quiet_deadline) {
    int got = 0;
    for (auto& [which, r] : layer) got += testing::countFor<Cloud>(r, 100ms);
    got += testing::countFor<Tf>(tf, 100ms);
    got += testing::countFor<Grid>(grid_future, 100ms);
    got += testing::countFor<Cloud>(layer[{0, Subscriber::kRviz}], 2500ms);
    if (got == 0) break;
  }
  const ForecastFrame car = testing::carFrame("ros2-late", 2.0, 5.0, kYaw);
  ForecastFrame follower = testing::carFrame("ros2-follower", 1.5, 5.0, kYaw);
  follower.steps[0].occupancy.voxels.clear();
  follower.steps[1].occupancy.voxels = car.steps[0].occupancy.voxels;
  for (int i = 0; i < 16; ++i) {
    VoxelReport v = car.steps[0].occupancy.voxels[0];
    v.index = follower.grid.linearIndex(Eigen::Vector3i(5 + i, 5, 10));
    follower.steps[1].occupancy.voxels.push_back(v);
  }
  client::FramePublisher pub2(o);
  ASSERT_TRUE(pub2.waitForServer(20s));
  pub2.publish(follower);
  ASSERT_TRUE(testing::takeUntil<Cloud>(
      layer[{0, Subscriber::kRviz}], [&](const Cloud& m) { return m.width > width[0]; }, 60s))
      << "the changed now layer was not republished\n"
      << server.output();
  // Three periods: the +0.5 s layer, unchanged, is not sent again; nor is TF (the present did not move).
  const auto window = std::chrono::milliseconds(int(3000 / rate_hz));
  EXPECT_EQ(testing::countFor<Cloud>(layer[{1, Subscriber::kRviz}], window), 0)
      << "unchanged layer republished";
  EXPECT_EQ(testing::countFor<Cloud>(layer[{1, Subscriber::kEcho}], 1ms), 0) << "unchanged layer republished";
  EXPECT_EQ(testing::countFor<Grid>(grid_future, 1ms), 0) << "unchanged future grid republished";
  EXPECT_EQ(testing::countFor<Tf>(tf, 1ms), 0) << "TF republished although the present did not move";
  dds_delete(p);
}

}  // namespace
}  // namespace occ4d
