// plan / check / rollout requests, answered on the planning worker pool so that planning never
// holds up occupancy queries, and cancel, on the query pool. The DDS side only: each request is
// decoded (request_validation.hpp), answered by PlanService (plan_service.hpp: the planner on the
// fused map, no DDS) and its answer converted into the reply.

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <memory>

#include "endpoints.hpp"
#include "forecast_runner.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_plan.h"
#include "plan_service.hpp"

namespace occ4d::server {

namespace {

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

/// A planning request's bookkeeping: who sent it, and its entry in the server's cancel book.
RequestMeta trackedMeta(Occ4dServer& server, const RequestMeta& sender) {
  RequestMeta meta = sender;
  meta.control = server.cancels().track(meta.clientKey(), meta.seq, meta.participant);
  return meta;
}

/// Called first by each planning job: a request cancelled while queued is answered "cancelled"
/// (header only) and does not run. True if it was.
template <typename ReplyMsg>
bool answeredAsCancelled(Occ4dServer& server, size_t endpoint, const RequestMeta& meta) {
  if (meta.control->start()) return false;
  ReplyMsg reply{};
  const std::string error = kCancelledBeforeStart;
  reply.header = replyHeader(meta, ReplyStatus::kCancelled, error);
  ++server.stats().cancelled_queued;
  spdlog::debug("request {} of '{}' {}", meta.seq, meta.client_id, error);
  server.reply(endpoint, meta, &reply);
  return true;
}

/// Counts a finished planning answer: cancelled while it ran, or refused (bad request or not
/// ready, as export counts them).
void count(Occ4dServer& server, const RequestMeta& meta, const ServiceStatus& a) {
  if (a.status == ReplyStatus::kCancelled) {
    ++server.stats().cancelled_running;
    spdlog::debug("request {} of '{}' {}", meta.seq, meta.client_id, a.error);
  } else if (!a.ok()) {
    ++server.stats().bad_requests;
  }
}

/// Records a planning request's latency, receipt to reply written (its wait in the queue included).
void timed(LatencyWindow& window, const RequestMeta& meta) {
  window.add(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - meta.received).count());
}

/// plan: the best of the sampled candidates on the fused map (and its alternatives), on the
/// planning pool.
void addPlanEndpoint(Occ4dServer& server, const std::shared_ptr<const PlanService>& service) {
  auto plan_ep = std::make_shared<size_t>(0);
  *plan_ep = server.addEndpoint(
      {transport::kPlanRequestTopic, &occ4d_msgs_PlanRequest_desc, transport::kPlanReplyTopic,
       &occ4d_msgs_PlanReply_desc,
       [&server, plan_ep, service](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const RequestMeta meta = trackedMeta(server, sender);
         PlanQuery q;
         RequestVerdict v =
             decodePlan(*static_cast<const occ4d_msgs_PlanRequest*>(sample), server.config().requests, &q);
         return [&server, plan_ep, service, meta, q, v]() {
           if (answeredAsCancelled<occ4d_msgs_PlanReply>(server, *plan_ep, meta)) return;
           const PlanOutcome a = v.ok() ? service->plan(q, meta.control.get())
                                        : service->refusedPlan(v.message, meta.control.get());
           count(server, meta, a);
           server.stats().plan_ms.add(a.plan_ms);
           occ4d_msgs_PlanReply reply{};
           TrajectoryMsg best;
           std::vector<TrajectoryMsg> alts;
           std::vector<occ4d_msgs_EvaluatedTrajectory> alt_msgs;
           if (a.ok()) {
             best.fill(a.result.best);
             alts.resize(a.result.alternatives.size());
             for (size_t i = 0; i < alts.size(); ++i) alts[i].fill(a.result.alternatives[i]);
             for (auto& alt : alts) alt_msgs.push_back(alt.msg);
             reply.best = best.msg;
             setSeq(reply.alternatives, alt_msgs);
             reply.candidates_sampled = uint32_t(a.result.candidates_sampled);
             reply.candidates_evaluated = uint32_t(a.result.candidates_evaluated);
           }
           reply.t0 = a.t0;
           reply.T_world_ego = transport::toMsg(a.T_world_ego);
           reply.plan_ms = a.plan_ms;
           reply.planner = const_cast<char*>(a.planner.c_str());
           reply.header = replyHeader(meta, a.status, a.error);
           server.reply(*plan_ep, meta, &reply);
           timed(server.stats().plan_request_ms, meta);
         };
       },
       /*heavy=*/true});
}

/// check: client trajectories scored against the fused map, on the planning pool.
void addCheckEndpoint(Occ4dServer& server, const std::shared_ptr<const PlanService>& service) {
  auto check_ep = std::make_shared<size_t>(0);
  *check_ep = server.addEndpoint(
      {transport::kCheckRequestTopic, &occ4d_msgs_CheckRequest_desc, transport::kCheckReplyTopic,
       &occ4d_msgs_CheckReply_desc,
       [&server, check_ep, service](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const RequestMeta meta = trackedMeta(server, sender);
         auto q = std::make_shared<CheckQuery>();
         RequestVerdict v = decodeCheck(*static_cast<const occ4d_msgs_CheckRequest*>(sample),
                                        server.config().requests, q.get());
         return [&server, check_ep, service, meta, q, v]() {
           if (answeredAsCancelled<occ4d_msgs_CheckReply>(server, *check_ep, meta)) return;
           const CheckOutcome a = v.ok() ? service->check(*q, meta.control.get())
                                         : PlanService::refused<CheckOutcome>(v.message, meta.control.get());
           count(server, meta, a);
           occ4d_msgs_CheckReply reply{};
           std::vector<TrajectoryMsg> results(a.evaluations.size());
           std::vector<occ4d_msgs_EvaluatedTrajectory> msgs;
           for (size_t i = 0; i < results.size(); ++i) {
             results[i].fill(a.evaluations[i]);
             msgs.push_back(results[i].msg);
           }
           setSeq(reply.results, msgs);
           std::vector<double> scores = a.learned_scores;
           setSeq(reply.learned_scores, scores);
           reply.planner = const_cast<char*>(a.planner.c_str());
           reply.header = replyHeader(meta, a.status, a.error);
           server.reply(*check_ep, meta, &reply);
           timed(server.stats().check_request_ms, meta);
         };
       },
       /*heavy=*/true});
}

/// rollout: plan, forecast for the planned action and plan again, step by step, on the planning pool.
void addRolloutEndpoint(Occ4dServer& server, const std::shared_ptr<const PlanService>& service) {
  auto rollout_ep = std::make_shared<size_t>(0);
  *rollout_ep = server.addEndpoint(
      {transport::kRolloutRequestTopic, &occ4d_msgs_RolloutRequest_desc, transport::kRolloutReplyTopic,
       &occ4d_msgs_RolloutReply_desc,
       [&server, rollout_ep, service](const void* sample, const RequestMeta& sender) -> Occ4dServer::Job {
         const RequestMeta meta = trackedMeta(server, sender);
         RolloutQuery q;
         RequestVerdict v = decodeRollout(*static_cast<const occ4d_msgs_RolloutRequest*>(sample),
                                          server.config().requests, &q);
         return [&server, rollout_ep, service, meta, q, v]() {
           if (answeredAsCancelled<occ4d_msgs_RolloutReply>(server, *rollout_ep, meta)) return;
           const RolloutOutcome a = v.ok()
                                        ? service->rollout(q, meta.control.get())
                                        : PlanService::refused<RolloutOutcome>(v.message, meta.control.get());
           count(server, meta, a);
           occ4d_msgs_RolloutReply reply{};
           std::vector<TrajectoryMsg> plans;
           std::vector<occ4d_msgs_RolloutStepResult> step_msgs;
           std::vector<occ4d_msgs_PlanWaypoint> executed;
           if (a.ok()) {
             const auto& steps = a.result.steps;
             plans.resize(steps.size());
             for (size_t i = 0; i < steps.size(); ++i) {
               plans[i].fill(steps[i].plan.best);
               const auto& T = steps[i].T_start_ego;
               step_msgs.push_back({steps[i].t, T.translation().x(), T.translation().y(),
                                    std::atan2(T.linear()(1, 0), T.linear()(0, 0)), plans[i].msg,
                                    i < a.forecast_voxels.size() ? a.forecast_voxels[i] : 0u});
             }
             for (const auto& w : a.result.executed_start)
               executed.push_back({w.t, w.p_ego.x(), w.p_ego.y(), w.heading, w.speed, false, 0.0});
           }
           setSeq(reply.steps, step_msgs);
           setSeq(reply.executed, executed);
           reply.planner = const_cast<char*>(a.planner.c_str());
           reply.header = replyHeader(meta, a.status, a.error);
           server.reply(*rollout_ep, meta, &reply);
           timed(server.stats().rollout_request_ms, meta);
         };
       },
       /*heavy=*/true});
}

/// cancel: on the query pool, so that it is not queued behind the work it cancels.
void addCancelEndpoint(Occ4dServer& server) {
  auto cancel_ep = std::make_shared<size_t>(0);
  *cancel_ep = server.addEndpoint(
      {transport::kCancelRequestTopic, &occ4d_msgs_CancelRequest_desc, transport::kCancelReplyTopic,
       &occ4d_msgs_CancelReply_desc,
       [&server, cancel_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_CancelRequest*>(sample);
         CancelQuery q;
         const RequestVerdict v = decodeCancel(req, &q);
         const uint64_t target = q.target_seq;
         return [&server, cancel_ep, meta, target, error = v.message]() {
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
           reply.header =
               replyHeader(meta, error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest, error);
           reply.outcome = int8_t(outcome);
           server.reply(*cancel_ep, meta, &reply);
         };
       }});
}

}  // namespace

void registerPlanEndpoints(Occ4dServer& server, ForecastRunner* forecaster) {
  PlanService::Forecasting forecasting;
  if (forecaster) {
    forecasting.forecaster = &forecaster->forecaster();
    forecasting.history = [forecaster] { return forecaster->latestHistory(); };
  }
  auto service = std::make_shared<const PlanService>(server.map(), server.config(), std::move(forecasting));
  addPlanEndpoint(server, service);
  addCheckEndpoint(server, service);
  addRolloutEndpoint(server, service);
  addCancelEndpoint(server);
}

}  // namespace occ4d::server
