#pragma once
// Plain structs of the occ4d client API. No DDS type appears here.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "occ4d/model/planning_defaults.hpp"

namespace occ4d::client {

struct Options {
  int domain_id = 0;
  /// Per call: 1 ms .. 24 h (the constructors throw Error(kBadRequest) otherwise; retry a call
  /// to wait longer).
  std::chrono::milliseconds timeout{2000};
  /// How long the constructor waits to discover a server; 0 = `timeout`. Set it when calls have
  /// short timeouts but discovery on a busy network takes longer. 0 .. 24 h.
  std::chrono::milliseconds connect_timeout{0};
  /// empty = "<host>-<pid>-<random>"; else 1..128 of [A-Za-z0-9._-] (the constructor throws
  /// Error(kBadRequest) otherwise). Two clients may share an id: each has its own random session.
  std::string client_id;
  /// Use occ4d's built-in Cyclone DDS config (loopback only, room for many participants,
  /// large samples). Ignored when CYCLONEDDS_URI is set: then that config is used as is.
  bool builtin_config = true;
};

/// A call that did not get its answer: timeout, no server, the server refused the request, the
/// server has nothing to answer from yet (kNotReady: no forecast fused, no observations for a
/// rollout), the server failed, or the caller cancelled it. The server's reply statuses
/// (occ4d::ReplyStatus) map to kBadRequest, kNotReady, kServer and kCancelled.
class Error : public std::runtime_error {
 public:
  enum class Kind { kTimeout, kNoServer, kBadRequest, kServer, kCancelled, kNotReady };
  Error(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// Stops a waiting plan, check or rollout call from another thread or a signal handler
/// (cancel() only stores an atomic flag): the call asks the server to drop the request and
/// throws Error(kCancelled). One token may serve many calls; it stays cancelled.
class CancelToken {
 public:
  void cancel() noexcept { cancelled_.store(true, std::memory_order_release); }
  bool cancelled() const noexcept { return cancelled_.load(std::memory_order_acquire); }

 private:
  std::atomic<bool> cancelled_{false};
};

enum class State : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };
const char* stateName(State s);

/// When and in which frame a query's points are.
struct QueryTime {
  double t = 0.0;  ///< seconds after the newest fused stamp, or absolute if !relative
  bool relative = true;
  bool points_in_ego = false;  ///< points in the newest ego frame instead of the world frame
};

struct OccupancyAnswer {
  State state = State::kUnknown;
  float probability = 0.0f;
  uint8_t cls = 0;
};

struct BoxVoxel {
  Eigen::Vector3d center;
  float probability = 0.0f;
  uint8_t cls = 0;
};
struct BoxAnswer {
  double t_abs = 0.0;
  double voxel_size = 0.0;
  bool truncated = false;
  std::vector<BoxVoxel> voxels;
};

struct FlowAnswer {
  State state = State::kUnknown;
  uint8_t cls = 0;
  float probability = 0.0f;
  Eigen::Vector3d flow = Eigen::Vector3d::Zero();      ///< backward centripetal flow, world (m)
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< world (m/s)
  bool future_valid = false;
  Eigen::Vector3d future_position = Eigen::Vector3d::Zero();  ///< at t + follow_dt, world
};

struct LayerInfo {
  int64_t key = 0;
  double t = 0.0;
  uint64_t voxels = 0;
  uint32_t coverages = 0;
};

struct ServerStatus {
  std::string version;
  double uptime_s = 0.0;
  double newest_stamp = 0.0;
  Eigen::Isometry3d newest_T_world_ego = Eigen::Isometry3d::Identity();
  double layer_dt = 0.0;
  double resolution = 0.0;
  uint64_t frames_fused = 0;
  uint64_t frames_rejected = 0;
  uint64_t observations_received = 0;
  uint64_t queries_served = 0;
  // Planning requests answered as cancelled: dropped before they ran, or cancelled while running.
  uint64_t cancelled_queued = 0;
  uint64_t cancelled_running = 0;
  double fuse_ms_last = 0.0;
  double fuse_ms_mean = 0.0;
  double forecast_ms_last = 0.0;
  std::map<std::string, uint64_t> rejected;  ///< per reason
  std::vector<LayerInfo> layers;
  // Request robustness: refused with a reason, dropped for a client id that names no reply
  // partition, failed with an exception (answered "server error"), cancels from a stranger refused.
  uint64_t requests_refused = 0;
  uint64_t bad_client_ids = 0;
  uint64_t worker_failures = 0;
  uint64_t cancels_refused = 0;
  uint32_t planning_queued = 0;   ///< plan / check / rollout requests waiting for a worker
  uint32_t planning_running = 0;  ///< ... and running now
  /// Failover heartbeats the server ignored, by reason ("not_member", "wrong_priority"); empty from
  /// a server older than the field.
  std::map<std::string, uint64_t> heartbeats_ignored;
  uint32_t queries_queued = 0;   ///< occupancy / box / flow requests waiting for a query worker
  uint32_t queries_running = 0;  ///< ... and being answered by one now
};

/// The ego for planning requests. speed < 0: the server takes it from its newest frame poses.
struct EgoInput {
  double speed = -1.0;
  double curvature = 0.0;
  double length = 0.0;  ///< footprint (m); 0 = the planner's default occ4d::kEgoLength (4.084)
  double width = 0.0;   ///< 0 = the planner's default occ4d::kEgoWidth (1.85)
};

enum class PlanCommand : int8_t { kNone = -1, kLeft = 0, kForward = 1, kRight = 2 };

/// The planner's cost weights, their names and setCostWeight: one definition for planner, server
/// and client (occ4d/model/planning_defaults.hpp); the defaults are the reference weights.
using occ4d::costWeightNameList;
using occ4d::CostWeights;
using occ4d::kCostWeightNames;
using occ4d::setCostWeight;

struct PlanRequest {
  EgoInput ego;
  PlanCommand command = PlanCommand::kNone;
  uint32_t horizon_steps = 0;  ///< future layers (0 = every fused future layer, up to 6)
  std::optional<CostWeights> weights;
  uint32_t top_k = 3;
};

/// In the ego frame the plan was made in (x forward, y left); t after that frame's stamp.
struct PlanWaypoint {
  double t = 0, x = 0, y = 0, heading = 0, speed = 0;
  bool collision = false;
  double clearance = 0;  ///< m to the nearest movable obstacle
};

struct CostTerms {
  double safety = 0, headway = 0, road = 0, volume = 0, comfort = 0, progress = 0, total = 0;
};

struct EvaluatedTrajectory {
  std::vector<PlanWaypoint> waypoints;
  CostTerms cost;
  std::optional<double> first_collision_t;
  int candidate_index = -1;
};

struct PlanAnswer {
  double t0 = 0.0;
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  EvaluatedTrajectory best;
  std::vector<EvaluatedTrajectory> alternatives;
  uint32_t candidates_sampled = 0, candidates_evaluated = 0;
  double plan_ms = 0.0;
  /// The planner that ranked the candidates (server key `planner`): "learned", "ego-speed",
  /// "reference"; "learned (ranked by cost: <why>)" when the learned scorer could not rank them (layers not
  /// 0.5 s apart). Empty from a server older than the field.
  std::string planner;
};

/// The answer of check: one evaluation per trajectory, in order.
struct CheckAnswer {
  std::vector<EvaluatedTrajectory> results;
  std::string planner;  ///< as PlanAnswer::planner ("learned (not scored: <why>)" when not scored)
  /// Per trajectory when the server's learned scorer scored them (higher = preferred, the number
  /// plan ranks its candidates by); empty otherwise.
  std::vector<double> learned_scores;
};

struct RolloutStep {
  double t = 0;                  ///< s after the start
  double x = 0, y = 0, yaw = 0;  ///< pose planned from, start frame
  EvaluatedTrajectory plan;
  uint32_t forecast_voxels = 0;
};

struct RolloutAnswer {
  std::vector<RolloutStep> steps;
  std::vector<PlanWaypoint> executed;  ///< start frame
  std::string planner;                 ///< as PlanAnswer::planner (the first step that fell back, if any)
};

}  // namespace occ4d::client
