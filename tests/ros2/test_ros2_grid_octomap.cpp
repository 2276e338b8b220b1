// issue 28 item 3: nav_msgs/OccupancyGrid (the present and ros2.grid_t) and octomap_msgs/Octomap
// (binary, with free space) per layer, read by a plain Cyclone subscriber built from proto/ros2;
// the Octomap payload decoded by liboctomap (OcTree::readBinaryData, as octomap_msgs'
// binaryMsgToMap does) and both compared, voxel by voxel, with what the server answers to
// occupancy queries at the same points.

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>
#include <sstream>

#include "../integration/test_domains.hpp"
#include "nav_msgs/msg/OccupancyGrid.h"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/transport/participant.hpp"
#include "octomap_msgs/msg/Octomap.h"
#include "process.hpp"
#include "ros2_test_util.hpp"

namespace occ4d {
namespace {
using namespace std::chrono_literals;
using testing::Subscriber;
using Grid = nav_msgs_msg_dds__OccupancyGrid_;
using Octomap = octomap_msgs_msg_dds__Octomap_;

struct GridSeen {
  std::string frame_id;
  double stamp = 0, valid = 0, origin_x = 0, origin_y = 0;
  float resolution = 0;
  uint32_t width = 0, height = 0;
  std::vector<int8_t> data;
};

struct OctomapSeen {
  std::string frame_id, id;
  double stamp = 0, resolution = 0;
  bool binary = false;
  std::string data;
};

// ros2.frame = ego (grids centred on the ego origin) or world (centred on the ego's position,
// here world (5, 0): the frame's box either way).
class Ros2GridOctomap : public ::testing::TestWithParam<std::string> {};

TEST_P(Ros2GridOctomap, GridAndOctomapAreWhatTheServerAnswers) {
  const bool world = GetParam() == "world";
  const int kDomain = world ? testing::domains::kRos2GridOctomapWorld : testing::domains::kRos2GridOctomap;
  const std::vector<std::string> args = {OCC4D_SERVER_EXE,
                                         "--domain",
                                         std::to_string(kDomain),
                                         "--log-level",
                                         "info",
                                         "--set",
                                         "ros2.enabled=true",
                                         "--set",
                                         "ros2.frame=" + GetParam(),
                                         "--set",
                                         "ros2.layers=2",
                                         "--set",
                                         "ros2.grid=true",
                                         "--set",
                                         "ros2.octomap=true",
                                         "--set",
                                         "ros2.grid_t=0.5",
                                         "--set",
                                         "ros2.grid_size_m=8",
                                         "--set",
                                         "ros2.grid_z_min=-2",
                                         "--set",
                                         "ros2.grid_z_max=2",
                                         "--set",
                                         "forecaster=none"};
  testing::ChildProcess server(args);
  ASSERT_TRUE(server.waitForOutput("ROS 2: layers", 60s)) << server.output();
  const StatusOr<dds_entity_t> joined = transport::joinDomain(kDomain, true);
  ASSERT_TRUE(joined.ok()) << joined.status().message;
  const dds_entity_t p = *joined;
  const dds_entity_t grids[2] = {
      testing::makeReader(p, &nav_msgs_msg_dds__OccupancyGrid__desc, "rt/occ4d/grid", Subscriber::kRviz),
      testing::makeReader(p, &nav_msgs_msg_dds__OccupancyGrid__desc, "rt/occ4d/grid_future",
                          Subscriber::kRviz)};
  const dds_entity_t octomaps[2] = {testing::makeReader(p, &octomap_msgs_msg_dds__Octomap__desc,
                                                        "rt/occ4d/octomap_0", Subscriber::kLatched),
                                    testing::makeReader(p, &octomap_msgs_msg_dds__Octomap__desc,
                                                        "rt/occ4d/octomap_1", Subscriber::kLatched)};

  client::Options o;
  o.domain_id = kDomain;
  o.timeout = 30s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  const ForecastFrame f = testing::carFrame("ros2-grid", 2.0, 5.0, 0.0);
  pub.publish(f);

  // The server's answers at every cell centre of the frame's grid (in the published frame), now
  // and at +0.5 s.
  client::Client c(o);
  std::vector<Eigen::Vector3d> centres;
  for (int z = 0; z < 20; ++z)
    for (int y = 0; y < 40; ++y)
      for (int x = 0; x < 40; ++x)
        centres.push_back((world ? f.T_world_ego : Eigen::Isometry3d::Identity()) *
                          f.grid.centerOfCell(Eigen::Vector3i(x, y, z)).cast<double>());

  for (int step : {0, 1}) {
    SCOPED_TRACE("step " + std::to_string(step));
    OctomapSeen om;
    ASSERT_TRUE(testing::takeUntil<Octomap>(
        octomaps[step],
        [&](const Octomap& m) {
          om = {m.header.frame_id,
                m.id,
                testing::secondsOf(m.header.stamp.sec, m.header.stamp.nanosec),
                m.resolution,
                m.binary,
                std::string(reinterpret_cast<const char*>(m.data._buffer), m.data._length)};
          return true;
        },
        60s))
        << "no Octomap\n"
        << server.output();
    GridSeen g;
    ASSERT_TRUE(testing::takeUntil<Grid>(
        grids[step],
        [&](const Grid& m) {
          g.frame_id = m.header.frame_id;
          g.stamp = testing::secondsOf(m.header.stamp.sec, m.header.stamp.nanosec);
          g.valid = testing::secondsOf(m.info.map_load_time.sec, m.info.map_load_time.nanosec);
          g.resolution = m.info.resolution;
          g.width = m.info.width;
          g.height = m.info.height;
          g.origin_x = m.info.origin.position.x;
          g.origin_y = m.info.origin.position.y;
          EXPECT_EQ(m.info.origin.orientation.w, 1.0);
          g.data.assign(m.data._buffer, m.data._buffer + m.data._length);
          return true;
        },
        60s))
        << "no OccupancyGrid\n"
        << server.output();

    client::QueryTime when;
    when.t = 0.5 * step;
    when.relative = true;
    when.points_in_ego = !world;
    const std::vector<client::OccupancyAnswer> answers = c.occupancy(centres, when);
    ASSERT_EQ(answers.size(), centres.size());
    size_t server_occupied = 0, server_free = 0;
    for (const auto& a : answers) {
      server_occupied += a.state == client::State::kOccupied;
      server_free += a.state == client::State::kFree;
    }
    EXPECT_EQ(server_occupied, 16u);  // the car
    EXPECT_EQ(server_free, centres.size() - 16);

    // Octomap: binary OcTree at the map's resolution, valid-time stamp, the ego frame.
    EXPECT_TRUE(om.binary);
    EXPECT_EQ(om.id, "OcTree");
    EXPECT_DOUBLE_EQ(om.resolution, 0.2);
    EXPECT_EQ(om.frame_id, world ? "occ4d_world" : "occ4d_ego");
    EXPECT_NEAR(om.stamp, 2.0 + 0.5 * step, 1e-6);
    ASSERT_FALSE(om.data.empty());
    octomap::OcTree tree(om.resolution);
    std::istringstream in(om.data);
    tree.readBinaryData(in);
    size_t tree_occupied = 0, tree_free = 0;
    for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it)
      (tree.isNodeOccupied(*it) ? tree_occupied : tree_free) +=
          size_t(std::lround(std::pow(it.getSize() / om.resolution, 3)));
    EXPECT_EQ(tree_occupied, server_occupied);
    EXPECT_EQ(tree_free, server_free);
    size_t disagree = 0;
    for (size_t i = 0; i < centres.size(); ++i) {
      const octomap::OcTreeNode* n = tree.search(centres[i].x(), centres[i].y(), centres[i].z());
      const client::State s = !n                       ? client::State::kUnknown
                              : tree.isNodeOccupied(n) ? client::State::kOccupied
                                                       : client::State::kFree;
      disagree += s != answers[i].state;
    }
    EXPECT_EQ(disagree, 0u) << "voxels where the decoded Octomap and the server's answer differ";

    // OccupancyGrid: 8 m x 8 m around the ego at 0.2 m (the frame's box); a column is occupied if the server
    // answers any of its voxels occupied, free if it answers any free.
    EXPECT_EQ(g.frame_id, world ? "occ4d_world" : "occ4d_ego");
    EXPECT_NEAR(g.stamp, 2.0 + 0.5 * step, 1e-6);
    EXPECT_NEAR(g.valid, 2.0 + 0.5 * step, 1e-6);
    EXPECT_FLOAT_EQ(g.resolution, 0.2f);
    ASSERT_EQ(g.width, 40u);
    ASSERT_EQ(g.height, 40u);
    EXPECT_NEAR(g.origin_x, world ? 1.0 : -4.0, 1e-9);
    EXPECT_NEAR(g.origin_y, -4.0, 1e-9);
    ASSERT_EQ(g.data.size(), 1600u);
    std::vector<int8_t> want(1600, -1);
    for (size_t i = 0; i < centres.size(); ++i) {
      const size_t cell = i % 1600;  // x fastest, then y: the same order as the grid's
      if (answers[i].state == client::State::kOccupied) want[cell] = 100;
      if (answers[i].state == client::State::kFree && want[cell] == -1) want[cell] = 0;
    }
    size_t occupied_cells = 0, wrong = 0;
    for (size_t k = 0; k < 1600; ++k) {
      occupied_cells += g.data[k] == 100;
      wrong += g.data[k] != want[k];
    }
    EXPECT_EQ(occupied_cells, 8u);  // the car's 4 x 2 columns
    EXPECT_EQ(wrong, 0u) << "grid cells that differ from the projection of the server's answers";
  }
  dds_delete(p);
}

INSTANTIATE_TEST_SUITE_P(Frames, Ros2GridOctomap, ::testing::Values("ego", "world"));

}  // namespace
}  // namespace occ4d
