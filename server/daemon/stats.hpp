#pragma once
// Counters and latency records of a running server, read by status replies and the dashboard.

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "occ4d/model/reply_status.hpp"
#include "occ4d/model/validation.hpp"

namespace occ4d::server {

/// ReplyStatus values 0 (ok) .. 4 (cancelled).
inline constexpr size_t kReplyStatusCount = 5;

/// Keeps the last N samples of a latency (ms) for percentiles.
class LatencyWindow {
 public:
  explicit LatencyWindow(size_t capacity = 4096) : samples_(capacity, 0.0) {}
  void add(double ms);
  /// q in [0, 1]; 0 when empty.
  double percentile(double q) const;
  double last() const;
  double mean() const;
  /// Sum of every sample added (ms), for a Prometheus summary's _sum.
  double sum() const;
  uint64_t count() const;

 private:
  mutable std::mutex mutex_;
  std::vector<double> samples_;
  size_t next_ = 0;
  uint64_t count_ = 0;
  double last_ = 0.0, sum_ = 0.0;
};

/// Why a failover heartbeat was ignored (server/persist failover.cpp): its id is not one of
/// failover.members, or it claims another priority than failover.members gives that id.
enum class IgnoredHeartbeat : size_t { kNotMember, kWrongPriority, kCount };
/// "not_member", "wrong_priority": the status reply's and /metrics' reason names.
constexpr const char* ignoredHeartbeatName(IgnoredHeartbeat r) {
  return r == IgnoredHeartbeat::kNotMember ? "not_member" : "wrong_priority";
}

struct ServerStats {
  std::atomic<uint64_t> frames_fused{0};
  std::atomic<uint64_t> observations_received{0};
  std::atomic<uint64_t> queries_served{0};
  std::atomic<uint64_t> bad_requests{0};
  // Planning requests answered as cancelled: dropped before they ran, or cancelled while running.
  std::atomic<uint64_t> cancelled_queued{0};
  std::atomic<uint64_t> cancelled_running{0};
  std::array<std::atomic<uint64_t>, size_t(RejectReason::kCount)> rejected{};
  // Request robustness (server/daemon/request_validation.hpp): requests dropped for a client id
  // that cannot name a reply partition, jobs whose exception escaped (answered "server error"),
  // cancels refused because they came from another participant than the request.
  std::atomic<uint64_t> bad_client_ids{0};
  std::atomic<uint64_t> worker_failures{0};
  std::atomic<uint64_t> cancels_refused{0};
  // Requests not answered because no reply reader of their sender matched within the match wait
  // (sessions that never read), or because too many such requests waited (the oldest went).
  std::atomic<uint64_t> no_reader{0};
  // Requests refused because their worker pool's queue was full (answered "server error").
  std::atomic<uint64_t> queue_full{0};
  // Streamed replies refused: their session's previous one was not acknowledged (a client that
  // does not take its replies), or all sessions' unacknowledged ones reached their bound.
  std::atomic<uint64_t> unread_streams{0};
  /// Failover heartbeats ignored, by IgnoredHeartbeat (all 0 when failover is off).
  std::array<std::atomic<uint64_t>, size_t(IgnoredHeartbeat::kCount)> heartbeats_ignored{};
  LatencyWindow fuse_ms;
  LatencyWindow forecast_ms;
  LatencyWindow query_ms;  ///< server-side handling time of occupancy/box/flow requests
  LatencyWindow plan_ms;   ///< planning time of plan requests
  // Planning requests, receipt to reply (queue wait included), by request type.
  LatencyWindow plan_request_ms;
  LatencyWindow check_request_ms;
  LatencyWindow rollout_request_ms;
  /// Replies sent, by their status (index: occ4d::ReplyStatus): every refusal of every endpoint,
  /// counted where the reply is written.
  std::array<std::atomic<uint64_t>, kReplyStatusCount> replies{};
  /// When the newest forecast frame was fused (steady clock, ns since its epoch); -1 before the first.
  std::atomic<int64_t> newest_fused_ns{-1};

  uint64_t totalRejected() const {
    uint64_t n = 0;
    for (const auto& r : rejected) n += r.load();
    return n;
  }
};

}  // namespace occ4d::server
