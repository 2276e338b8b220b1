#pragma once
// occupancy / box / flow / status as plain calls: a decoded request (requests.hpp, *Query) in, an
// outcome (*Outcome: ok with the answer, or refused with why) out, no DDS. The client's own types
// of the same replies are client::*Answer (client/types.hpp). endpoints_query.cpp only converts
// DDS samples into these calls and their outcomes into replies (on the query pool, or on the
// dispatch thread for a few points: server.cpp); tests/server_daemon/test_query_service.cpp calls
// them on a map directly.
//
// Queries never wait for data: before any frame is fused every point is unknown and the answer is
// ok (the reply's t_abs says which time was asked). A request its decoder refused is kBadRequest
// (refused(): the reply still carries t_abs, and voxel_size for a box, as it always has).

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "requests.hpp"
#include "service_status.hpp"
#include "work_queue.hpp"

namespace occ4d::server {

class CancelBook;    // cancel_book.hpp
struct ServerStats;  // stats.hpp

struct OccupancyOutcome : ServiceStatus {
  double t_abs = 0.0;                ///< the absolute time answered
  std::vector<PointAnswer> results;  ///< one per point, in order, when ok
};

struct BoxOutcome : ServiceStatus {
  double t_abs = 0.0;
  double voxel_size = 0.0;  ///< the map's resolution (every answer, refused or not)
  bool truncated = false;   ///< more occupied voxels than max_voxels were in the box
  std::vector<BoxAnswerVoxel> voxels;
};

struct FlowOutcome : ServiceStatus {
  double t_abs = 0.0;
  std::vector<FlowFollowAnswer> results;  ///< one per point, in order, when ok
};

struct StatusOutcome : ServiceStatus {
  std::string version;  ///< "occ4d <version>"
  double uptime_s = 0.0;
  double newest_stamp = 0.0;
  Eigen::Isometry3d newest_T_world_ego = Eigen::Isometry3d::Identity();
  double layer_dt = 0.0, resolution = 0.0;
  std::vector<LayerSummary> layers;
  struct ReasonCount {
    std::string reason;  ///< reasonName() of a RejectReason (every one but kNone, in order)
    uint64_t count = 0;
  };
  std::vector<ReasonCount> rejected;
  uint64_t frames_fused = 0, frames_rejected = 0, observations_received = 0, queries_served = 0;
  uint64_t cancelled_queued = 0, cancelled_running = 0;
  uint64_t requests_refused = 0, bad_client_ids = 0, worker_failures = 0, cancels_refused = 0;
  double fuse_ms_last = 0.0, fuse_ms_mean = 0.0, forecast_ms_last = 0.0;
  uint32_t planning_queued = 0, planning_running = 0;
  /// Failover heartbeats ignored, per ignoredHeartbeatName (every reason, in order; 0 without failover).
  std::vector<ReasonCount> heartbeats_ignored;
  /// Occupancy / box / flow requests waiting for a query worker, and running on one now.
  uint32_t queries_queued = 0, queries_running = 0;
};

class QueryService {
 public:
  /// `stats` and `cancels` are only read, by status().
  QueryService(TimeLayeredMap& map, const ServerConfig& config, const ServerStats& stats,
               const CancelBook& cancels);

  // Each may be called from several threads at once (the map takes its reader lock).
  [[nodiscard]] OccupancyOutcome occupancy(const OccupancyQuery& q) const;
  [[nodiscard]] BoxOutcome box(const BoxQuery& q) const;
  [[nodiscard]] FlowOutcome flow(const FlowQuery& q) const;
  /// The server's counters, the map's layers and its newest pose; `uptime_s` and the query pool's
  /// load from the server.
  [[nodiscard]] StatusOutcome status(double uptime_s, QueueLoad queries = {}) const;

  /// The answers to requests their decoder refused (`why`): kBadRequest, with t_abs of q.when.
  [[nodiscard]] OccupancyOutcome refused(const OccupancyQuery& q, std::string why) const;
  [[nodiscard]] BoxOutcome refused(const BoxQuery& q, std::string why) const;
  [[nodiscard]] FlowOutcome refused(const FlowQuery& q, std::string why) const;

  /// A query's time made absolute: relative times are after the newest fused stamp.
  [[nodiscard]] double absoluteTime(const QueryWhen& when) const;

 private:
  TimeLayeredMap& map_;
  const ServerConfig& config_;
  const ServerStats& stats_;
  const CancelBook& cancels_;
};

}  // namespace occ4d::server
