#include "occ4d/client/client.hpp"

#include <thread>

#include "dds_util.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_plan.h"
#include "occ4d_query.h"

namespace occ4d::client {

const char* stateName(State s) {
  switch (s) {
    case State::kUnknown:
      return "unknown";
    case State::kFree:
      return "free";
    case State::kOccupied:
      return "occupied";
  }
  return "invalid";
}

namespace {

struct Reply {
  int32_t status = 0;
  std::string error;
  // One member per reply type (a std::variant of these trips a GCC 12 false -Wfree-nonheap-object).
  std::vector<OccupancyAnswer> occupancy;
  BoxAnswer box;
  std::vector<FlowAnswer> flow;
  ServerStatus status_payload;
  PlanAnswer plan;
  CheckAnswer check;
  RolloutAnswer rollout;
  int8_t cancel_outcome = -1;
};

/// CancelReply.outcome in words (proto/occ4d_plan.idl).
std::string cancelOutcomeText(int8_t outcome) {
  switch (outcome) {
    case 0:
      return "the server dropped it before it ran";
    case 1:
      return "the server stops it (it was running)";
    case 2:
      return "the server had no such request waiting (already answered, or not yet received)";
    case 3:
      return "the server refused the cancel (it came from another participant than the request)";
  }
  return "the server did not confirm the cancel";
}

Eigen::Vector3d vec(const occ4d_msgs_Vec3& v) { return {v.x, v.y, v.z}; }

PlanWaypoint waypoint(const occ4d_msgs_PlanWaypoint& w) {
  return {w.t, w.x, w.y, w.heading, w.speed, w.collision, w.clearance};
}

EvaluatedTrajectory evaluated(const occ4d_msgs_EvaluatedTrajectory& m) {
  EvaluatedTrajectory e;
  for (uint32_t i = 0; i < m.waypoints._length; ++i) e.waypoints.push_back(waypoint(m.waypoints._buffer[i]));
  e.cost = {m.cost.safety,  m.cost.headway,  m.cost.road, m.cost.volume,
            m.cost.comfort, m.cost.progress, m.cost.total};
  if (m.first_collision_t >= 0) e.first_collision_t = m.first_collision_t;
  e.candidate_index = m.candidate_index;
  return e;
}

// One reader per reply type: the wire message's payload into the caller's Reply (the header's
// status and error are the ReplyBook's).

void readOccupancy(const occ4d_msgs_OccupancyReply& m, Reply* r) {
  const uint32_t n = m.state._length;
  if (m.cls._length != n || m.probability._length != n) {
    r->status = int32_t(ReplyStatus::kServerError);
    r->error = "malformed occupancy reply: " + std::to_string(n) + " states, " +
               std::to_string(m.cls._length) + " classes, " + std::to_string(m.probability._length) +
               " probabilities";
    return;
  }
  std::vector<OccupancyAnswer> out(n);
  for (uint32_t i = 0; i < n; ++i)
    out[i] = {State(m.state._buffer[i]), m.probability._buffer[i], m.cls._buffer[i]};
  r->occupancy = std::move(out);
}

void readBox(const occ4d_msgs_BoxReply& m, Reply* r) {
  BoxAnswer b;
  b.t_abs = m.t_abs;
  b.voxel_size = m.voxel_size;
  b.truncated = m.truncated;
  for (uint32_t i = 0; i < m.voxels._length; ++i) {
    const auto& x = m.voxels._buffer[i];
    b.voxels.push_back({vec(x.center), x.probability, x.cls});
  }
  r->box = std::move(b);
}

void readFlow(const occ4d_msgs_FlowReply& m, Reply* r) {
  std::vector<FlowAnswer> out;
  for (uint32_t i = 0; i < m.results._length; ++i) {
    const auto& x = m.results._buffer[i];
    out.push_back({State(x.state), x.cls, x.probability, vec(x.flow), vec(x.velocity), x.future_valid,
                   vec(x.future_position)});
  }
  r->flow = std::move(out);
}

/// A wire sequence of per-reason counts as a map (a missing reason reads "?").
template <typename Seq>
std::map<std::string, uint64_t> byReason(const Seq& seq) {
  std::map<std::string, uint64_t> out;
  for (uint32_t i = 0; i < seq._length; ++i)
    out[seq._buffer[i].reason ? seq._buffer[i].reason : "?"] = seq._buffer[i].count;
  return out;
}

void readStatus(const occ4d_msgs_StatusReply& m, Reply* r) {
  ServerStatus s;
  s.version = m.version ? m.version : "";
  s.uptime_s = m.uptime_s;
  s.newest_stamp = m.newest_stamp;
  s.newest_T_world_ego = transport::toModel(m.newest_T_world_ego);
  s.layer_dt = m.layer_dt;
  s.resolution = m.resolution;
  s.frames_fused = m.frames_fused;
  s.frames_rejected = m.frames_rejected;
  s.observations_received = m.observations_received;
  s.queries_served = m.queries_served;
  s.cancelled_queued = m.cancelled_queued;
  s.cancelled_running = m.cancelled_running;
  s.fuse_ms_last = m.fuse_ms_last;
  s.fuse_ms_mean = m.fuse_ms_mean;
  s.forecast_ms_last = m.forecast_ms_last;
  s.requests_refused = m.requests_refused;
  s.bad_client_ids = m.bad_client_ids;
  s.worker_failures = m.worker_failures;
  s.cancels_refused = m.cancels_refused;
  s.planning_queued = m.planning_queued;
  s.planning_running = m.planning_running;
  s.queries_queued = m.queries_queued;
  s.queries_running = m.queries_running;
  s.rejected = byReason(m.rejected);
  s.heartbeats_ignored = byReason(m.heartbeats_ignored);
  for (uint32_t i = 0; i < m.layers._length; ++i) {
    const auto& l = m.layers._buffer[i];
    s.layers.push_back({l.key, l.t, l.voxels, l.coverages});
  }
  r->status_payload = std::move(s);
}

void readPlan(const occ4d_msgs_PlanReply& m, Reply* r) {
  PlanAnswer a;
  a.t0 = m.t0;
  a.T_world_ego = transport::toModel(m.T_world_ego);
  a.best = evaluated(m.best);
  for (uint32_t i = 0; i < m.alternatives._length; ++i)
    a.alternatives.push_back(evaluated(m.alternatives._buffer[i]));
  a.candidates_sampled = m.candidates_sampled;
  a.candidates_evaluated = m.candidates_evaluated;
  a.plan_ms = m.plan_ms;
  a.planner = m.planner ? m.planner : "";
  r->plan = std::move(a);
}

void readCheck(const occ4d_msgs_CheckReply& m, Reply* r) {
  for (uint32_t i = 0; i < m.results._length; ++i)
    r->check.results.push_back(evaluated(m.results._buffer[i]));
  r->check.planner = m.planner ? m.planner : "";
  r->check.learned_scores.assign(m.learned_scores._buffer,
                                 m.learned_scores._buffer + m.learned_scores._length);
}

void readRollout(const occ4d_msgs_RolloutReply& m, Reply* r) {
  for (uint32_t i = 0; i < m.steps._length; ++i) {
    const auto& st = m.steps._buffer[i];
    r->rollout.steps.push_back({st.t, st.x, st.y, st.yaw, evaluated(st.plan), st.forecast_voxels});
  }
  for (uint32_t i = 0; i < m.executed._length; ++i)
    r->rollout.executed.push_back(waypoint(m.executed._buffer[i]));
  r->rollout.planner = m.planner ? m.planner : "";
}

void readCancel(const occ4d_msgs_CancelReply& m, Reply* r) { r->cancel_outcome = m.outcome; }

}  // namespace

struct Client::Impl {
  Options options;
  std::string id;
  uint64_t session = transport::randomU64();  ///< this object's reply partition: no other process shares it
  detail::Domain domain;
  detail::Channel occupancy, box, flow, status, plan, check, rollout, cancel;
  dds_entity_t guard = 0;
  detail::ReplyBook<Reply> book{id, session};
  std::thread receiver;
  std::atomic<bool> running{true};

  explicit Impl(Options o)
      : options(detail::checkedOptions(std::move(o))),
        id(detail::checkedClientId(options)),
        domain(options, id, session) {
    occupancy = domain.channel(&occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyRequestTopic,
                               &occ4d_msgs_OccupancyReply_desc, transport::kOccupancyReplyTopic);
    box = domain.channel(&occ4d_msgs_BoxRequest_desc, transport::kBoxRequestTopic, &occ4d_msgs_BoxReply_desc,
                         transport::kBoxReplyTopic);
    flow = domain.channel(&occ4d_msgs_FlowRequest_desc, transport::kFlowRequestTopic,
                          &occ4d_msgs_FlowReply_desc, transport::kFlowReplyTopic);
    status = domain.channel(&occ4d_msgs_StatusRequest_desc, transport::kStatusRequestTopic,
                            &occ4d_msgs_StatusReply_desc, transport::kStatusReplyTopic);
    plan = domain.channel(&occ4d_msgs_PlanRequest_desc, transport::kPlanRequestTopic,
                          &occ4d_msgs_PlanReply_desc, transport::kPlanReplyTopic);
    check = domain.channel(&occ4d_msgs_CheckRequest_desc, transport::kCheckRequestTopic,
                           &occ4d_msgs_CheckReply_desc, transport::kCheckReplyTopic);
    rollout = domain.channel(&occ4d_msgs_RolloutRequest_desc, transport::kRolloutRequestTopic,
                             &occ4d_msgs_RolloutReply_desc, transport::kRolloutReplyTopic);
    cancel = domain.channel(&occ4d_msgs_CancelRequest_desc, transport::kCancelRequestTopic,
                            &occ4d_msgs_CancelReply_desc, transport::kCancelReplyTopic);
    guard = dds_create_guardcondition(domain.participant);
    detail::requireServer({&occupancy, &box, &flow, &status, &plan, &check, &rollout, &cancel}, options,
                          "occ4d-server");
    book.setServerWait(options.timeout, options.domain_id);
    receiver = std::thread([this] { receive(); });
  }

  ~Impl() {
    running = false;
    dds_set_guardcondition(guard, true);
    if (receiver.joinable()) receiver.join();
  }

  void receive() {
    const dds_entity_t ws = dds_create_waitset(domain.participant);
    dds_waitset_attach(ws, occupancy.read_condition, 0);
    dds_waitset_attach(ws, box.read_condition, 1);
    dds_waitset_attach(ws, flow.read_condition, 2);
    dds_waitset_attach(ws, status.read_condition, 3);
    dds_waitset_attach(ws, plan.read_condition, 5);
    dds_waitset_attach(ws, check.read_condition, 6);
    dds_waitset_attach(ws, rollout.read_condition, 7);
    dds_waitset_attach(ws, cancel.read_condition, 8);
    dds_waitset_attach(ws, guard, 4);
    // Each reply reader wakes the loop when a writer matches, too (see Domain::channel).
    for (const detail::Channel* c : {&occupancy, &box, &flow, &status, &plan, &check, &rollout, &cancel})
      dds_waitset_attach(ws, c->reply_reader, 9);
    while (running) {
      dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(500));
      if (!running) break;
      book.takeAll<occ4d_msgs_OccupancyReply>(occupancy, readOccupancy);
      book.takeAll<occ4d_msgs_BoxReply>(box, readBox);
      book.takeAll<occ4d_msgs_FlowReply>(flow, readFlow);
      book.takeAll<occ4d_msgs_StatusReply>(status, readStatus);
      book.takeAll<occ4d_msgs_PlanReply>(plan, readPlan);
      book.takeAll<occ4d_msgs_CheckReply>(check, readCheck);
      book.takeAll<occ4d_msgs_RolloutReply>(rollout, readRollout);
      book.takeAll<occ4d_msgs_CancelReply>(cancel, readCancel);
    }
    dds_delete(ws);
  }

  template <typename Msg>
  uint64_t send(const detail::Channel& c, Msg& msg) {
    return book.send(c, msg);
  }
  Reply wait(uint64_t seq, const char* what) { return book.wait(seq, what, options.timeout); }

  /// Asks the server to drop request `seq`; returns the server's outcome, or -1 if it did not
  /// confirm within `confirm` (0: do not wait).
  int8_t cancelRequest(uint64_t seq, std::chrono::milliseconds confirm) {
    occ4d_msgs_CancelRequest req{};
    req.target_seq = seq;
    const uint64_t cseq = book.send(cancel, req);
    if (confirm.count() == 0) {
      book.abandon(cseq);
      return -1;
    }
    Reply r;
    if (book.waitFor(cseq, confirm, nullptr, &r) != detail::ReplyBook<Reply>::WaitEnd::kReplied) return -1;
    return r.cancel_outcome;
  }

  /// The wait of a planning call: a cancelled or timed-out call asks the server to drop the work.
  Reply waitPlanning(uint64_t seq, const char* what, const CancelToken* token) {
    using End = detail::ReplyBook<Reply>::WaitEnd;
    Reply r;
    switch (book.waitFor(seq, options.timeout, token, &r)) {
      case End::kReplied:
        return detail::ReplyBook<Reply>::checked(std::move(r), what);
      case End::kTimedOut:
        cancelRequest(seq, std::chrono::milliseconds(0));
        throw detail::ReplyBook<Reply>::timedOut(seq, what, options.timeout, "; asked the server to drop it");
      case End::kCancelled:
        break;
    }
    const int8_t outcome = cancelRequest(seq, std::min(options.timeout, std::chrono::milliseconds(1000)));
    throw Error(Error::Kind::kCancelled, std::string(what) + " request " + std::to_string(seq) +
                                             " cancelled: " + cancelOutcomeText(outcome));
  }
};

Client::Client(Options options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Client::~Client() = default;

const std::string& Client::id() const { return impl_->id; }

namespace {
occ4d_msgs_QueryTime toMsg(const QueryTime& w) { return {w.t, w.relative, w.points_in_ego}; }
std::vector<occ4d_msgs_Vec3> toMsg(const std::vector<Eigen::Vector3d>& pts) {
  std::vector<occ4d_msgs_Vec3> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back({p.x(), p.y(), p.z()});
  return out;
}

/// PackedPoints (occ4d_query.idl): the origin is the points' bounding-box centre rounded to a
/// multiple of 1024 m, so points within 512 m of their frame's origin go as their own float32
/// values (what the map computes with) and farther ones as float32 offsets of at most the box's
/// half extent plus 512 m (60 um steps at 1 km). A non-finite point stays non-finite and the
/// server refuses it by its index, as before.
occ4d_msgs_Vec3 packPoints(const std::vector<Eigen::Vector3d>& pts, std::vector<float>* xyz) {
  Eigen::AlignedBox3d box;
  for (const auto& p : pts)
    if (p.allFinite()) box.extend(p);
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  if (!box.isEmpty()) origin = (box.center() / 1024.0).array().round() * 1024.0;
  xyz->resize(3 * pts.size());
  float* out = xyz->data();
  for (const auto& p : pts) {
    *out++ = float(p.x() - origin.x());
    *out++ = float(p.y() - origin.y());
    *out++ = float(p.z() - origin.z());
  }
  return {origin.x(), origin.y(), origin.z()};
}
}  // namespace

ServerStatus Client::status() {
  occ4d_msgs_StatusRequest req{};
  Reply r = impl_->wait(impl_->send(impl_->status, req), "status");
  return std::move(r.status_payload);
}

std::vector<OccupancyAnswer> Client::occupancy(const std::vector<Eigen::Vector3d>& points,
                                               const QueryTime& when) {
  occ4d_msgs_OccupancyRequest req{};
  std::vector<float> xyz;
  req.points.origin = packPoints(points, &xyz);
  req.time = toMsg(when);
  req.points.xyz._buffer = xyz.data();
  req.points.xyz._length = req.points.xyz._maximum = uint32_t(xyz.size());
  Reply r = impl_->wait(impl_->send(impl_->occupancy, req), "occupancy");
  return std::move(r.occupancy);
}

BoxAnswer Client::box(const Eigen::Vector3d& min_corner, const Eigen::Vector3d& max_corner,
                      const QueryTime& when, uint32_t max_voxels) {
  occ4d_msgs_BoxRequest req{};
  req.time = toMsg(when);
  req.min_corner = {min_corner.x(), min_corner.y(), min_corner.z()};
  req.max_corner = {max_corner.x(), max_corner.y(), max_corner.z()};
  req.max_voxels = max_voxels;
  Reply r = impl_->wait(impl_->send(impl_->box, req), "box");
  return std::move(r.box);
}

std::vector<FlowAnswer> Client::flow(const std::vector<Eigen::Vector3d>& points, const QueryTime& when,
                                     double follow_dt) {
  occ4d_msgs_FlowRequest req{};
  std::vector<occ4d_msgs_Vec3> pts = toMsg(points);
  req.time = toMsg(when);
  req.follow_dt = follow_dt;
  req.points._buffer = pts.data();
  req.points._length = req.points._maximum = uint32_t(pts.size());
  Reply r = impl_->wait(impl_->send(impl_->flow, req), "flow");
  return std::move(r.flow);
}

namespace {
occ4d_msgs_EgoInput toMsg(const EgoInput& e) { return {e.speed, e.curvature, e.length, e.width}; }
}  // namespace

PlanAnswer Client::plan(const PlanRequest& request, const CancelToken* cancel) {
  occ4d_msgs_PlanRequest req{};
  req.ego = toMsg(request.ego);
  req.command = int8_t(request.command);
  req.horizon_steps = request.horizon_steps;
  req.has_weights = request.weights.has_value();
  if (request.weights) {
    const auto& w = *request.weights;
    req.weights = {w.safety, w.headway, w.road, w.volume, w.comfort, w.progress};
  }
  req.top_k = request.top_k;
  Reply r = impl_->waitPlanning(impl_->send(impl_->plan, req), "plan", cancel);
  return std::move(r.plan);
}

CheckAnswer Client::check(const std::vector<std::vector<PlanWaypoint>>& trajectories, const EgoInput& ego,
                          const CancelToken* cancel) {
  occ4d_msgs_CheckRequest req{};
  req.ego = toMsg(ego);
  std::vector<std::vector<occ4d_msgs_PlanWaypoint>> storage(trajectories.size());
  std::vector<occ4d_msgs_TrajectoryInput> inputs(trajectories.size());
  for (size_t i = 0; i < trajectories.size(); ++i) {
    for (const auto& w : trajectories[i])
      storage[i].push_back({w.t, w.x, w.y, w.heading, w.speed, false, 0.0});
    inputs[i].waypoints._buffer = storage[i].data();
    inputs[i].waypoints._length = inputs[i].waypoints._maximum = uint32_t(storage[i].size());
  }
  req.trajectories._buffer = inputs.data();
  req.trajectories._length = req.trajectories._maximum = uint32_t(inputs.size());
  Reply r = impl_->waitPlanning(impl_->send(impl_->check, req), "check", cancel);
  return std::move(r.check);
}

RolloutAnswer Client::rollout(const EgoInput& ego, PlanCommand command, uint32_t steps,
                              uint32_t horizon_steps, const CancelToken* cancel) {
  occ4d_msgs_RolloutRequest req{};
  req.ego = toMsg(ego);
  req.command = int8_t(command);
  req.steps = steps;
  req.horizon_steps = horizon_steps;
  Reply r = impl_->waitPlanning(impl_->send(impl_->rollout, req), "rollout", cancel);
  return std::move(r.rollout);
}

}  // namespace occ4d::client
