// plan / check / rollout requests, answered on the planning worker pool so that planning never
// holds up occupancy queries. The planner (model/planner) costs trajectories against BEV layers
// rasterised from the fused time layers, in the newest ego frame.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>

#include "endpoints.hpp"
#include "forecast_runner.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_plan.h"

namespace occ4d::server {

namespace {

constexpr uint32_t kDefaultHorizonSteps = 6;

struct EgoCopy {
  double speed, curvature, length, width;
};

/// Everything an EvaluatedTrajectory sample points into.
struct TrajectoryMsg {
  std::vector<occ4d_msgs_PlanWaypoint> waypoints;
  occ4d_msgs_EvaluatedTrajectory msg{};
  void fill(const planner::TrajectoryEvaluation& e) {
    waypoints.clear();
    for (size_t i = 0; i < e.trajectory.waypoints.size(); ++i) {
      const auto& w = e.trajectory.waypoints[i];
      const bool col = i < e.waypoints.size() && e.waypoints[i].collision;
      const double clr = i < e.waypoints.size() ? e.waypoints[i].clearance : 0.0;
      waypoints.push_back({w.t, w.p_ego.x(), w.p_ego.y(), w.heading, w.speed, col, clr});
    }
    setSeq(msg.waypoints, waypoints);
    msg.cost = {e.cost.safety,  e.cost.headway,  e.cost.road,   e.cost.volume,
                e.cost.comfort, e.cost.progress, e.cost.total()};
    msg.first_collision_t = e.first_collision_t ? *e.first_collision_t : -1.0;
    msg.candidate_index = e.candidate_index;
  }
};

std::optional<Command> commandOf(int8_t c) {
  if (c == 0) return Command::kLeft;
  if (c == 1) return Command::kForward;
  if (c == 2) return Command::kRight;
  return std::nullopt;
}

/// The planner's parameters for one request: the server's sampler profile (validated with the
/// config) and the request's ego size.
planner::PlannerParams paramsFor(const EgoCopy& ego, const ServerConfig& config) {
  planner::PlannerParams p;
  if (const auto profile = planner::samplerProfileFromName(config.plan_sampler))
    planner::applySamplerProfile(*profile, &p);
  if (ego.length > 0) p.ego_length = ego.length;
  if (ego.width > 0) p.ego_width = ego.width;
  return p;
}

/// BEV layers j = 1..steps from the fused map, in the newest ego frame. steps = 0: every fused
/// future layer there is, up to kDefaultHorizonSteps.
std::optional<planner::PlanningScene> sceneFromMap(TimeLayeredMap& map, uint32_t steps, std::string* error) {
  if (map.empty()) {
    *error = "no forecast has been fused yet: nothing to plan on";
    return std::nullopt;
  }
  const double dt = map.params().layer_dt;
  const int64_t k_now = layerKey(map.newestStamp(), dt);
  std::map<int64_t, bool> present;
  for (const auto& l : map.layers()) present[l.key] = true;
  if (steps == 0) {
    while (steps < kDefaultHorizonSteps && present.count(k_now + int64_t(steps) + 1)) ++steps;
    if (steps == 0) {
      *error = "the fused forecasts have no future layer after now: nothing to plan on";
      return std::nullopt;
    }
  }
  std::vector<planner::ForecastLayer> layers;
  for (uint32_t j = 1; j <= steps; ++j) {
    if (!present.count(k_now + j)) {
      *error = "no fused layer at now + " + std::to_string(j * dt) + " s; the forecasts reach " +
               std::to_string(j - 1) + " steps: ask for a shorter horizon";
      return std::nullopt;
    }
    const exporter::LayerCloud cloud = map.layerCloud(k_now + int64_t(j), /*ego_frame=*/true, 0.0f);
    planner::ForecastLayer& layer = layers.emplace_back();
    layer.t = j * dt;
    layer.voxel_xy = float(cloud.resolution);
    layer.voxels.reserve(cloud.points.size());
    for (const auto& p : cloud.points)
      layer.voxels.push_back({Eigen::Vector3f(p.x, p.y, p.z), p.label, p.probability});
  }
  return planner::planningSceneFromLayers(planner::PlannerParams{}.grid, layers);
}

/// Cost maps of the newest fused map, shared by every plan and check request until the next frame
/// is fused: building them (layer clouds, rasterising, summed-area tables) costs tens of ms, a
/// plan on them a few. Keyed by map version, horizon and ego size (the footprint shapes the maps).
/// One build at a time: concurrent requests for a new version wait for it instead of repeating it.
class CostMapCache {
 public:
  struct Entry {
    uint64_t version = 0;
    uint32_t steps = 0;  // as asked (0: as far as the layers reach)
    double length = 0, width = 0;
    std::shared_ptr<const planner::CostMaps> maps;
  };

  std::shared_ptr<const planner::CostMaps> get(TimeLayeredMap& map, uint32_t steps, const EgoCopy& ego,
                                               const planner::Planner& planner, std::string* error) {
    std::lock_guard lock(mutex_);
    const uint64_t version = map.version();
    for (const Entry& e : entries_)
      if (e.version == version && e.steps == steps && e.length == ego.length && e.width == ego.width) {
        return e.maps;
      }
    auto scene = sceneFromMap(map, steps, error);
    if (!scene) return nullptr;
    auto maps = planner.prepare(*scene, error);
    if (!maps) return nullptr;
    auto shared = std::make_shared<const planner::CostMaps>(std::move(*maps));
    // Entries of older versions are never asked for again.
    entries_.erase(std::remove_if(entries_.begin(), entries_.end(),
                                  [&](const Entry& e) { return e.version != version; }),
                   entries_.end());
    if (entries_.size() >= kMaxEntries) entries_.erase(entries_.begin());
    entries_.push_back({version, steps, ego.length, ego.width, shared});
    return shared;
  }

 private:
  static constexpr size_t kMaxEntries = 8;
  std::mutex mutex_;
  std::vector<Entry> entries_;
};

double speedOf(const EgoCopy& e, TimeLayeredMap& map) { return e.speed >= 0 ? e.speed : map.egoSpeed(); }

constexpr const char* kCancelledBeforeStart = "cancelled by the client before it ran";
constexpr const char* kCancelledWhileRunning = "cancelled by the client while it ran";

/// A planning request's bookkeeping: who sent it, and its entry in the server's cancel book.
RequestMeta trackedMeta(Occ4dServer& server, const RequestMeta& sender) {
  RequestMeta meta = sender;
  meta.control = server.cancels().track(meta.clientKey(), meta.seq, meta.participant);
  return meta;
}

EgoCopy egoCopy(const EgoQuery& e) { return {e.speed, e.curvature, e.length, e.width}; }

/// Called first by each planning job: a request cancelled while queued is answered "cancelled"
/// (header only) and does not run. True if it was.
template <typename ReplyMsg>
bool answeredAsCancelled(Occ4dServer& server, size_t endpoint, const RequestMeta& meta) {
  if (meta.control->start()) return false;
  ReplyMsg reply{};
  const std::string error = kCancelledBeforeStart;
  reply.header = replyHeader(meta, kCancelled, error);
  ++server.stats().cancelled_queued;
  spdlog::debug("request {} of '{}' {}", meta.seq, meta.client_id, error);
  server.reply(endpoint, meta, &reply);
  return true;
}

/// The status a finished planning job answers with (and `error` to go with it): a request
/// cancelled while it ran is answered as cancelled, whatever it found.
int32_t finishedStatus(Occ4dServer& server, const RequestMeta& meta, std::string& error) {
  if (meta.control->cancelled()) {
    error = kCancelledWhileRunning;
    ++server.stats().cancelled_running;
    spdlog::debug("request {} of '{}' {}", meta.seq, meta.client_id, error);
    return kCancelled;
  }
  if (!error.empty()) {
    ++server.stats().bad_requests;
    return kBadRequest;
  }
  return kOk;
}

}  // namespace

void registerPlanEndpoints(Occ4dServer& server, ForecastRunner* forecaster) {
  auto cache = std::make_shared<CostMapCache>();
  // ---- plan
  auto plan_ep = std::make_shared<size_t>(0);
  *plan_ep = server.addEndpoint(
      {transport::kPlanRequestTopic, &occ4d_msgs_PlanRequest_desc, transport::kPlanReplyTopic,
       &occ4d_msgs_PlanReply_desc,
       [&server, plan_ep, cache](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_PlanRequest*>(sample);
         const RequestMeta meta = trackedMeta(server, sender);
         PlanQuery q;
         const RequestVerdict v = decodePlan(req, server.config().requests, &q);
         const EgoCopy ego = egoCopy(q.ego);
         const int8_t command = q.command;
         const uint32_t steps = q.horizon_steps;  // 0: as far as the fused layers reach (<= 6)
         std::optional<planner::CostWeights> weights;
         if (q.has_weights)
           weights = planner::CostWeights{q.weights[0], q.weights[1], q.weights[2],
                                          q.weights[3], q.weights[4], q.weights[5]};
         const uint32_t top_k = q.top_k;
         return [&server, plan_ep, cache, meta, ego, command, steps, weights, top_k, pre_error = v.error]() {
           if (answeredAsCancelled<occ4d_msgs_PlanReply>(server, *plan_ep, meta)) return;
           std::string error = pre_error;
           occ4d_msgs_PlanReply reply{};
           TrajectoryMsg best;
           std::vector<TrajectoryMsg> alts;
           std::vector<occ4d_msgs_EvaluatedTrajectory> alt_msgs;
           const auto t0 = std::chrono::steady_clock::now();
           planner::PlanResult result;
           if (error.empty()) {
             try {
               const planner::Planner planner(paramsFor(ego, server.config()));
               if (auto maps = cache->get(server.map(), steps, ego, planner, &error)) {
                 planner::PlanRequest pr;
                 pr.ego = {speedOf(ego, server.map()), ego.curvature};
                 pr.command = commandOf(command);
                 pr.weights = weights;
                 pr.top_k = int(top_k);
                 result = planner.plan(*maps, pr);
                 if (!result.ok) error = result.error;
               }
             } catch (const std::exception& e) {
               error = e.what();
             }
           }
           if (error.empty()) {
             best.fill(result.best);
             alts.resize(result.alternatives.size());
             for (size_t i = 0; i < alts.size(); ++i) alts[i].fill(result.alternatives[i]);
             for (auto& a : alts) alt_msgs.push_back(a.msg);
             reply.best = best.msg;
             setSeq(reply.alternatives, alt_msgs);
             reply.candidates_sampled = uint32_t(result.candidates_sampled);
             reply.candidates_evaluated = uint32_t(result.candidates_evaluated);
           }
           const int32_t status = finishedStatus(server, meta, error);
           reply.t0 = server.map().newestStamp();
           reply.T_world_ego = transport::toMsg(server.map().newestPose());
           reply.plan_ms =
               std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
           server.stats().plan_ms.add(reply.plan_ms);
           reply.header = replyHeader(meta, status, error);
           server.reply(*plan_ep, meta, &reply);
         };
       },
       /*heavy=*/true});

  // ---- check
  auto check_ep = std::make_shared<size_t>(0);
  *check_ep = server.addEndpoint(
      {transport::kCheckRequestTopic, &occ4d_msgs_CheckRequest_desc, transport::kCheckReplyTopic,
       &occ4d_msgs_CheckReply_desc,
       [&server, check_ep, cache](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_CheckRequest*>(sample);
         const RequestMeta meta = trackedMeta(server, sender);
         CheckQuery q;
         const RequestVerdict v = decodeCheck(req, server.config().requests, &q);
         const EgoCopy ego = egoCopy(q.ego);
         std::vector<planner::Trajectory> trajectories;
         if (v) {
           trajectories.reserve(q.trajectories.size());
           for (const auto& in : q.trajectories) {
             planner::Trajectory tr;
             tr.waypoints.reserve(in.size());
             for (const auto& w : in)
               tr.waypoints.push_back({w.t, Eigen::Vector2d(w.x, w.y), w.heading, w.speed});
             trajectories.push_back(std::move(tr));
           }
         }
         const std::string pre_error = v.error;
         const double t_max = q.t_max;
         return [&server, check_ep, cache, meta, ego, trajectories, pre_error, t_max]() {
           if (answeredAsCancelled<occ4d_msgs_CheckReply>(server, *check_ep, meta)) return;
           std::string error = pre_error;
           occ4d_msgs_CheckReply reply{};
           std::vector<TrajectoryMsg> results;
           std::vector<occ4d_msgs_EvaluatedTrajectory> msgs;
           if (error.empty()) {
             const uint32_t steps = uint32_t(std::lround(t_max / server.map().params().layer_dt));
             try {
               const planner::Planner planner(paramsFor(ego, server.config()));
               if (auto maps = cache->get(server.map(), std::max(1u, steps), ego, planner, &error)) {
                 planner::CheckRequest cr;
                 cr.trajectories = trajectories;
                 cr.ego = planner::EgoState{speedOf(ego, server.map()), ego.curvature};
                 const planner::CheckResult r = planner.check(*maps, cr);
                 if (!r.ok) {
                   error = r.error;
                 } else {
                   results.resize(r.evaluations.size());
                   for (size_t i = 0; i < results.size(); ++i) results[i].fill(r.evaluations[i]);
                 }
               }
             } catch (const std::exception& e) {
               error = e.what();
             }
           }
           const int32_t status = finishedStatus(server, meta, error);
           for (auto& r : results) msgs.push_back(r.msg);
           setSeq(reply.results, msgs);
           reply.header = replyHeader(meta, status, error);
           server.reply(*check_ep, meta, &reply);
         };
       },
       /*heavy=*/true});

  // ---- rollout
  auto rollout_ep = std::make_shared<size_t>(0);
  *rollout_ep = server.addEndpoint(
      {transport::kRolloutRequestTopic, &occ4d_msgs_RolloutRequest_desc, transport::kRolloutReplyTopic,
       &occ4d_msgs_RolloutReply_desc,
       [&server, rollout_ep, forecaster](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_RolloutRequest*>(sample);
         const RequestMeta meta = trackedMeta(server, sender);
         RolloutQuery q;
         const RequestVerdict v = decodeRollout(req, server.config().requests, &q);
         const EgoCopy ego = egoCopy(q.ego);
         const int8_t command = q.command;
         const uint32_t steps = q.steps;
         const uint32_t horizon = q.horizon_steps ? q.horizon_steps : 4;
         return [&server, rollout_ep, forecaster, meta, ego, command, steps, horizon, pre_error = v.error]() {
           if (answeredAsCancelled<occ4d_msgs_RolloutReply>(server, *rollout_ep, meta)) return;
           std::string error = pre_error;
           occ4d_msgs_RolloutReply reply{};
           std::vector<TrajectoryMsg> plans;
           std::vector<occ4d_msgs_RolloutStepResult> step_msgs;
           std::vector<occ4d_msgs_PlanWaypoint> executed;
           if (error.empty() && !forecaster)
             error = "rollout needs the server's own forecaster (config forecaster is 'none')";
           std::vector<ObservedFrame> history;
           if (error.empty()) {
             history = forecaster->latestHistory();
             if (history.empty())
               error = "rollout needs observations: none received yet (publish ObservationFrames)";
           }
           planner::RolloutResult result;
           std::vector<uint32_t> voxels_per_step;
           if (error.empty()) {
             try {
               const double dt = server.config().map.layer_dt;
               // The executed steps so far, as (dx, dy) in the ego frame of the step before: with the
               // plan's own next steps this is the action condition of the next forecast (eq. 3-4).
               std::vector<Eigen::Vector2d> executed_steps;
               auto forecast_scene = [&](const planner::RolloutAction* a,
                                         std::string* err) -> std::optional<planner::PlanningScene> {
                 // A cancelled rollout stops here, before its next forecast.
                 if (meta.control->cancelled()) {
                   *err = kCancelledWhileRunning;
                   return std::nullopt;
                 }
                 ActionCondition action;
                 size_t done = 0;
                 Eigen::Isometry2d T_start_ego = Eigen::Isometry2d::Identity();
                 if (a) {
                   executed_steps.push_back(a->T_prev_ego.translation());
                   done = executed_steps.size();
                   action = a->action;
                   T_start_ego = a->T_start_ego;
                   std::vector<Eigen::Vector2d> traj = executed_steps;
                   traj.insert(traj.end(), a->action.trajectory.begin(), a->action.trajectory.end());
                   action.trajectory = traj;
                 }
                 forecast::ForecastResult fr;
                 const forecast::Horizon h{uint32_t(done + horizon), dt};
                 const auto st =
                     forecaster->forecaster().forecast(history, action, h, history.back().grid, fr);
                 if (!st.ok()) {
                   *err = "forecaster: " + st.message;
                   return std::nullopt;
                 }
                 std::vector<planner::ForecastLayer> layers;
                 uint32_t n = 0;
                 for (uint32_t j = 1; j <= horizon; ++j) {
                   layers.push_back(planner::forecastLayerFromOccupancy(
                       j * dt, fr.frame.grid, fr.frame.steps[done + j].occupancy, T_start_ego.inverse()));
                   n += uint32_t(layers.back().voxels.size());
                 }
                 voxels_per_step.push_back(n);
                 return planner::planningSceneFromLayers(planner::PlannerParams{}.grid, layers);
               };
               std::string err;
               auto initial = forecast_scene(nullptr, &err);
               if (!initial) {
                 error = err;
               } else {
                 planner::Planner planner(paramsFor(ego, server.config()));
                 planner::PlanRequest pr;
                 pr.ego = {speedOf(ego, server.map()), ego.curvature};
                 pr.command = commandOf(command);
                 result = planner.rollout(
                     *initial, pr, int(steps),
                     [&](const planner::RolloutAction& a, std::string* e) { return forecast_scene(&a, e); });
                 if (!result.ok) error = result.error;
               }
             } catch (const std::exception& e) {
               error = e.what();
             }
           }
           if (error.empty()) {
             plans.resize(result.steps.size());
             for (size_t i = 0; i < result.steps.size(); ++i) {
               plans[i].fill(result.steps[i].plan.best);
               const auto& T = result.steps[i].T_start_ego;
               step_msgs.push_back({result.steps[i].t, T.translation().x(), T.translation().y(),
                                    std::atan2(T.linear()(1, 0), T.linear()(0, 0)), plans[i].msg,
                                    i < voxels_per_step.size() ? voxels_per_step[i] : 0u});
             }
             for (const auto& w : result.executed_start)
               executed.push_back({w.t, w.p_ego.x(), w.p_ego.y(), w.heading, w.speed, false, 0.0});
           }
           const int32_t status = finishedStatus(server, meta, error);
           setSeq(reply.steps, step_msgs);
           setSeq(reply.executed, executed);
           reply.header = replyHeader(meta, status, error);
           server.reply(*rollout_ep, meta, &reply);
         };
       },
       /*heavy=*/true});

  // ---- cancel: on the query pool, so that it is not queued behind the work it cancels.
  auto cancel_ep = std::make_shared<size_t>(0);
  *cancel_ep = server.addEndpoint(
      {transport::kCancelRequestTopic, &occ4d_msgs_CancelRequest_desc, transport::kCancelReplyTopic,
       &occ4d_msgs_CancelReply_desc,
       [&server, cancel_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_CancelRequest*>(sample);
         CancelQuery q;
         const RequestVerdict v = decodeCancel(req, &q);
         const uint64_t target = q.target_seq;
         return [&server, cancel_ep, meta, target, error = v.error]() {
           occ4d_msgs_CancelReply reply{};
           CancelOutcome outcome = CancelOutcome::kNotFound;
           if (error.empty()) {
             outcome = server.cancels().cancel(meta.clientKey(), target, meta.participant);
             if (outcome == CancelOutcome::kRefused) {
               ++server.stats().cancels_refused;
               spdlog::warn(
                   "refused a cancel of request {} of '{}': it came from another participant than the "
                   "request",
                   target, meta.client_id);
             }
             spdlog::debug("'{}' cancels its request {}: {}", meta.client_id, target,
                           cancelOutcomeName(outcome));
           } else {
             ++server.stats().bad_requests;
           }
           reply.header = replyHeader(meta, error.empty() ? kOk : kBadRequest, error);
           reply.outcome = int8_t(outcome);
           server.reply(*cancel_ep, meta, &reply);
         };
       }});
}

}  // namespace occ4d::server
