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

namespace {

/// A client that asks for streamed exports and never takes them: its reply reader keeps every
/// reply it has not taken (KEEP_ALL) and room for one, so it acknowledges nothing more.
class NeverTakes {
 public:
  NeverTakes(int domain, const std::string& id, uint64_t session) : id_(id), session_(session) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    if (!joined.ok()) throw std::runtime_error(joined.status().message);
    participant_ = *joined;
    const std::string partition = transport::replyPartition(id, session);
    const char* parts[] = {partition.c_str()};
    dds_qos_t* pq = dds_create_qos();
    dds_qset_partition(pq, 1, parts);
    const dds_entity_t subscriber = dds_create_subscriber(participant_, pq, nullptr);
    dds_delete_qos(pq);
    const dds_entity_t reply_topic = dds_create_topic(participant_, &occ4d_msgs_ExportReply_desc,
                                                      transport::kExportReplyTopic, nullptr, nullptr);
    dds_qos_t* rq = dds_create_qos();
    dds_qset_reliability(rq, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_history(rq, DDS_HISTORY_KEEP_ALL, 0);
    dds_qset_resource_limits(rq, 1, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    reader_ = dds_create_reader(subscriber, reply_topic, rq, nullptr);
    dds_delete_qos(rq);
    dds_qos_t* wq = transport::makeQos(transport::Stream::kRequests);
    writer_ = dds_create_writer(participant_,
                                dds_create_topic(participant_, &occ4d_msgs_ExportRequest_desc,
                                                 transport::kExportRequestTopic, nullptr, nullptr),
                                wq, nullptr);
    dds_delete_qos(wq);
  }
  ~NeverTakes() { leave(); }
  void leave() {
    if (participant_ > 0) dds_delete(participant_);
    participant_ = 0;
  }
  bool waitForServer(std::chrono::milliseconds timeout) { return waitPublicationMatched(writer_, timeout); }
  void requestStream(uint64_t seq) {
    char* formats[] = {const_cast<char*>("pcd_ascii")};
    occ4d_msgs_ExportRequest r{};
    setHeader(r.header, id_, session_, seq);
    r.formats._buffer = formats;
    r.formats._length = r.formats._maximum = 1;
    r.name_prefix = const_cast<char*>("");
    r.stream = true;
    dds_write(writer_, &r);
  }

 private:
  std::string id_;
  uint64_t session_;
  dds_entity_t participant_ = 0, reader_ = 0, writer_ = 0;
};

/// A frame of `n` occupied voxels (one step) on the fine grid (one map voxel each): a streamed export of it
/// is tens of MB.
ForecastFrame denseFrame(uint32_t n) {
  ForecastFrame f;
  f.source_id = "dense";
  f.sequence = 1;
  f.stamp = 1.0;
  f.dt = 0.5;
  f.grid = GridSpec::fine();
  f.steps.resize(1);
  f.steps[0].j = 0;
  for (uint32_t i = 0; i < n; ++i)
    f.steps[0].occupancy.voxels.push_back({i, 4, 0.9f, Eigen::Vector3f::Zero()});
  return f;
}

}  // namespace

// Issue 30 D2: a client that never takes its streamed exports held up to 64 replies of the stream
// bound (64 MB) in the server's memory, and they stayed after it left. Now a session holds at most
// one streamed reply its reader has not acknowledged (its further exports are refused unrun), and
// its writers go when its reader does.
TEST(SessionBounds, StreamedRepliesNobodyTakesAreBoundedAndFreed) {
  constexpr int kStreams = occ4d::testing::domains::kUnreadStreams;
  // Info: the server says when it deletes a departed session's writers (the check below that
  // tells "freed when it left" from "one reply held until the 10 min idle sweep").
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kStreams), "--log-level", "info"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  client::FramePublisher pub(options(kStreams));
  ASSERT_TRUE(pub.waitForServer(20s));
  client::Client c(options(kStreams));
  pub.publish(denseFrame(600000));
  const auto verdict = pub.verdict("dense", 1, 60s);
  ASSERT_TRUE(verdict && verdict->accepted)
      << (verdict ? verdict->reason + ": " + verdict->message : "no verdict");
  for (auto deadline = std::chrono::steady_clock::now() + 60s; c.status().frames_fused < 1;) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(50ms);
  }
  // An honest streamed export first: its size is what one unread reply costs. The planning pool
  // (one worker) runs requests in order: an honest export answered after the hostile ones also
  // says that those have been handled.
  client::ExportClient honest(options(kStreams), 120s);
  auto honestExport = [&] {
    client::ExportOptions o;
    o.formats = {"pcd_ascii"};
    size_t bytes = 0;
    for (const auto& l : honest.streamLayers(o)) bytes += l.bytes.size();
    return bytes;
  };
  const size_t reply_bytes = honestExport();
  ASSERT_GT(reply_bytes, size_t(10) << 20) << "the export is too small to measure";
  const long rss_before = rssKb(server.pid());

  NeverTakes hostile(kStreams, "never-takes", 0xD2);
  ASSERT_TRUE(hostile.waitForServer(20s));
  constexpr int kRequests = 20;
  for (int i = 1; i <= kRequests; ++i) {
    hostile.requestStream(uint64_t(i));
    std::this_thread::sleep_for(200ms);
  }
  EXPECT_EQ(honestExport(), reply_bytes);
  const long rss_held = rssKb(server.pid());
  hostile.leave();
  // Gone: its writers (and what they hold) go with its reader, within the discovery of its leave.
  // RSS alone cannot show it (one held reply is within malloc's noise): the server's word can.
  EXPECT_TRUE(server.waitForOutput("client 'never-takes.00000000000000d2' left with a streamed reply", 60s))
      << "the departed session's writers were not deleted; server output:\n"
      << server.output();
  long rss_after = rss_held;
  for (auto deadline = std::chrono::steady_clock::now() + 30s; std::chrono::steady_clock::now() < deadline;) {
    rss_after = rssKb(server.pid());
    if (rss_after < rss_before + long(reply_bytes >> 10)) break;
    std::this_thread::sleep_for(200ms);
  }
  const double mb = double(reply_bytes) / (1 << 20);
  std::printf(
      "one streamed reply %.1f MB; server RSS %ld MB before, %ld MB with %d unread requests, %ld MB after "
      "the client left (held: %.1f replies, left behind: %.1f replies)\n",
      mb, rss_before >> 10, rss_held >> 10, kRequests, rss_after >> 10,
      double(rss_held - rss_before) / 1024.0 / mb, double(rss_after - rss_before) / 1024.0 / mb);
  // One unacknowledged reply, plus what encoding the honest export and malloc keep (2.2 replies
  // measured); the old server held 19.5.
  EXPECT_LT(rss_held - rss_before, long(5 * reply_bytes >> 10)) << "more than a few unread replies held";
  EXPECT_LT(rss_after - rss_before, long(reply_bytes >> 10))
      << "the unread replies stayed after the client left";
  // Still serving.
  EXPECT_GE(c.status().frames_fused, 1u);
}
