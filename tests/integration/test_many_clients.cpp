// 128 client PROCESSES at once (the occ4d CLI, as a user starts it) against one occ4d-server:
// every one finds the server and gets its own correct answers, none crossed. Short: one request
// each. (Before: 78 of 128 long-lived clients never found the server within 60 s.)

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "process.hpp"
#include "test_domains.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {
constexpr int kDomainManyProcesses = occ4d::testing::domains::kManyProcesses;
}

TEST(ManyClients, OneHundredTwentyEightClientProcessesAllGetTheirOwnAnswers) {
  ChildProcess server(
      {OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainManyProcesses), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  client::Options o;
  o.domain_id = kDomainManyProcesses;
  o.timeout = 30000ms;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(30s));
  client::Client c(o);
  const scene::BoxScene scene = scene::BoxScene::demo();
  pub.publish(scene.forecast(0.0, 6, 0.5, GridSpec::coarse(), "oracle", 0));
  for (auto deadline = std::chrono::steady_clock::now() + 30s; c.status().frames_fused < 1;) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(20ms);
  }
  // The parked truck occupies x in [-19, -11], y in [-6.25, -3.75]; each client's 7 bits choose
  // inside / outside per probe, so a crossed answer shows as a wrong state or point.
  constexpr int kClients = 128, kBits = 7;
  auto point = [](int client, int bit) {
    const bool inside = (client >> bit) & 1;
    return Eigen::Vector3d(-18.5 + 1.0 * bit, inside ? -5.0 : 5.5, -1.0);
  };
  std::vector<std::unique_ptr<ChildProcess>> clients;
  for (int i = 0; i < kClients; ++i) {
    std::vector<std::string> argv = {
        OCC4D_CLI_EXE,  "--json", "--domain", std::to_string(kDomainManyProcesses),
        "--timeout-ms", "240000", "query"};
    for (int b = 0; b < kBits; ++b)
      for (int a = 0; a < 3; ++a) argv.push_back(std::to_string(point(i, b)[a]));
    clients.push_back(std::make_unique<ChildProcess>(argv));
  }
  int answered = 0, crossed = 0;
  for (int i = 0; i < kClients; ++i) {
    const int rc = clients[size_t(i)]->wait(300s);
    if (rc != 0) {
      ADD_FAILURE() << "client " << i << " exit " << rc << ": " << clients[size_t(i)]->output();
      continue;
    }
    const auto j = nlohmann::json::parse(clients[size_t(i)]->output(), nullptr, false);
    if (j.is_discarded() || j.size() != size_t(kBits)) {
      ADD_FAILURE() << "client " << i << " printed: " << clients[size_t(i)]->output();
      continue;
    }
    ++answered;
    bool mine = true;
    for (int b = 0; b < kBits; ++b) {
      const bool inside = (i >> b) & 1;
      const auto& e = j[size_t(b)];
      mine = mine && std::abs(e["point"][0].get<double>() - point(i, b).x()) < 1e-9 &&
             std::abs(e["point"][1].get<double>() - point(i, b).y()) < 1e-9 &&
             e["state"] == (inside ? "occupied" : "free");
    }
    crossed += !mine;
  }
  // The server's warnings say why a reply did not go out (e.g. a client reader that never matched).
  EXPECT_EQ(answered, kClients) << "server log:\n" << server.outputSoFar();
  EXPECT_EQ(crossed, 0);
  EXPECT_GE(c.status().queries_served, uint64_t(kClients));
}
