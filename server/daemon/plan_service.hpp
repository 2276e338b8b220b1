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

struct PlanAnswer : ServiceStatus {
  planner::PlanResult result;  ///< best and alternatives, when ok
  double t0 = 0.0;             ///< the map's newest stamp, which the plan starts at
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();  ///< the frame of the waypoints
  double plan_ms = 0.0;
};

struct CheckAnswer : ServiceStatus {
  std::vector<planner::TrajectoryEvaluation> evaluations;  ///< one per trajectory, when ok
};

struct RolloutAnswer : ServiceStatus {
  planner::RolloutResult result;          ///< when ok
  std::vector<uint32_t> forecast_voxels;  ///< per step: occupied voxels of the forecast it planned on
};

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
  [[nodiscard]] PlanAnswer plan(const PlanQuery& q, const RequestControl* control = nullptr) const;
  [[nodiscard]] CheckAnswer check(const CheckQuery& q, const RequestControl* control = nullptr) const;
  [[nodiscard]] RolloutAnswer rollout(const RolloutQuery& q, const RequestControl* control = nullptr) const;

  /// The answer to a request its decoder refused (`why`), as plan / check / rollout give it.
  [[nodiscard]] PlanAnswer refusedPlan(std::string why, const RequestControl* control = nullptr) const;
  template <typename Answer>
  [[nodiscard]] static Answer refused(std::string why, const RequestControl* control = nullptr) {
    Answer a;
    a.fail(ReplyStatus::kBadRequest, std::move(why));
    settle(a, control);
    return a;
  }

  /// The planner's parameters for one request: the server's sampler profile (config
  /// plan_sampler, validated with the config) and the request's ego size.
  [[nodiscard]] planner::PlannerParams paramsFor(const EgoQuery& ego) const;

 private:
  class CostMapCache;
  /// A request cancelled while it ran is answered as cancelled, whatever it found.
  static void settle(ServiceStatus& s, const RequestControl* control);
  [[nodiscard]] double speedOf(const EgoQuery& ego) const;

  TimeLayeredMap& map_;
  const ServerConfig& config_;
  Forecasting forecasting_;
  std::unique_ptr<CostMapCache> cache_;
};

}  // namespace occ4d::server
