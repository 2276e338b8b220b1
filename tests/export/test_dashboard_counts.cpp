// /metrics occ4d_layer_occupied_voxels and /stats.json of a running occ4d-server count occupied
// voxels (what the layer's PCD holds), for past layers too (issue 14, defect 4: layers older
// than the newest reported their stored voxels, which include voxels a later forecast freed).

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "process.hpp"
// After Eigen: <resolv.h> (pulled in by httplib) defines a macro `_res` that Eigen uses as a name.
#include <httplib.h>

#include "../integration/test_domains.hpp"

namespace occ4d {
namespace {
using namespace std::chrono_literals;
constexpr int kDomainDashboardCounts = occ4d::testing::domains::kDashboardCounts;

int freePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(s);
    return -1;
  }
  socklen_t len = sizeof(a);
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  close(s);
  return ntohs(a.sin_port);
}

ForecastFrame frame(double stamp, uint32_t steps, bool with_car) {
  ForecastFrame f;
  f.source_id = "counts";
  f.sequence = uint64_t(stamp * 2);
  f.stamp = stamp;
  f.grid.origin = {-4.f, -4.f, -2.f};
  f.grid.voxel_size = {0.2f, 0.2f, 0.2f};
  f.grid.dims = {40, 40, 20};
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    if (with_car)
      for (int x = 0; x < 5; ++x)
        for (int y = 0; y < 4; ++y) {
          VoxelReport v;
          v.index = f.grid.linearIndex({20 + x, 20 + y, 10});
          v.cls = 4;
          v.probability = 0.9f;
          s.occupancy.voxels.push_back(v);
        }
    f.steps.push_back(s);
  }
  return f;
}

long metricOf(const std::string& metrics, int64_t key) {
  std::smatch m;
  const std::regex re("occ4d_layer_occupied_voxels\\{key=\"" + std::to_string(key) + "\"\\} ([0-9]+)");
  return std::regex_search(metrics, m, re) ? std::stol(m[1]) : -1;
}

TEST(DashboardCounts, PastLayersCountOccupiedNotStoredVoxels) {
  const int port = freePort();
  ASSERT_GT(port, 0);
  testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainDashboardCounts),
                                "--log-level", "info", "--set", "forecaster=none", "--set",
                                "dashboard.enabled=true", "--set", "dashboard.port=" + std::to_string(port)});
  ASSERT_TRUE(server.waitForOutput("dashboard on", 60s)) << server.output();
  client::Options o;
  o.domain_id = kDomainDashboardCounts;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  // t = 0: the car (20 voxels) in layers 0, 1, 2. t = 0.5: layers 1 and 2 forecast empty, which
  // pulls the car's stored voxels of layer 1 below 0.5 (they stay stored). t = 1.0: layer 2 is
  // now the newest, so layer 1 is a past layer with 20 stored voxels and none occupied.
  pub.publish(frame(0.0, 3, true));
  pub.publish(frame(0.5, 2, false));
  pub.publish(frame(1.0, 1, true));
  client::Client c(o);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (c.status().frames_fused < 3) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << server.output();
    std::this_thread::sleep_for(50ms);
  }
  const auto st = c.status();
  uint64_t stored1 = 0;
  for (const auto& l : st.layers)
    if (l.key == 1) stored1 = l.voxels;
  ASSERT_EQ(stored1, 20u) << "the scenario needs stored but freed voxels in layer 1";
  const auto p = c.occupancy({{0.1, 0.1, 0.1}}, {0.5, false, false});  // a car voxel, layer 1
  ASSERT_NE(p[0].state, client::State::kOccupied);

  httplib::Client http("127.0.0.1", port);
  std::string metrics, stats;
  // The dashboard refreshes twice a second: wait until it shows the state after frame 3.
  while (std::chrono::steady_clock::now() < deadline) {
    auto m = http.Get("/metrics");
    auto s = http.Get("/stats.json");
    if (m && m->status == 200 && s && s->status == 200) {
      metrics = m->body;
      stats = s->body;
      if (metrics.find("occ4d_frames_fused_total 3\n") != std::string::npos && metricOf(metrics, 1) == 0)
        break;
    }
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(metricOf(metrics, 0), 20) << metrics;
  EXPECT_EQ(metricOf(metrics, 1), 0) << metrics;
  EXPECT_EQ(metricOf(metrics, 2), 20) << metrics;
  EXPECT_NE(stats.find("{\"key\":1,\"occupied_voxels\":0,"), std::string::npos) << stats;
}

}  // namespace
}  // namespace occ4d
