#include "query_service.hpp"

#include "cancel_book.hpp"
#include "stats.hpp"

namespace occ4d::server {

namespace {

/// The points in the world frame: `points` itself unless they are in the newest ego frame (a
/// world-frame query is not copied).
const std::vector<Eigen::Vector3d>& worldPoints(const TimeLayeredMap& map,
                                                const std::vector<Eigen::Vector3d>& points, bool in_ego,
                                                std::vector<Eigen::Vector3d>* storage) {
  if (!in_ego) return points;
  const Eigen::Isometry3d T_world_ego = map.newestPose();
  storage->reserve(points.size());
  for (const auto& p : points) storage->push_back(T_world_ego * p);
  return *storage;
}

/// refusedAnswer, at the time the request asked about (the reply echoes it).
template <typename Answer>
Answer refusedAt(double t_abs, std::string why) {
  Answer a = refusedAnswer<Answer>(std::move(why));
  a.t_abs = t_abs;
  return a;
}

}  // namespace

QueryService::QueryService(TimeLayeredMap& map, const ServerConfig& config, const ServerStats& stats,
                           const CancelBook& cancels)
    : map_(map), config_(config), stats_(stats), cancels_(cancels) {}

double QueryService::absoluteTime(const QueryWhen& when) const {
  return when.relative ? map_.newestStamp() + when.t : when.t;
}

OccupancyOutcome QueryService::occupancy(const OccupancyQuery& q) const {
  OccupancyOutcome a;
  a.t_abs = absoluteTime(q.when);
  std::vector<Eigen::Vector3d> in_world;
  a.results = map_.query(worldPoints(map_, q.points, q.when.points_in_ego, &in_world), a.t_abs);
  return a;
}

BoxOutcome QueryService::box(const BoxQuery& q) const {
  BoxOutcome a;
  a.t_abs = absoluteTime(q.when);
  a.voxel_size = config_.map.resolution;
  a.voxels = map_.box(Eigen::AlignedBox3d(q.lo, q.hi), a.t_abs, q.max_voxels, &a.truncated);
  return a;
}

FlowOutcome QueryService::flow(const FlowQuery& q) const {
  FlowOutcome a;
  a.t_abs = absoluteTime(q.when);
  std::vector<Eigen::Vector3d> in_world;
  a.results = map_.flow(worldPoints(map_, q.points, q.when.points_in_ego, &in_world), a.t_abs, q.follow_dt);
  return a;
}

OccupancyOutcome QueryService::refused(const OccupancyQuery& q, std::string why) const {
  return refusedAt<OccupancyOutcome>(absoluteTime(q.when), std::move(why));
}

BoxOutcome QueryService::refused(const BoxQuery& q, std::string why) const {
  BoxOutcome a = refusedAt<BoxOutcome>(absoluteTime(q.when), std::move(why));
  a.voxel_size = config_.map.resolution;
  return a;
}

FlowOutcome QueryService::refused(const FlowQuery& q, std::string why) const {
  return refusedAt<FlowOutcome>(absoluteTime(q.when), std::move(why));
}

StatusOutcome QueryService::status(double uptime_s, QueueLoad queries) const {
  StatusOutcome a;
  a.version = "occ4d " OCC4D_VERSION;
  a.uptime_s = uptime_s;
  a.newest_stamp = map_.newestStamp();
  a.newest_T_world_ego = map_.newestPose();
  a.layer_dt = config_.map.layer_dt;
  a.resolution = config_.map.resolution;
  a.layers = map_.layers();
  // The total is the sum of the counts reported beside it, not a second read of the counters:
  // ingest may count a burst of drops between two reads, and a status whose total disagrees
  // with its own reasons would say frames were refused for no reason.
  a.frames_rejected = 0;
  for (size_t r = 1; r < size_t(RejectReason::kCount); ++r) {
    a.rejected.push_back({std::string(reasonName(RejectReason(r))), stats_.rejected[r].load()});
    a.frames_rejected += a.rejected.back().count;
  }
  a.frames_fused = stats_.frames_fused.load();
  a.observations_received = stats_.observations_received.load();
  a.queries_served = stats_.queries_served.load();
  a.cancelled_queued = stats_.cancelled_queued.load();
  a.cancelled_running = stats_.cancelled_running.load();
  a.requests_refused = stats_.bad_requests.load();
  a.bad_client_ids = stats_.bad_client_ids.load();
  a.worker_failures = stats_.worker_failures.load();
  a.cancels_refused = stats_.cancels_refused.load();
  a.fuse_ms_last = stats_.fuse_ms.last();
  a.fuse_ms_mean = stats_.fuse_ms.mean();
  a.forecast_ms_last = stats_.forecast_ms.last();
  const auto [queued, running] = cancels_.queuedAndRunning();
  a.planning_queued = uint32_t(queued);
  a.planning_running = uint32_t(running);
  a.queries_queued = queries.queued;
  a.queries_running = queries.running;
  for (size_t r = 0; r < size_t(IgnoredHeartbeat::kCount); ++r)
    a.heartbeats_ignored.push_back(
        {ignoredHeartbeatName(IgnoredHeartbeat(r)), stats_.heartbeats_ignored[r].load()});
  return a;
}

}  // namespace occ4d::server
