// DDS Security on: credentials from tools/security/make-credentials.sh, occ4d-server with its
// security.* keys, every other program with a Cyclone configuration naming its identity. The
// world-model identity alone may publish frames; the client identity queries; a participant
// without credentials reads nothing (no frames, no replies) and injects nothing. The ROS 2 output
// works with Security on: a reader with the ros2 identity gets the server's PointCloud2 layers.

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "../integration/test_domains.hpp"
#include "occ4d/ros2/point_cloud.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "sensor_msgs/msg/PointCloud2.h"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr int kDomain = occ4d::testing::domains::kSecurity;
const std::string kDomainText = std::to_string(kDomain);

class SecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char tmpl[] = "/tmp/occ4d-security-test-XXXXXX";
    dir_ = mkdtemp(tmpl);
    const std::string cmd =
        std::string(OCC4D_MAKE_CREDENTIALS) + " " + dir_ + " --days 2 > " + dir_ + "/make.log 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "make-credentials.sh failed; see " << dir_ << "/make.log";
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  /// argv run as `identity` (its Cyclone security configuration), or with no credentials at all.
  static std::vector<std::string> as(const std::string& identity, std::vector<std::string> argv) {
    std::vector<std::string> full = {"/usr/bin/env"};
    if (identity.empty())
      full.insert(full.end(), {"-u", "CYCLONEDDS_URI"});
    else
      full.push_back("CYCLONEDDS_URI=file://" + dir_ + "/cyclonedds-loopback.xml,file://" + dir_ +
                     "/security-" + identity + ".xml");
    full.insert(full.end(), argv.begin(), argv.end());
    return full;
  }
  static std::string run(const std::vector<std::string>& argv, int* rc, std::chrono::seconds timeout = 60s) {
    ChildProcess p(argv);
    *rc = p.wait(timeout);
    return p.output();
  }
  static nlohmann::json status(const std::string& identity, const std::vector<std::string>& extra = {},
                               const std::string& domain = kDomainText) {
    std::vector<std::string> argv = {OCC4D_CLI_EXE,  "--json", "--domain", domain,
                                     "--timeout-ms", "15000",  "status"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    int rc = 0;
    const std::string out = run(as(identity, argv), &rc);
    EXPECT_EQ(rc, 0) << out;
    return rc == 0 ? nlohmann::json::parse(out) : nlohmann::json();
  }
  static std::string dir_;
};
std::string SecurityTest::dir_;

}  // namespace

TEST_F(SecurityTest, OnlyTheWorldModelPublishesFramesAndOutsidersReadAndInjectNothing) {
  ChildProcess server({OCC4D_SERVER_EXE, "--config", dir_ + "/server.yaml", "--domain", kDomainText,
                       "--log-level", "info", "--set", "forecaster=none", "--set", "map.resolution=0.5"});
  ASSERT_TRUE(server.waitForOutput("ready on domain", 60s)) << server.output();

  // An outsider listening for frames while the world model publishes them.
  ChildProcess sniffer(
      as("", {OCC4D_PROBE_EXE, "--domain", kDomainText, "--sniff-frames", "--duration-s", "25"}));
  ASSERT_TRUE(sniffer.waitForOutput("ready", 120s)) << sniffer.output();

  // The world-model identity publishes frames; the client identity sees them fused.
  int rc = 0;
  std::string out =
      run(as("world-model", {OCC4D_SCENE_EXE, "--domain", kDomainText, "--frames", "3", "--rate", "4"}), &rc);
  ASSERT_EQ(rc, 0) << "the world model could not publish:\n" << out << "\n" << server.output();
  nlohmann::json st = status("client", {"--wait-fused", "3"});
  ASSERT_EQ(st["frames_fused"].get<uint64_t>(), 3u) << st.dump();

  // The client identity queries (and is answered).
  out = run(as("client", {OCC4D_CLI_EXE, "--json", "--domain", kDomainText, "--timeout-ms", "15000", "query",
                          "40", "0", "-1", "--t", "0"}),
            &rc);
  EXPECT_EQ(rc, 0) << out;

  // An outsider without credentials: no server is found, so nothing is read or answered ...
  out = run(as("", {OCC4D_CLI_EXE, "--domain", kDomainText, "--timeout-ms", "3000", "status"}), &rc);
  EXPECT_NE(rc, 0) << "a participant without credentials was answered:\n" << out;
  out = run(as("", {OCC4D_PROBE_EXE, "--domain", kDomainText, "--wait-server-s", "4", "--duration-s", "1"}),
            &rc);
  EXPECT_NE(rc, 0) << "a participant without credentials matched the server's request reader:\n" << out;
  EXPECT_EQ(out.find("\nR "), std::string::npos) << out;
  // ... and frames it publishes are never fused.
  out =
      run(as("", {OCC4D_SCENE_EXE, "--domain", kDomainText, "--frames", "2", "--start", "5", "--rate", "0"}),
          &rc);
  EXPECT_NE(rc, 0) << "an outsider's frames found the server:\n" << out;
  // The client identity may query but not publish frames.
  out = run(as("client",
               {OCC4D_SCENE_EXE, "--domain", kDomainText, "--frames", "2", "--start", "5", "--rate", "0"}),
            &rc);
  EXPECT_NE(rc, 0) << "the client identity published frames:\n" << out;
  std::this_thread::sleep_for(2s);
  st = status("client");
  EXPECT_EQ(st["frames_fused"].get<uint64_t>(), 3u)
      << "frames from other identities were fused: " << st.dump();
  EXPECT_EQ(st["newest_stamp"].get<double>(), 1.0) << st.dump();

  // The outsider read none of the world model's frames.
  ASSERT_EQ(sniffer.wait(60s), 0) << sniffer.output();
  EXPECT_NE(sniffer.output().find("frames 0"), std::string::npos) << sniffer.output();
  // The same sniffer with the server's identity does read frames: the check above holds for the
  // lack of credentials, not for a broken sniffer.
  ChildProcess insider(
      as("server", {OCC4D_PROBE_EXE, "--domain", kDomainText, "--sniff-frames", "--duration-s", "12"}));
  ASSERT_TRUE(insider.waitForOutput("ready", 120s)) << insider.output();
  std::this_thread::sleep_for(3s);  // discovery and the security handshake
  out = run(as("world-model",
               {OCC4D_SCENE_EXE, "--domain", kDomainText, "--frames", "2", "--start", "5", "--rate", "4"}),
            &rc);
  EXPECT_EQ(rc, 0) << out;
  ASSERT_EQ(insider.wait(60s), 0) << insider.output();
  // At least one of the two: the scene waits for the server's reader only, so its first frame may
  // go out before the secure handshake with this second reader is through.
  EXPECT_TRUE(insider.output().find("frames 1") != std::string::npos ||
              insider.output().find("frames 2") != std::string::npos)
      << insider.output();
  EXPECT_EQ(status("client", {"--wait-fused", "5"})["frames_fused"].get<uint64_t>(), 5u);
  server.signal(SIGINT);
  EXPECT_EQ(server.wait(30s), 0) << server.output();
}

TEST_F(SecurityTest, SecurityEnabledWithoutItsFilesIsAConfigError) {
  int rc = 0;
  const std::string out =
      run({OCC4D_SERVER_EXE, "--domain", kDomainText, "--set", "security.enabled=true"}, &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("security.enabled needs security.identity_ca"), std::string::npos) << out;
}

// Issue 30: with Security on, the ROS 2 output never worked ("cannot create topic
// rt/occ4d/layer_N: Not Allowed By Security" for every layer, every frame): the server's grant
// lacked the rt/ topics. Now the server publishes rt/occ4d/layer_* and the ros2 identity (a ROS 2
// node) subscribes them; the governance's rule covers every topic. A secured reader with the
// ros2 identity gets a cloud of the world model's frames. The server is a failover group member
// too (Security, ROS 2 output and failover together): heartbeats forged by the client identity
// are refused at the writer, an outsider's never match; the positive control is that the same
// forger with the server identity does reach the member (its heartbeats logged as ignored), and
// the member keeps answering.
TEST_F(SecurityTest, Ros2LayersArriveAndOnlyServerIdentitiesReachTheFailoverGroup) {
  const int domain = occ4d::testing::domains::kSecurityRos2;
  const std::string domain_text = std::to_string(domain);
  ChildProcess server({OCC4D_SERVER_EXE, "--config", dir_ + "/server.yaml", "--domain", domain_text,
                       "--log-level", "info", "--set", "forecaster=none", "--set", "ros2.enabled=true",
                       "--set", "ros2.layers=2", "--set", "failover.members=a=1", "--set", "failover.id=a"});
  ASSERT_TRUE(server.waitForOutput("ROS 2: layers", 60s)) << server.output();
  ASSERT_TRUE(server.waitForOutput("failover: active", 60s)) << server.output();

  const occ4d::transport::SecurityFiles files{dir_ + "/identity_ca.pem", dir_ + "/ros2.pem",
                                              dir_ + "/ros2_key.pem",    dir_ + "/permissions_ca.pem",
                                              dir_ + "/governance.p7s",  dir_ + "/permissions_ros2.p7s"};
  dds_qos_t* pq = occ4d::transport::makeSecureParticipantQos(files);
  const occ4d::StatusOr<dds_entity_t> joined = occ4d::transport::joinDomain(domain, true, pq);
  dds_delete_qos(pq);
  ASSERT_TRUE(joined.ok()) << joined.status().message;
  const dds_entity_t participant = *joined;
  const dds_entity_t topic = dds_create_topic(participant, &sensor_msgs_msg_dds__PointCloud2__desc,
                                              occ4d::ros2::layerTopic(0).c_str(), nullptr, nullptr);
  ASSERT_GT(topic, 0) << "the ros2 identity may not read " << occ4d::ros2::layerTopic(0) << ": "
                      << dds_strretcode(topic);
  dds_qos_t* rq = dds_create_qos();
  dds_qset_reliability(rq, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(rq, DDS_HISTORY_KEEP_LAST, 1);
  const dds_entity_t reader = dds_create_reader(participant, topic, rq, nullptr);
  dds_delete_qos(rq);
  ASSERT_GT(reader, 0) << dds_strretcode(reader);
  // The server's layer writer matched (after the security handshake), so the frames below reach it.
  bool matched = false;
  for (auto deadline = std::chrono::steady_clock::now() + 60s;
       !matched && std::chrono::steady_clock::now() < deadline;) {
    dds_subscription_matched_status_t st{};
    matched = dds_get_subscription_matched_status(reader, &st) == DDS_RETCODE_OK && st.current_count > 0;
    if (!matched) std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(matched) << "no layer writer of the server matched the ros2 identity's reader\n"
                       << server.outputSoFar();

  int rc = 0;
  const std::string out =
      run(as("world-model", {OCC4D_SCENE_EXE, "--domain", domain_text, "--frames", "3", "--rate", "4"}), &rc);
  ASSERT_EQ(rc, 0) << "the world model could not publish:\n" << out << "\n" << server.outputSoFar();
  uint32_t width = 0;
  std::string frame_id;
  for (auto deadline = std::chrono::steady_clock::now() + 60s;
       width == 0 && std::chrono::steady_clock::now() < deadline;) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const int n = dds_take(reader, samples, info, 1, 1);
    if (n > 0) {
      if (info[0].valid_data) {
        const auto* m = static_cast<const sensor_msgs_msg_dds__PointCloud2_*>(samples[0]);
        width = m->width;
        frame_id = m->header.frame_id;
      }
      dds_return_loan(reader, samples, n);
    } else {
      std::this_thread::sleep_for(20ms);
    }
  }
  EXPECT_GT(width, 0u) << "no PointCloud2 with points on " << occ4d::ros2::layerTopic(0) << "\n"
                       << server.outputSoFar();
  EXPECT_EQ(frame_id, "occ4d_ego");
  dds_delete(participant);

  const auto forge = [&](const std::string& identity, const std::string& wait_s) {
    return as(identity,
              {OCC4D_PROBE_EXE, "--domain", domain_text, "--forge-heartbeat", "intruder,2147483647,1",
               "--forge-heartbeat", "a,2147483647,1", "--duration-s", "3", "--wait-server-s", wait_s});
  };
  std::string forged = run(forge("client", "10"), &rc);
  EXPECT_EQ(rc, 3) << "the client identity wrote heartbeats:\n" << forged;
  EXPECT_NE(forged.find("refused: Not Allowed By Security"), std::string::npos) << forged;
  forged = run(forge("", "8"), &rc);
  EXPECT_EQ(rc, 1) << "an outsider's heartbeat writer matched the member:\n" << forged;
  EXPECT_EQ(server.outputSoFar().find("failover: ignored"), std::string::npos) << server.output();
  forged = run(forge("server", "60"), &rc);
  EXPECT_EQ(rc, 0) << forged;
  EXPECT_TRUE(server.waitForOutput("failover: ignored", 30s)) << "positive control\n" << server.output();
  EXPECT_EQ(status("client", {}, domain_text)["frames_fused"].get<uint64_t>(), 3u)
      << "the member must still answer";
  EXPECT_EQ(server.outputSoFar().find("standing by"), std::string::npos) << server.output();
  server.signal(SIGINT);
  EXPECT_EQ(server.wait(30s), 0) << server.output();
  EXPECT_EQ(server.output().find("Not Allowed By Security"), std::string::npos) << server.output();
}
