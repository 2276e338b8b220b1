// The failover group against peers that do not follow its rules (issue 30 F1-F3): real
// occ4d-server processes on loopback, forged heartbeats from a raw Cyclone writer of the failover
// topic, and occ4d-reply-probe counting every reply per request (duplicates included, which the
// client library would drop). Members are fixed by failover.members; a heartbeat from an id not
// in it, or with another priority, must change nothing; two processes with one id must not double
// the service. And the client library, answered twice for every request (two servers without a
// group), returns each call's own answer once.

#include <gtest/gtest.h>

#include <atomic>
#include <climits>
#include <map>
#include <sstream>
#include <thread>

#include "../netns/probe_log.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_failover.h"
#include "process.hpp"
#include "raw_dds.hpp"
#include "test_domains.hpp"

using namespace occ4d;
using namespace occ4d::testing;
using namespace std::chrono_literals;

namespace {

/// A peer that writes occ4d_failover_heartbeat samples of its choosing, from one writer (one DDS
/// GUID), every 20 ms on its own thread.
class HeartbeatForger {
 public:
  struct Beat {
    std::string id;
    int32_t priority;
    bool active;
  };
  explicit HeartbeatForger(int domain) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    if (!joined.ok()) throw std::runtime_error(joined.status().message);
    participant_ = *joined;
    const dds_entity_t topic = dds_create_topic(participant_, &occ4d_msgs_ServerHeartbeat_desc,
                                                "occ4d_failover_heartbeat", nullptr, nullptr);
    dds_qos_t* qos = dds_create_qos();
    dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
    writer_ = dds_create_writer(participant_, topic, qos, nullptr);
    dds_delete_qos(qos);
    if (topic < 0 || writer_ < 0) throw std::runtime_error("cannot create the heartbeat writer");
    thread_ = std::thread([this] { loop(); });
  }
  ~HeartbeatForger() {
    running_ = false;
    thread_.join();
    dds_delete(participant_);
  }
  HeartbeatForger(const HeartbeatForger&) = delete;
  HeartbeatForger& operator=(const HeartbeatForger&) = delete;

  /// What is sent from now on (nothing when empty).
  void set(std::vector<Beat> beats) {
    std::lock_guard lock(mutex_);
    beats_ = std::move(beats);
  }
  /// Whether `n` heartbeat readers (servers) matched the writer within `timeout`.
  bool matched(uint32_t n, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      dds_publication_matched_status_t st{};
      if (dds_get_publication_matched_status(writer_, &st) == DDS_RETCODE_OK && st.current_count >= n)
        return true;
      if (std::chrono::steady_clock::now() >= deadline) return false;
      std::this_thread::sleep_for(10ms);
    }
  }

 private:
  void loop() {
    uint64_t seq = 0;
    while (running_) {
      std::vector<Beat> beats;
      {
        std::lock_guard lock(mutex_);
        beats = beats_;
      }
      for (const Beat& b : beats) {
        occ4d_msgs_ServerHeartbeat hb{};
        hb.server_id = const_cast<char*>(b.id.c_str());
        hb.priority = b.priority;
        hb.active = b.active;
        hb.seq = ++seq;
        dds_write(writer_, &hb);
      }
      std::this_thread::sleep_for(20ms);
    }
  }

  dds_entity_t participant_ = 0, writer_ = 0;
  std::mutex mutex_;
  std::vector<Beat> beats_;
  std::atomic<bool> running_{true};
  std::thread thread_;
};

std::vector<std::string> member(int domain, const std::string& members, const std::string& id,
                                std::vector<std::string> extra = {}) {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE,
                                   "--domain",
                                   std::to_string(domain),
                                   "--log-level",
                                   "info",
                                   "--set",
                                   "forecaster=none",
                                   "--set",
                                   "failover.members=" + members,
                                   "--set",
                                   "failover.id=" + id};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

/// Runs the probe for `seconds` of requests every 20 ms, reading replies 5 s longer.
ProbeLog probe(int domain, int seconds) {
  ChildProcess p({OCC4D_PROBE_EXE, "--domain", std::to_string(domain), "--period-ms", "20", "--duration-s",
                  std::to_string(seconds), "--drain-s", "5", "--wait-server-s", "60"});
  const int rc = p.wait(std::chrono::seconds(seconds + 120));
  EXPECT_EQ(rc, 0) << p.output();
  ProbeLog log = ProbeLog::parse(p.output());
  EXPECT_GT(log.sent_us.size(), size_t(seconds) * 10) << p.output();
  return log;
}

}  // namespace

// F1: one heartbeat claiming priority INT_MAX and "active" made the active member stand down, and
// every request went unanswered while it was repeated. Heartbeats of an id outside
// failover.members, or of a member's id with another priority, are ignored: the active member
// answers every request while they arrive. Positive control: a heartbeat it does trust (member b,
// priority 2 as configured, active) makes it stand by, so the forger's heartbeats reach it.
TEST(Failover, ForgedActiveHeartbeatOfTopPriorityDoesNotSilenceTheActiveMember) {
  const int domain = domains::kFailoverForgedActive;
  ChildProcess a(member(domain, "a=1,b=2", "a"));
  ASSERT_TRUE(a.waitForOutput("failover: active", 60s)) << a.output();
  HeartbeatForger forger(domain);
  ASSERT_TRUE(forger.matched(1, 60s));
  forger.set({{"intruder", INT_MAX, true}, {"b", INT_MAX, true}, {"a", INT_MAX, true}});
  ASSERT_TRUE(a.waitForOutput("failover: ignored", 30s)) << a.output();
  // Counted by reason in the status reply (and /metrics): "intruder" is not a member, "a" and "b"
  // claim another priority than failover.members gives them.
  client::Options o;
  o.domain_id = domain;
  o.timeout = 20s;
  client::Client c(o);
  const auto ignored = [&c](const std::string& reason) {
    const client::ServerStatus s = c.status();
    const auto it = s.heartbeats_ignored.find(reason);
    return it == s.heartbeats_ignored.end() ? uint64_t(0) : it->second;
  };
  const uint64_t not_member = ignored("not_member"), wrong_priority = ignored("wrong_priority");
  EXPECT_GT(not_member, 0u);
  EXPECT_GT(wrong_priority, 0u);

  const ProbeLog log = probe(domain, 5);
  EXPECT_EQ(log.unanswered(), 0u) << "requests went unanswered while forged heartbeats arrived\n"
                                  << a.outputSoFar();
  EXPECT_EQ(log.answeredTwice(), 0u);
  // The counts rose while the forger went on (a heartbeat every 20 ms each, for 5 s and more).
  EXPECT_GT(ignored("not_member"), not_member);
  EXPECT_GT(ignored("wrong_priority"), wrong_priority);
  EXPECT_EQ(a.outputSoFar().find("standing by"), std::string::npos) << a.output();

  forger.set({{"b", 2, true}});
  EXPECT_TRUE(a.waitForOutput("'b' (priority 2) is active too and outranks this member: standing by", 30s))
      << a.output();
  a.signal(SIGINT);
  EXPECT_EQ(a.wait(30s), 0) << a.output();
}

// F2: the active member's id replayed with priority 0 and "inactive" made the standby take over
// beside the primary: requests answered twice. Replayed with another priority it is ignored; with
// the configured priority it comes from another participant than the primary's heartbeats and is
// told apart (a duplicate id, logged): the standby stays silent and no request is answered twice
// or left unanswered. Positive control: the primary killed, the standby answers the probe.
TEST(Failover, ReplayedActiveIdDoesNotMakeTheStandbyAnswerToo) {
  const int domain = domains::kFailoverReplayedId;
  ChildProcess a(member(domain, "a=2,b=1", "a"));
  ASSERT_TRUE(a.waitForOutput("failover: active", 60s)) << a.output();
  ChildProcess b(member(domain, "a=2,b=1", "b"));
  ASSERT_TRUE(b.waitForOutput("failover: standing by; 'a' (priority 2) is answering", 60s)) << b.output();
  HeartbeatForger forger(domain);
  ASSERT_TRUE(forger.matched(2, 60s));
  forger.set({{"a", 0, false}, {"a", 2, false}});
  ASSERT_TRUE(b.waitForOutput("failover.members gives it 2", 30s)) << b.output();
  ASSERT_TRUE(b.waitForOutput("two participants announce member 'a'", 30s)) << b.output();

  const ProbeLog log = probe(domain, 5);
  EXPECT_EQ(log.answeredTwice(), 0u) << "requests answered by two servers\n" << b.outputSoFar();
  EXPECT_EQ(log.unanswered(), 0u) << a.outputSoFar();
  EXPECT_EQ(b.outputSoFar().find("failover: active"), std::string::npos) << b.output();

  forger.set({});
  a.signal(SIGKILL);
  EXPECT_EQ(a.wait(10s), -SIGKILL);
  ASSERT_TRUE(b.waitForOutput("failover: active: taking over answering from 'a'", 30s)) << b.output();
  const ProbeLog after = probe(domain, 2);
  EXPECT_EQ(after.unanswered(), 0u) << "the standby's replies must reach the probe\n" << b.outputSoFar();
  EXPECT_EQ(after.answeredTwice(), 0u);
  b.signal(SIGINT);
  EXPECT_EQ(b.wait(30s), 0) << b.output();
}

// A misconfigured duplicate: two servers started at once with one failover.id. Both log the
// duplicate, they are told apart by their heartbeat writers' GUIDs, and one answers: no request is
// answered twice or left unanswered. The one that answers killed, the other takes over.
TEST(Failover, TwoServersWithOneIdAnswerOnceAndTheSecondTakesOver) {
  const int domain = domains::kFailoverDuplicateId;
  ChildProcess first(member(domain, "a=2,b=1", "a"));
  ChildProcess second(member(domain, "a=2,b=1", "a"));
  ASSERT_TRUE(first.waitForOutput("announces this member's id 'a'", 60s)) << first.output();
  ASSERT_TRUE(second.waitForOutput("announces this member's id 'a'", 60s)) << second.output();
  // One stands by: behind the other from the start, or after both became active at once.
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  ChildProcess* active = nullptr;
  ChildProcess* standby = nullptr;
  while (!standby && std::chrono::steady_clock::now() < deadline) {
    if (first.waitForOutput("standing by", 100ms)) standby = &first, active = &second;
    if (second.waitForOutput("standing by", 100ms)) standby = &second, active = &first;
  }
  ASSERT_NE(standby, nullptr) << first.output() << "\n----\n" << second.output();

  const ProbeLog log = probe(domain, 4);
  EXPECT_EQ(log.answeredTwice(), 0u) << first.outputSoFar() << "\n----\n" << second.outputSoFar();
  EXPECT_EQ(log.unanswered(), 0u) << first.outputSoFar() << "\n----\n" << second.outputSoFar();

  active->signal(SIGKILL);
  EXPECT_EQ(active->wait(10s), -SIGKILL);
  ASSERT_TRUE(standby->waitForOutput("taking over answering from 'a'", 30s)) << standby->output();
  const ProbeLog after = probe(domain, 2);
  EXPECT_EQ(after.unanswered(), 0u) << standby->outputSoFar();
  standby->signal(SIGINT);
  EXPECT_EQ(standby->wait(30s), 0) << standby->output();
}

// F3: a fake member "inactive, priority INT_MAX" kept every member from ever becoming active, and
// heartbeat ids went into the log unescaped (newlines, escape codes, 4 kB lines). Now fakes of
// unlisted ids or other priorities are ignored, and a listed member that outranks this one but
// never becomes active (here forged: "a", priority 2 as configured, always inactive) holds it back
// for FailoverMember::kStuckLeases leases only: the standby, hearing the fakes (logged), takes
// over when the primary dies. In the log, an id is escaped and cut to 64 characters; the positive
// control is that the forged id is logged, escaped.
TEST(Failover, FakeMembersCannotKeepTheGroupFromAnsweringAndIdsAreEscapedInTheLog) {
  const int domain = domains::kFailoverFakeMembers;
  ChildProcess a(member(domain, "a=2,b=1", "a"));
  ASSERT_TRUE(a.waitForOutput("failover: active", 60s)) << a.output();
  ChildProcess b(member(domain, "a=2,b=1", "b"));
  ASSERT_TRUE(b.waitForOutput("failover: standing by; 'a' (priority 2) is answering", 60s)) << b.output();
  HeartbeatForger forger(domain);
  ASSERT_TRUE(forger.matched(2, 60s));
  forger.set({{"zzz", INT_MAX, false}, {"b", INT_MAX, false}, {"a", 2, false}});
  // The fakes reached the standby before the primary dies.
  ASSERT_TRUE(b.waitForOutput("failover: ignored", 30s)) << b.output();
  ASSERT_TRUE(b.waitForOutput("two participants announce member 'a'", 30s)) << b.output();
  a.signal(SIGKILL);
  EXPECT_EQ(a.wait(10s), -SIGKILL);
  ASSERT_TRUE(b.waitForOutput("failover: active: taking over answering from 'a'", 60s)) << b.output();
  const ProbeLog log = probe(domain, 2);
  EXPECT_EQ(log.unanswered(), 0u) << b.outputSoFar();

  const std::string hostile = "evil\n\x1b[31mred\r" + std::string(4096, 'y');
  forger.set({{hostile, 7, true}});
  // Ignored heartbeats are summed up in one line per 10 s, naming the last one.
  ASSERT_TRUE(b.waitForOutput("from 'evil\\x0a\\x1b[31mred\\x0d" + std::string(50, 'y') + "...'", 60s))
      << b.output();
  b.signal(SIGINT);
  EXPECT_EQ(b.wait(30s), 0) << b.output();
  EXPECT_EQ(b.output().find('\x1b'), std::string::npos) << "an escape code reached the log";
  EXPECT_EQ(b.output().find("\nred"), std::string::npos) << "a newline of an id reached the log";
  std::istringstream lines(b.output());
  for (std::string line; std::getline(lines, line);) EXPECT_LT(line.size(), 600u) << line.substr(0, 200);
}

// Clients drop a second reply to the same request: two servers on one domain without a failover
// group both answer every request (the probe counts two replies per request: the positive
// control); the client library still returns each call's own answer, once, alternating between a
// point inside a car and one in free space, so that a stale second reply taken for the next call
// would show as a wrong state.
TEST(Failover, ClientTakesOneReplyPerRequestWhenTwoServersAnswer) {
  const int domain = domains::kClientSecondReply;
  // debug: each server logs "fused frame", so the test knows both have the frame.
  const std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level",
                                         "debug"};
  ChildProcess s1(argv), s2(argv);
  ASSERT_TRUE(s1.waitForOutput("ready on domain", 60s)) << s1.output();
  ASSERT_TRUE(s2.waitForOutput("ready on domain", 60s)) << s2.output();

  client::Options o;
  o.domain_id = domain;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  const scene::BoxScene scene = scene::BoxScene::demo();
  client::Client c(o);
  pub.publish(scene.forecast(1.0, 4, 0.5, GridSpec::coarse(), "world-model", 1));
  ASSERT_TRUE(s1.waitForOutput("fused frame", 60s)) << s1.output();
  ASSERT_TRUE(s2.waitForOutput("fused frame", 60s)) << s2.output();
  const ProbeLog log = probe(domain, 2);
  EXPECT_EQ(log.answeredTwice(), log.sent_us.size()) << "both servers must answer every request";

  const Eigen::Vector3d occupied(scene.boxes[0].centerAt(1.0).x(), 0, -1);
  const Eigen::Vector3d free_point = occupied + Eigen::Vector3d(5, 0, 0);
  client::QueryTime at;
  at.t = 1.0;
  at.relative = false;
  for (int i = 0; i < 40; ++i) {
    const bool want_occupied = i % 2 == 0;
    const auto answers = c.occupancy({want_occupied ? occupied : free_point}, at);
    ASSERT_EQ(answers.size(), 1u);
    EXPECT_EQ(answers[0].state, want_occupied ? client::State::kOccupied : client::State::kFree)
        << "call " << i;
  }
  s1.signal(SIGINT);
  s2.signal(SIGINT);
  EXPECT_EQ(s1.wait(30s), 0) << s1.output();
  EXPECT_EQ(s2.wait(30s), 0) << s2.output();
}
