// Issue 30 D1: sessions that never read their replies. A peer sends requests (status, one-point
// occupancy, box, and cancels in an honest client's name) from sessions with no reply reader at
// all, 10 a second for 30 s, beside 16 honest clients querying at their own pace. Each of those
// replies used to wait 10 s on one of the two query workers for a reader that never came: honest
// requests then queued behind them for minutes. Now every honest request is answered, and their
// 99th percentile stays within twice its idle value measured in the same run.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <thread>
#include <vector>

#include "../integration/process.hpp"
#include "../integration/raw_dds.hpp"
#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"
#include "occ4d_plan.h"
#include "occ4d_query.h"

using namespace occ4d;
using namespace occ4d::testing;
using namespace std::chrono_literals;

namespace {

constexpr int kDomain = occ4d::testing::domains::kNeverReadingSessions;

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 20000ms;  // longer than the 10 s a reply used to wait: a late answer is measured
  return o;
}

/// Requests from sessions without any reply reader: only request writers in its participant.
class NeverReads {
 public:
  explicit NeverReads(int domain) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    if (!joined.ok()) throw std::runtime_error(joined.status().message);
    participant_ = *joined;
    dds_qos_t* q = transport::makeQos(transport::Stream::kRequests);
    auto writer = [&](const dds_topic_descriptor_t* d, const char* name) {
      return dds_create_writer(participant_, dds_create_topic(participant_, d, name, nullptr, nullptr), q,
                               nullptr);
    };
    status_ = writer(&occ4d_msgs_StatusRequest_desc, transport::kStatusRequestTopic);
    occupancy_ = writer(&occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyRequestTopic);
    box_ = writer(&occ4d_msgs_BoxRequest_desc, transport::kBoxRequestTopic);
    cancel_ = writer(&occ4d_msgs_CancelRequest_desc, transport::kCancelRequestTopic);
    dds_delete_qos(q);
  }
  ~NeverReads() { dds_delete(participant_); }
  dds_entity_t participant() const { return participant_; }

  bool waitForServer(std::chrono::milliseconds timeout) {
    for (dds_entity_t w : {status_, occupancy_, box_, cancel_})
      if (!waitPublicationMatched(w, timeout)) return false;
    return true;
  }
  /// Request `n` of the flood, from session `session`.
  void send(uint64_t n, uint64_t session) {
    const std::string id = "never-reads";
    switch (n % 3) {
      case 0: {
        occ4d_msgs_StatusRequest r{};
        setHeader(r.header, id, session, n);
        dds_write(status_, &r);
        break;
      }
      case 1: {
        float xyz[3] = {1, 1, 0};
        occ4d_msgs_OccupancyRequest r{};
        setHeader(r.header, id, session, n);
        r.time = {0.0, true, false};
        r.points.xyz._buffer = xyz;
        r.points.xyz._length = r.points.xyz._maximum = 3;
        dds_write(occupancy_, &r);
        break;
      }
      default: {
        occ4d_msgs_BoxRequest r{};
        setHeader(r.header, id, session, n);
        r.time = {0.0, true, false};
        r.min_corner = {-2, -2, 0};
        r.max_corner = {2, 2, 2};
        r.max_voxels = 1000;
        dds_write(box_, &r);
      }
    }
  }
  /// A cancel in another client's name (its reply partition's id and session).
  void cancelAs(const std::string& id, uint64_t session, uint64_t n) {
    occ4d_msgs_CancelRequest r{};
    setHeader(r.header, id, session, 1'000'000 + n);
    r.target_seq = n;
    dds_write(cancel_, &r);
  }

 private:
  dds_entity_t participant_ = 0, status_ = 0, occupancy_ = 0, box_ = 0, cancel_ = 0;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * double(v.size())))];
}

/// 16 honest clients, each asking one point every 50 ms (a box every tenth time, `status` every
/// tenth time: the box always runs on a query worker, the others may be answered inline), recording
/// round trips (ms) into the phase that is current when the request is sent.
class HonestLoad {
 public:
  explicit HonestLoad(int domain) {
    for (int i = 0; i < 16; ++i) clients_.push_back(std::make_unique<client::Client>(options(domain)));
    for (int i = 0; i < 16; ++i) threads_.emplace_back([this, i] { run(*clients_[size_t(i)]); });
  }
  ~HonestLoad() { stop(); }
  void stop() {
    running_ = false;
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }
  void setPhase(int p) { phase_ = p; }
  std::vector<double> latencies(int phase) {
    std::lock_guard lock(mutex_);
    return ms_[phase];
  }
  uint64_t failures() const { return failures_.load(); }
  std::string firstFailure() {
    std::lock_guard lock(mutex_);
    return first_failure_;
  }

 private:
  void run(client::Client& c) {
    for (uint64_t n = 0; running_; ++n) {
      const int phase = phase_.load();
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (n % 10 == 0)
          c.status();
        else if (n % 10 == 5)
          c.box(Eigen::Vector3d(-2, -2, 0), Eigen::Vector3d(2, 2, 2), {}, 1000);
        else
          c.occupancy({Eigen::Vector3d(1, 1, 0)}, {});
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        std::lock_guard lock(mutex_);
        ms_[phase].push_back(ms);
      } catch (const std::exception& e) {
        std::lock_guard lock(mutex_);
        if (failures_++ == 0) first_failure_ = e.what();
      }
      std::this_thread::sleep_until(t0 + 50ms);
    }
  }
  std::vector<std::unique_ptr<client::Client>> clients_;
  std::vector<std::thread> threads_;
  std::atomic<bool> running_{true};
  std::atomic<int> phase_{0};
  std::mutex mutex_;
  std::vector<double> ms_[2];
  std::atomic<uint64_t> failures_{0};
  std::string first_failure_;
};

}  // namespace

TEST(SessionBounds, SessionsThatNeverReadCostHonestClientsNothing) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  {
    client::FramePublisher pub(options(kDomain));
    ASSERT_TRUE(pub.waitForServer(20s));
    client::Client c(options(kDomain));
    pub.publish(scene::BoxScene::demo().forecast(1.0, 4, 0.5, GridSpec::coarse(), "world-model", 1));
    for (auto deadline = std::chrono::steady_clock::now() + 30s; c.status().frames_fused < 1;) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
      std::this_thread::sleep_for(20ms);
    }
  }
  NeverReads flood(kDomain);
  ASSERT_TRUE(flood.waitForServer(20s));
  HonestLoad honest(kDomain);
  // The honest clients' reply partitions, as any peer learns them from discovery: the forged
  // cancels name one of them.
  const std::vector<std::string> victims =
      discoveredReplyPartitions(flood.participant(), "occ4d.client.", 20s);
  ASSERT_FALSE(victims.empty());
  const std::string victim = victims.front().substr(std::string("occ4d.client.").size());
  const std::string victim_id = victim.substr(0, victim.rfind('.'));
  const uint64_t victim_session = sessionOfPartition(victims.front());

  // Idle: the honest load alone, 10 s (every client's first request is past by then).
  std::this_thread::sleep_for(3s);  // warm-up, its latencies are in phase 0 and dropped below
  honest.setPhase(1);
  std::this_thread::sleep_for(10s);
  const std::vector<double> idle = honest.latencies(1);
  honest.setPhase(0);

  // Flood: 10 requests a second for 30 s, each from a new session that never reads (and every
  // tenth a second request from the previous one), plus 10 cancels in the victim's name. New
  // honest clients arrive meanwhile: their first request must be answered too.
  std::vector<double> first_requests;
  uint64_t first_request_failures = 0;
  std::thread newcomers([&] {
    for (int i = 0; i < 6; ++i) {
      std::this_thread::sleep_for(4s);
      try {
        client::Client c(options(kDomain));
        const auto t0 = std::chrono::steady_clock::now();
        c.status();
        first_requests.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      } catch (const std::exception&) {
        ++first_request_failures;
      }
    }
  });
  std::vector<double> flooded;
  {
    // Phase 1 collects only what is sent during the flood.
    struct Reset {
      HonestLoad& h;
      ~Reset() { h.setPhase(0); }
    } reset{honest};
    std::vector<double> before = honest.latencies(1);
    honest.setPhase(1);
    const auto start = std::chrono::steady_clock::now();
    for (uint64_t n = 0; std::chrono::steady_clock::now() - start < 30s; ++n) {
      const uint64_t session = 0x5e550000 + n - (n % 10 == 9 ? 1 : 0);
      flood.send(n, session);
      if (n % 30 == 0) flood.cancelAs(victim_id, victim_session, n);
      std::this_thread::sleep_until(start + n * 100ms + 100ms);
    }
    honest.setPhase(0);
    const std::vector<double> all = honest.latencies(1);
    flooded.assign(all.begin() + std::ptrdiff_t(before.size()), all.end());
  }
  newcomers.join();
  // What was sent during the flood is answered (or failed) within the client timeout.
  std::this_thread::sleep_for(1s);
  honest.stop();

  const double p99_idle = percentile(idle, 0.99), p99_flood = percentile(flooded, 0.99);
  std::printf("honest requests: idle %zu, p99 %.1f ms; during the flood %zu, p99 %.1f ms (ratio %.2f)\n",
              idle.size(), p99_idle, flooded.size(), p99_flood, p99_flood / std::max(p99_idle, 1e-3));
  std::printf("new clients' first requests during the flood (ms):");
  for (double ms : first_requests) std::printf(" %.0f", ms);
  std::printf("\n");

  EXPECT_EQ(honest.failures(), 0u) << "first failure: " << honest.firstFailure();
  EXPECT_EQ(first_request_failures, 0u);
  ASSERT_GT(idle.size(), 100u);
  ASSERT_GT(flooded.size(), 100u);
  for (double ms : first_requests) EXPECT_LT(ms, 5000.0) << "a new client's first request waited";
  // Within twice the idle 99th percentile; 10 ms of slack for the scheduling noise of a loaded
  // 2-core host (the old behaviour cost seconds per request, not milliseconds).
  EXPECT_LT(p99_flood, 2.0 * p99_idle + 10.0);
  EXPECT_LT(percentile(flooded, 1.0), 3000.0) << "an honest request waited seconds";
  // The flood did reach the server: its requests were given up on, not answered.
  EXPECT_TRUE(server.waitForOutput("did not match within", 15s)) << server.output();
}
