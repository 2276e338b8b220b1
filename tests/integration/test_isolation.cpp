// Isolation between clients, tried as a careless or hostile peer would (raw Cyclone C API against
// occ4d's IDL, a real occ4d-server process): reading other clients' old replies, forging replies,
// cancelling another client's plans, reusing a client id in a new process. Without DDS Security
// a peer that reads discovery and the request topic can still do more (docs/PROTOCOL.md "Isolation").

#include <gtest/gtest.h>

#include <atomic>
#include <set>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d_plan.h"
#include "occ4d_query.h"
#include "process.hpp"
#include "raw_dds.hpp"
#include "test_domains.hpp"

using namespace occ4d;
using namespace occ4d::testing;
using namespace std::chrono_literals;

namespace {

constexpr int kDomainSnoop = occ4d::testing::domains::kSnoop;
constexpr int kDomainForge = occ4d::testing::domains::kForge;
constexpr int kDomainCancelForge = occ4d::testing::domains::kCancelForge;
constexpr int kDomainReuse = occ4d::testing::domains::kReuse;

const RawEndpoint kOccupancy{&occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyRequestTopic,
                             &occ4d_msgs_OccupancyReply_desc, transport::kOccupancyReplyTopic};
const RawEndpoint kCancel{&occ4d_msgs_CancelRequest_desc, transport::kCancelRequestTopic,
                          &occ4d_msgs_CancelReply_desc, transport::kCancelReplyTopic};

std::unique_ptr<ChildProcess> startServer(int domain, std::vector<std::string> extra = {}) {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level",
                                   "warn"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto p = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(p->waitForOutput("ready", 120s)) << p->output();
  return p;
}

client::Options options(int domain, const std::string& id = "") {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 20000ms;
  o.client_id = id;
  return o;
}

/// Fuses the demo scene's forecast; returns a point inside the lead car now (occupied) and one
/// in free space beside it.
std::pair<Eigen::Vector3d, Eigen::Vector3d> fuseDemo(int domain, client::Client& c) {
  client::FramePublisher pub(options(domain));
  EXPECT_TRUE(pub.waitForServer(20s));
  const scene::BoxScene scene = scene::BoxScene::demo();
  pub.publish(scene.forecast(1.0, 4, 0.5, GridSpec::coarse(), "world-model", 1));
  for (auto deadline = std::chrono::steady_clock::now() + 30s; c.status().frames_fused < 1;) {
    if (std::chrono::steady_clock::now() > deadline) {
      ADD_FAILURE() << "frame never fused";
      break;
    }
    std::this_thread::sleep_for(20ms);
  }
  // The lead car at t = 1 (the frame's stamp), and 5 m ahead of it (free).
  const Eigen::Vector3d occupied(scene.boxes[0].centerAt(1.0).x(), 0, -1);
  return {occupied, occupied + Eigen::Vector3d(5, 0, 0)};
}

}  // namespace

// Replies are volatile: a reader that joins the wildcard partition "occ4d.client.*" after other
// clients were answered reads none of their replies (the kept reply history used to give it all).
// The positive control comes first: the snooper must read new replies from every client's reply
// writer (three sessions), which proves it matched all of them; a kept history would have been
// delivered at each match, before the new replies, so every reply it read must be a new one.
TEST(Isolation, LateWildcardReaderGetsNoOldReplies) {
  auto server = startServer(kDomainSnoop);
  constexpr uint64_t kEarlier = 5;  // each client's first requests: seq 1..5 on its occupancy book
  std::vector<std::unique_ptr<client::Client>> clients;
  for (int i = 0; i < 3; ++i) clients.push_back(std::make_unique<client::Client>(options(kDomainSnoop)));
  for (auto& c : clients)
    for (uint64_t k = 0; k < kEarlier; ++k)
      ASSERT_EQ(c->occupancy({Eigen::Vector3d(double(k), 0, 0)}, {}).size(), 1u);
  RawPeer snooper(kDomainSnoop, "occ4d.client.*");
  snooper.listen(kOccupancy);
  std::vector<RawReply> read;
  std::set<uint64_t> new_sessions;
  for (const auto deadline = std::chrono::steady_clock::now() + 60s; new_sessions.size() < clients.size();) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline)
        << "the snooper read new replies from " << new_sessions.size()
        << " of 3 clients: it never matched, so the check below could not fail";
    // One client at a time: the snooper keys what it reads by seq, and the clients' seqs agree.
    for (auto& c : clients) {
      ASSERT_EQ(c->occupancy({Eigen::Vector3d(1, 0, 0)}, {}).size(), 1u);
      bool got = false;
      for (const auto until = std::chrono::steady_clock::now() + 200ms;
           !got && std::chrono::steady_clock::now() < until;) {
        for (const RawReply& r : snooper.takeAll(kOccupancy)) {
          read.push_back(r);
          got = true;
          if (r.seq > kEarlier) new_sessions.insert(r.session);
        }
        if (!got) std::this_thread::sleep_for(5ms);
      }
    }
  }
  for (const RawReply& r : read)
    EXPECT_GT(r.seq, kEarlier) << "a late wildcard reader got an earlier reply (seq " << r.seq << ")";
}

// A forger that learns the victim's reply partition (and so its session) from discovery and
// floods answers for every seq before the server can answer: none is accepted, because it does
// not know each request's random nonce and is not the participant that read the request.
TEST(Isolation, ForgedRepliesAreNotAccepted) {
  auto server = startServer(kDomainForge);
  client::Client victim(options(kDomainForge, "victim"));
  const auto [occupied, free_point] = fuseDemo(kDomainForge, victim);
  ASSERT_EQ(victim.occupancy({occupied}, {})[0].state, client::State::kOccupied) << "demo scene changed";

  RawPeer forger_probe(kDomainForge, "unused");
  const auto partitions = discoveredReplyPartitions(forger_probe.participant(), "occ4d.client.victim.", 20s);
  ASSERT_FALSE(partitions.empty()) << "victim's reply partition not visible in discovery";
  const uint64_t session = sessionOfPartition(partitions.front());
  RawPeer forger(kDomainForge, partitions.front());
  const dds_entity_t w = forger.replyWriter(kOccupancy);
  std::atomic<bool> stop{false};
  std::thread flood([&] {
    uint8_t lie_state = 1, lie_cls = 0;  // "free" at the occupied car
    float lie_probability = 0.0f;
    std::string id = "victim";
    while (!stop) {
      for (uint64_t seq = 1; seq <= 400 && !stop; ++seq) {
        occ4d_msgs_OccupancyReply r{};
        r.header.client_id = id.data();
        r.header.session = session;
        r.header.seq = seq;
        r.header.nonce = seq;  // guessed
        r.state._buffer = &lie_state;
        r.cls._buffer = &lie_cls;
        r.probability._buffer = &lie_probability;
        r.state._length = r.state._maximum = r.cls._length = r.cls._maximum = 1;
        r.probability._length = r.probability._maximum = 1;
        dds_write(w, &r);
        // Paced: a flood faster than the victim takes samples would evict real replies from its
        // reader history (a denial of service no check can stop without DDS Security).
        if (seq % 8 == 0) std::this_thread::sleep_for(1ms);
      }
    }
  });
  int correct = 0, forged = 0, failed = 0;
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    try {
      const auto a = victim.occupancy({occupied}, {});
      if (a.size() == 1 && a[0].state == client::State::kOccupied)
        ++correct;
      else
        ++forged;
    } catch (const client::Error&) {
      ++failed;
    }
  }
  stop = true;
  flood.join();
  EXPECT_EQ(forged, 0) << forged << " forged answers accepted";
  EXPECT_EQ(failed, 0) << failed << " calls failed under the flood";
  EXPECT_EQ(correct, n);
}

// A cancel naming the victim's client id, session and seqs, sent from another participant, is
// refused: the victim's plans all complete (before, 6 of 10 were cancelled).
TEST(Isolation, CancelsInAnotherClientsNameAreRefused) {
  auto server = startServer(kDomainCancelForge, {"--set", "plan_threads=1"});
  client::Client victim(options(kDomainCancelForge, "planner-victim"));
  fuseDemo(kDomainCancelForge, victim);
  RawPeer probe(kDomainCancelForge, "unused");
  const auto partitions = discoveredReplyPartitions(probe.participant(), "occ4d.client.planner-victim.", 20s);
  ASSERT_FALSE(partitions.empty());
  const uint64_t session = sessionOfPartition(partitions.front());
  RawPeer attacker(kDomainCancelForge, partitions.front());
  std::atomic<bool> stop{false};
  std::thread canceller([&] {
    const std::string id = "planner-victim";
    uint64_t cseq = 100000;
    while (!stop) {
      // Every seq the victim can have used in the rounds below (about 12 per round).
      for (uint64_t target = 1; target <= 512 && !stop; ++target) {
        occ4d_msgs_CancelRequest r{};
        setHeader(r.header, id, session, cseq++);
        r.target_seq = target;
        attacker.send(kCancel, &r);
      }
      // Paced: cancels run on the query workers, a flood would only delay everyone (no check can
      // stop that without DDS Security).
      std::this_thread::sleep_for(50ms);
    }
  });
  // Rounds of 10 concurrent plans until a forged cancel has met a live request: how many rounds
  // that takes depends on the machine's speed, so the test waits for the event, not for a time.
  std::atomic<int> ok{0}, cancelled{0};
  int sent = 0;
  uint64_t refused = 0;
  for (int round = 0; round < 40 && refused == 0; ++round) {
    std::vector<std::thread> planners;
    for (int i = 0; i < 10; ++i)
      planners.emplace_back([&] {
        try {
          client::PlanRequest pr;
          pr.command = client::PlanCommand::kForward;
          victim.plan(pr);
          ++ok;
        } catch (const client::Error& e) {
          if (e.kind() == client::Error::Kind::kCancelled) ++cancelled;
        }
      });
    for (auto& t : planners) t.join();
    sent += 10;
    refused = victim.status().cancels_refused;
  }
  stop = true;
  canceller.join();
  EXPECT_EQ(ok.load(), sent) << cancelled.load() << " plans cancelled by a stranger";
  EXPECT_GT(refused, 0u) << "no forged cancel reached a live request in " << sent << " plans";
}

// Two processes (here: two clients, each its own DDS participant) using the same client id, one
// after the other and side by side: each gets exactly its own answers (before, the second got
// the first one's kept replies: 3 of 7 answers wrong).
TEST(Isolation, ReusedClientIdGetsOnlyItsOwnAnswers) {
  auto server = startServer(kDomainReuse);
  client::Client probe(options(kDomainReuse));
  const auto [occupied, free_point] = fuseDemo(kDomainReuse, probe);
  {
    client::Client first(options(kDomainReuse, "shared-id"));
    for (int i = 0; i < 7; ++i) EXPECT_EQ(first.occupancy({occupied}, {})[0].state, client::State::kOccupied);
  }
  client::Client second(options(kDomainReuse, "shared-id"));
  client::Client third(options(kDomainReuse, "shared-id"));
  for (int i = 0; i < 7; ++i) {
    EXPECT_NE(second.occupancy({free_point}, {})[0].state, client::State::kOccupied) << "answer " << i;
    EXPECT_EQ(third.occupancy({occupied, occupied}, {}).size(), 2u) << "answer " << i;
  }
}
