// Unknown space end to end: a masked observation goes over DDS to a real occ4d-server process
// with its default configuration (0.2 m map, kinematic forecaster); the server's forecast keeps
// the observation's mask, so a voxel the sensor did not observe answers unknown now and in the
// forecast layers, an observed empty one free, a reported one occupied - asked through the C++
// client and through the `occ4d` command line.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <thread>

#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "process.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

constexpr int kDomainMask = occ4d::testing::domains::kUnknownMask;

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 5000ms;
  o.connect_timeout = 20000ms;
  return o;
}

void setBit(std::vector<uint8_t>& mask, uint32_t i) {
  mask[i >> 3] = uint8_t(mask[i >> 3] | (1u << (i & 7u)));
}

// The ego at x = 100 (world); a car 12 m ahead; the sensor saw the road and air in front of the
// car (x < 11 m, ego frame) and nothing behind it.
const Eigen::Vector3d kEgo(100.0, 0.0, 0.0);
const Eigen::Vector3f kCar(12.1f, 0.1f, -1.1f);
const Eigen::Vector3f kInFront(6.1f, 0.1f, -1.1f);
const Eigen::Vector3f kBehind(18.1f, 0.1f, -1.1f);

ObservedFrame maskedObservation(double stamp) {
  ObservedFrame f;
  f.stamp = stamp;
  f.T_world_ego.translation() = kEgo;
  f.grid = GridSpec::coarse();
  f.occupancy.free_probability = 0.1f;
  for (float dx : {0.0f, 0.512f})
    for (float dy : {0.0f, 0.512f})
      f.occupancy.voxels.push_back(
          {*f.grid.indexOf(kCar + Eigen::Vector3f(dx, dy, 0)), 4, 0.95f, Eigen::Vector3f::Zero()});
  std::sort(f.occupancy.voxels.begin(), f.occupancy.voxels.end(),
            [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
  f.occupancy.observed_mask.assign(size_t((f.grid.numVoxels() + 7) / 8), 0);
  for (int x = 0; x < f.grid.dims.x(); ++x)
    for (int y = 0; y < f.grid.dims.y(); ++y)
      for (int z = 0; z < f.grid.dims.z(); ++z)
        if (f.grid.centerOfCell({x, y, z}).x() < 11.0f)
          setBit(f.occupancy.observed_mask, f.grid.linearIndex({x, y, z}));
  return f;
}

Eigen::Vector3d world(const Eigen::Vector3f& p_ego) { return kEgo + p_ego.cast<double>(); }

}  // namespace

TEST(UnknownOverDds, MaskedObservationLeavesUnseenSpaceUnknownInTheServer) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainMask), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  client::FramePublisher pub(options(kDomainMask));
  ASSERT_TRUE(pub.waitForServer(20s));
  client::Client c(options(kDomainMask));

  // A mask of the wrong size is refused by the publisher, naming the fault; nothing is sent.
  ObservedFrame bad = maskedObservation(0.0);
  bad.occupancy.observed_mask.pop_back();
  try {
    pub.publish(bad, "lidar", 0);
    FAIL() << "a short mask was published";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::kBadRequest);
    EXPECT_NE(std::string(e.what()).find("observed_mask"), std::string::npos) << e.what();
  }

  pub.publish(maskedObservation(0.0), "lidar", 1);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().frames_fused < 1) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the observation's forecast was never fused\n"
                                                          << server.output();
    std::this_thread::sleep_for(20ms);
  }
  const client::ServerStatus st = c.status();
  EXPECT_EQ(st.frames_rejected, 0u);
  EXPECT_GE(st.layers.size(), 2u) << "the forecast has future layers";

  const std::vector<Eigen::Vector3d> points = {world(kCar), world(kInFront), world(kBehind)};
  for (double t : {0.0, 1.0}) {
    const auto a = c.occupancy(points, {t, true});
    EXPECT_EQ(a[0].state, client::State::kOccupied) << "reported car, t = +" << t;
    EXPECT_EQ(a[1].state, client::State::kFree) << "observed road in front, t = +" << t;
    EXPECT_EQ(a[2].state, client::State::kUnknown) << "never observed behind the car, t = +" << t;
  }

  // The same questions through the command line, as a user asks them.
  std::vector<std::string> argv = {OCC4D_CLI_EXE,  "--json", "--domain", std::to_string(kDomainMask),
                                   "--timeout-ms", "20000",  "query"};
  for (const auto& p : {world(kInFront), world(kBehind)})
    for (int i = 0; i < 3; ++i) argv.push_back(std::to_string(p[i]));
  ChildProcess cli(argv);
  ASSERT_EQ(cli.wait(60s), 0) << cli.output();
  const auto j = nlohmann::json::parse(cli.output());
  ASSERT_EQ(j.size(), 2u) << cli.output();
  EXPECT_EQ(j[0]["state"], "free") << cli.output();
  EXPECT_EQ(j[1]["state"], "unknown") << cli.output();
}
