#pragma once
// plan / check / rollout as plain calls: a decoded request (requests.hpp) in, an answer out, no
// DDS. endpoints_plan.cpp only converts DDS samples into these calls and their answers into
// replies, and runs them on the planning pool; tests/server_daemon/test_plan_service.cpp calls
// them on a map directly.
//
// Every answer says "ok or why not" the same way (ServiceStatus: a ReplyStatus and the reason):
// a request the planner cannot take is kBadRequest, one with nothing to plan on yet (no forecast
// fused; no observation for a rollout) kNotReady, one cancelled while it ran kCancelled.

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/model/reply_status.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "requests.hpp"
#include "service_status.hpp"

namespace occ4d::server {

class RequestControl;  // cancel_book.hpp

inline constexpr const char* kCancelledBeforeStart = "cancelled by the client before it ran";
inline constexpr const char* kCancelledWhileRunning = "cancelled by the client while it ran";

/// Future layers a plan uses when the request says 0 (as far as the fused layers reach, up to
/// this), and the steps each rollout forecast covers when it says 0.
inline constexpr uint32_t kDefaultHorizonSteps = 6;
inline constexpr uint32_t kDefaultRolloutHorizonSteps = 4;

struct PlanOutcome : ServiceStatus {
  planner::PlanResult result;  ///< best and alternatives, when ok
  double t0 = 0.0;             ///< the map's newest stamp, which the plan starts at
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();  ///< the frame of the waypoints
  double plan_ms = 0.0;
  std::string planner;  ///< plannerLabel: which planner ranked the candidates
};

struct CheckOutcome : ServiceStatus {
  std::vector<planner::TrajectoryEvaluation> evaluations;  ///< one per trajectory, when ok
  std::vector<double> learned_scores;  ///< per trajectory when the learned scorer scored them, else empty
  std::string planner;                 ///< plannerLabel: which planner scored them
};

struct RolloutOutcome : ServiceStatus {
  planner::RolloutResult result;          ///< when ok
  std::vector<uint32_t> forecast_voxels;  ///< per step: occupied voxels of the forecast it planned on
  std::string planner;                    ///< plannerLabel of the first step that fell back, else the name
};

/// What a reply says ranked its trajectories: `name` (plannerDescription of the config), or, when
/// the planner's scorer is learned but `used` is the cost, "<name> (<fallback>: <note>)" with the
/// note's own trailing ": ranked by cost" / ": not scored" dropped.
std::string plannerLabel(const std::string& name, planner::Scorer configured, planner::Scorer used,
                         const std::string& note, const char* fallback = "ranked by cost");

/// What rollout forecasts with: the server's forecaster (null: config forecaster is 'none') and
/// the newest observation history.
struct RolloutForecasting {
  const forecast::Forecaster* forecaster = nullptr;
  std::function<std::vector<ObservedFrame>()> history;
};

class PlanService {
 public:
  using Forecasting = RolloutForecasting;

  PlanService(TimeLayeredMap& map, const ServerConfig& config, Forecasting forecasting = {});
  ~PlanService();
  PlanService(const PlanService&) = delete;
  PlanService& operator=(const PlanService&) = delete;

  // Each may be called from several threads at once. `control` (may be null): a request
  // cancelled while it runs is answered kCancelled (a rollout stops before its next step).
  [[nodiscard]] PlanOutcome plan(const PlanQuery& q, const RequestControl* control = nullptr) const;
  [[nodiscard]] CheckOutcome check(const CheckQuery& q, const RequestControl* control = nullptr) const;
  [[nodiscard]] RolloutOutcome rollout(const RolloutQuery& q, const RequestControl* control = nullptr) const;

  /// The answer to a request its decoder refused (`why`), as plan / check / rollout give it.
  [[nodiscard]] PlanOutcome refusedPlan(std::string why, const RequestControl* control = nullptr) const;
  template <typename Answer>
  [[nodiscard]] static Answer refused(std::string why, const RequestControl* control = nullptr) {
    Answer a;
    a.fail(ReplyStatus::kBadRequest, std::move(why));
    settle(a, control);
    return a;
  }

  /// The configured planner's parameters: the server's planner profile (config planner, then the
  /// plan_sampler override and plan_unknown_road_cost, validated with the config). A request's
  /// ego size is applied per request (plannerFor).
  [[nodiscard]] planner::PlannerParams configuredParams() const;
  /// The configured planner as replies name it (plannerDescription).
  [[nodiscard]] const std::string& plannerName() const { return planner_name_; }

 private:
  class CostMapCache;
  /// A request cancelled while it ran is answered as cancelled, whatever it found.
  static void settle(ServiceStatus& s, const RequestControl* control);
  [[nodiscard]] double speedOf(const EgoQuery& ego) const;
  [[nodiscard]] planner::Planner plannerFor(const EgoQuery& ego) const;

  TimeLayeredMap& map_;
  const ServerConfig& config_;
  Forecasting forecasting_;
  std::unique_ptr<CostMapCache> cache_;
  std::string planner_name_;
  /// The learned scorer, loaded once when the planner is learned (shared by every request).
  std::shared_ptr<const planner::LearnedScorer> scorer_;
  /// The planner for the configured ego, made once so that every request shares its sample
  /// cache (a planner per request sampled 1800 candidates each time); empty, with the reason
  /// in planner_error_, when the configuration cannot make one (each request is then refused).
  std::optional<planner::Planner> planner_;
  std::string planner_error_;
};

}  // namespace occ4d::server
