#pragma once
// What the robustness tests share: a hostile peer written against the IDL alone (raw Cyclone C
// API, samples straight from the IDL's C structs), a real occ4d-server process to send to, and
// waiting on its status counters (with deadlines, never fixed sleeps).

#include <dds/dds.h>
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "occ4d/client/client.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "raw_frames.hpp"

namespace occ4d::hostile {

using namespace std::chrono_literals;
using occ4d::testing::ChildProcess;

inline std::unique_ptr<ChildProcess> startServer(int domain, std::vector<std::string> extra = {}) {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level",
                                   "warn"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto p = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(p->waitForOutput("ready", 120s)) << p->output();
  return p;
}

using occ4d::testing::rssKb;  // process.hpp

/// The hostile peer: its own participant, topics by name, writers with the QoS a producer would
/// pick (reliable, keep last 8), samples straight from the IDL's C structs.
class HostilePeer {
 public:
  explicit HostilePeer(int domain) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    EXPECT_TRUE(joined.ok()) << joined.status().message;
    participant_ = joined.ok() ? *joined : dds_entity_t(-1);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 8);
    const dds_entity_t ft =
        dds_create_topic(participant_, &occ4d_msgs_ForecastFrame_desc, "occ4d_forecast", nullptr, nullptr);
    const dds_entity_t ot = dds_create_topic(participant_, &occ4d_msgs_ObservationFrame_desc,
                                             "occ4d_observation", nullptr, nullptr);
    forecast_ = dds_create_writer(participant_, ft, q, nullptr);
    observation_ = dds_create_writer(participant_, ot, q, nullptr);
    dds_delete_qos(q);
  }
  ~HostilePeer() { dds_delete(participant_); }

  bool waitForServer(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      dds_publication_matched_status_t a{}, b{};
      dds_get_publication_matched_status(forecast_, &a);
      dds_get_publication_matched_status(observation_, &b);
      if (a.current_count > 0 && b.current_count > 0) return true;
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(20ms);
    }
  }
  dds_return_t send(hostile::RawForecast& f) { return dds_write(forecast_, f.sample()); }
  dds_return_t send(hostile::RawObservation& o) { return dds_write(observation_, o.sample()); }

 private:
  dds_entity_t participant_ = 0, forecast_ = 0, observation_ = 0;
};

inline client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 10000ms;
  return o;
}

inline uint64_t rejectedFor(const client::ServerStatus& s, const std::string& reason) {
  return s.rejected.count(reason) ? s.rejected.at(reason) : 0;
}

/// Waits until `reason`'s counter passes `before` (or 30 s); returns the counter.
inline uint64_t waitRejected(client::Client& c, const std::string& reason, uint64_t before) {
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  for (;;) {
    const uint64_t n = rejectedFor(c.status(), reason);
    if (n > before || std::chrono::steady_clock::now() > deadline) return n;
    std::this_thread::sleep_for(20ms);
  }
}

inline void waitFused(client::Client& c, uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().frames_fused < n) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(20ms);
  }
}

inline occ4d_msgs_Voxel voxel(uint32_t index, uint8_t cls = 4, float p = 0.9f) {
  return {index, cls, p, 0, 0, 0};
}

}  // namespace occ4d::hostile
