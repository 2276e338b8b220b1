// occ4d beyond one host: server, world model and clients on separate network-namespace hosts
// (veth pairs on a bridge), configured by tests/netns/cyclonedds-netns.xml. The link of the
// server's host is cut and restored: answers resume, nothing restarted. A hot standby on a
// second host takes over answering within 1 s of the primary's kill -9, and no request is
// answered twice, while a third host sends forged heartbeats all along.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "../integration/test_domains.hpp"
#include "netns_hosts.hpp"
#include "probe_log.hpp"
#include "process.hpp"

using occ4d::testing::ChildProcess;
using occ4d::testing::NetnsHosts;
using occ4d::testing::ProbeLog;
using namespace std::chrono_literals;

namespace {

constexpr int kDomainLinkCut = occ4d::testing::domains::kNetnsLinkCut;
constexpr int kDomainStandby = occ4d::testing::domains::kNetnsStandby;

int64_t nowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

class NetnsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const occ4d::Status here = NetnsHosts::available();
    ASSERT_TRUE(here.ok()) << here.message;
    // Every process below takes occ4d's multi-host Cyclone configuration from the environment.
    setenv("CYCLONEDDS_URI", "file://" OCC4D_NETNS_CYCLONE_XML, 1);
  }
  void TearDown() override { unsetenv("CYCLONEDDS_URI"); }

  static std::vector<std::string> server(int domain, std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {OCC4D_SERVER_EXE,
                                     "--domain",
                                     std::to_string(domain),
                                     "--log-level",
                                     "info",
                                     "--set",
                                     "forecaster=none",
                                     "--set",
                                     "map.resolution=0.5",
                                     "--set",
                                     "status_log_period_s=0"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return argv;
  }
  static std::vector<std::string> probe(int domain, double seconds) {
    return {OCC4D_PROBE_EXE,        "--domain", std::to_string(domain), "--period-ms", "20", "--duration-s",
            std::to_string(seconds)};
  }
  /// Runs a program to its end inside a host; returns its output (fails the test on a bad exit).
  static std::string runOn(const NetnsHosts& hosts, int host, const std::vector<std::string>& argv,
                           std::chrono::seconds timeout = 60s) {
    ChildProcess p(hosts.on(host, argv));
    const int rc = p.wait(timeout);
    EXPECT_EQ(rc, 0) << argv[0] << " on host " << host << ":\n" << p.output();
    return p.output();
  }
};

}  // namespace

TEST_F(NetnsTest, ServerAndClientsOnThreeHostsLinkCutAndRestoredAnswersResume) {
  NetnsHosts hosts(3);
  ChildProcess srv(hosts.on(1, server(kDomainLinkCut)));
  ASSERT_TRUE(srv.waitForOutput("ready on domain", 60s)) << srv.output();
  // The world model on host 3 publishes frames; a client on host 2 sees them fused.
  runOn(hosts, 3,
        {OCC4D_SCENE_EXE, "--domain", std::to_string(kDomainLinkCut), "--frames", "3", "--rate", "0"});
  const auto status = nlohmann::json::parse(runOn(
      hosts, 2,
      {OCC4D_CLI_EXE, "--json", "--domain", std::to_string(kDomainLinkCut), "status", "--wait-fused", "3"}));
  EXPECT_EQ(status["frames_fused"].get<uint64_t>(), 3u) << status.dump();

  ChildProcess pr(hosts.on(2, probe(kDomainLinkCut, 14)));
  ASSERT_TRUE(pr.waitForOutput("ready", 60s)) << pr.output();
  std::this_thread::sleep_for(3s);
  const int64_t cut_us = nowUs();
  hosts.cut(1);
  std::this_thread::sleep_for(4s);
  const int64_t restore_us = nowUs();
  hosts.restore(1);
  ASSERT_EQ(pr.wait(60s), 0) << pr.output();
  const ProbeLog log = ProbeLog::parse(pr.output());

  const size_t before = log.arrivalsBetween(0, cut_us);
  const size_t during = log.arrivalsBetween(cut_us + 300000, restore_us);
  const size_t after = log.arrivalsBetween(restore_us, INT64_MAX);
  std::cout << "replies before the cut " << before << ", while cut " << during << ", after restoring "
            << after << "; requests sent " << log.sent_us.size() << ", answered " << log.replies_us.size()
            << "\n";
  EXPECT_GT(before, 50u);
  EXPECT_EQ(during, 0u) << "replies arrived through a cut link: the cut did not cut";
  EXPECT_GT(after, 50u) << "answers did not resume after the link came back";
  // Requests sent while the link was down are delivered (reliably) once it is back and answered,
  // if they are younger than their 2 s lifespan by then (older ones expire: their callers gave up).
  // Retransmission after the link returns takes up to about a second here, so the requests of the
  // cut's last half second must all be answered.
  size_t recent = 0, recent_answered = 0;
  for (const auto& [seq, t] : log.sent_us)
    if (t > restore_us - 500000 && t < restore_us) {
      ++recent;
      recent_answered += log.replies_us.count(seq);
    }
  EXPECT_GT(recent, 0u);
  EXPECT_EQ(recent_answered, recent) << "requests sent in the last 0.5 s of the cut were lost";
  EXPECT_EQ(log.answeredTwice(), 0u);
  // The server was not restarted: still the same process, still serving other hosts.
  const auto after_status = nlohmann::json::parse(
      runOn(hosts, 3, {OCC4D_CLI_EXE, "--json", "--domain", std::to_string(kDomainLinkCut), "status"}));
  EXPECT_EQ(after_status["frames_fused"].get<uint64_t>(), 3u);
  EXPECT_GE(after_status["uptime_s"].get<double>(), 7.0) << "the server must not have restarted";
  srv.signal(SIGINT);
  EXPECT_EQ(srv.wait(30s), 0) << srv.output();
}

TEST_F(NetnsTest, HotStandbyOnAnotherHostTakesOverWithinOneSecondAndNoRequestIsAnsweredTwice) {
  NetnsHosts hosts(3);
  const std::string domain = std::to_string(kDomainStandby);
  const std::string members = "failover.members=primary=2,standby=1";
  ChildProcess primary(
      hosts.on(1, server(kDomainStandby, {"--set", members, "--set", "failover.id=primary"})));
  ASSERT_TRUE(primary.waitForOutput("failover: active", 60s)) << primary.output();
  ChildProcess standby(
      hosts.on(2, server(kDomainStandby, {"--set", members, "--set", "failover.id=standby"})));
  ASSERT_TRUE(standby.waitForOutput("failover: standing by", 60s)) << standby.output();

  // Both fuse the world model's frames (host 3): the standby is hot.
  runOn(hosts, 3, {OCC4D_SCENE_EXE, "--domain", domain, "--frames", "4", "--rate", "0"});
  const std::vector<std::string> query = {OCC4D_CLI_EXE, "--json", "--domain", domain, "query", "40",
                                          "0",           "-1",     "52",       "0",    "-1",    "57",
                                          "0",           "-1",     "--t",      "1.5"};
  runOn(hosts, 3, {OCC4D_CLI_EXE, "--json", "--domain", domain, "status", "--wait-fused", "4"});
  const auto answer_before = nlohmann::json::parse(runOn(hosts, 3, query));

  // A third peer (host 3) sends heartbeats of a misconfigured or hostile member all along (issue
  // 30 F1-F3): an unlisted id of top priority claiming to answer, the primary's id replayed with
  // priority 0, the standby's id with top priority. None of them may silence the primary, make
  // the standby answer beside it, or hold the takeover back.
  ChildProcess forger(hosts.on(3, {OCC4D_PROBE_EXE, "--domain", domain, "--forge-heartbeat",
                                   "intruder,2147483647,1", "--forge-heartbeat", "primary,0,0",
                                   "--forge-heartbeat", "standby,2147483647,0", "--duration-s", "120"}));
  ASSERT_TRUE(forger.waitForOutput("ready", 60s)) << forger.output();
  ASSERT_TRUE(standby.waitForOutput("failover: ignored", 30s))
      << "the forged heartbeats must reach the standby\n"
      << standby.output();
  ASSERT_TRUE(primary.waitForOutput("failover: ignored", 30s)) << primary.output();

  ChildProcess pr(hosts.on(3, probe(kDomainStandby, 8)));
  ASSERT_TRUE(pr.waitForOutput("ready", 60s)) << pr.output();
  std::this_thread::sleep_for(3s);
  primary.signal(SIGKILL);
  const int64_t kill_us = nowUs();
  EXPECT_EQ(primary.wait(10s), -SIGKILL);
  ASSERT_EQ(pr.wait(60s), 0) << pr.output();
  const ProbeLog log = ProbeLog::parse(pr.output());

  // The first answer to a request sent after the kill: that is the standby answering.
  int64_t first_after_kill = INT64_MAX;
  size_t lost = 0;
  for (const auto& [seq, t] : log.sent_us) {
    if (t <= kill_us) continue;
    auto it = log.replies_us.find(seq);
    if (it == log.replies_us.end()) {
      ++lost;
      continue;
    }
    first_after_kill = std::min(first_after_kill, it->second.front());
  }
  ASSERT_NE(first_after_kill, INT64_MAX) << "the standby never answered:\n" << standby.output();
  const double takeover_ms = double(first_after_kill - kill_us) / 1000.0;
  std::cout << "standby answered " << takeover_ms << " ms after the primary's kill -9; " << lost
            << " requests sent in between went unanswered; " << log.replies_us.size() << " of "
            << log.sent_us.size() << " answered\n";
  EXPECT_LT(takeover_ms, 1000.0) << standby.output();
  EXPECT_EQ(log.answeredTwice(), 0u) << "a request was answered twice";
  EXPECT_GT(log.arrivalsBetween(0, kill_us), 50u) << "the primary answered before its death";
  EXPECT_GT(log.arrivalsBetween(first_after_kill, INT64_MAX), 50u) << "the standby kept answering";
  EXPECT_TRUE(standby.waitForOutput("taking over answering", 10s)) << standby.output();
  // The standby answers from the same map the primary had.
  EXPECT_EQ(nlohmann::json::parse(runOn(hosts, 3, query)), answer_before);
  standby.signal(SIGINT);
  EXPECT_EQ(standby.wait(30s), 0) << standby.output();
}
