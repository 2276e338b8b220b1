// Occupancy, box, flow and status requests.

#include <spdlog/spdlog.h>

#include <cmath>

#include "endpoints.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_query.h"

namespace occ4d::server {

namespace {

std::vector<Eigen::Vector3d> toWorld(const std::vector<Eigen::Vector3d>& pts, bool in_ego,
                                     const Eigen::Isometry3d& T_world_ego) {
  if (!in_ego) return pts;
  std::vector<Eigen::Vector3d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(T_world_ego * p);
  return out;
}

occ4d_msgs_Vec3 vec(const Eigen::Vector3f& v) { return {double(v.x()), double(v.y()), double(v.z())}; }

/// Occupancy queries of at most this many points are answered on the dispatch thread (~0.1 us a point).
constexpr uint32_t kInlinePoints = 64;

double elapsedMs(const RequestMeta& m) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - m.received).count();
}

}  // namespace

void registerQueryEndpoints(Occ4dServer& server) {
  // ---- occupancy
  auto occupancy_ep = std::make_shared<size_t>(0);
  *occupancy_ep = server.addEndpoint(
      {transport::kOccupancyRequestTopic, &occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyReplyTopic,
       &occ4d_msgs_OccupancyReply_desc,
       [&server, occupancy_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_OccupancyRequest*>(sample);
         OccupancyQuery q;
         const RequestVerdict v = decodeOccupancy(req, server.config().requests, &q);
         return [&server, occupancy_ep, meta, error = v.error, points = std::move(q.points),
                 when = q.when]() {
           occ4d_msgs_OccupancyReply reply{};
           std::vector<occ4d_msgs_OccupancyResult> results;
           const double t_abs = server.absoluteTime(when.t, when.relative);
           if (error.empty()) {
             const auto answers =
                 server.map().query(toWorld(points, when.points_in_ego, server.map().newestPose()), t_abs);
             results.reserve(answers.size());
             for (const auto& a : answers) results.push_back({uint8_t(a.state), a.cls, a.probability});
           } else {
             ++server.stats().bad_requests;
           }
           reply.header =
               replyHeader(meta, error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest, error);
           reply.t_abs = t_abs;
           setSeq(reply.results, results);
           server.reply(*occupancy_ep, meta, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       },
       false,
       // A few points are answered on the dispatch thread (see EndpointSpec::answer_inline).
       [](const void* sample) {
         return static_cast<const occ4d_msgs_OccupancyRequest*>(sample)->points._length <= kInlinePoints;
       }});

  // ---- box
  auto box_ep = std::make_shared<size_t>(0);
  *box_ep = server.addEndpoint(
      {transport::kBoxRequestTopic, &occ4d_msgs_BoxRequest_desc, transport::kBoxReplyTopic,
       &occ4d_msgs_BoxReply_desc,
       [&server, box_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_BoxRequest*>(sample);
         BoxQuery q;
         const RequestVerdict v = decodeBox(req, server.config().requests, &q);
         return [&server, box_ep, meta, error = v.error, lo = q.lo, hi = q.hi, when = q.when,
                 max_voxels = q.max_voxels]() {
           occ4d_msgs_BoxReply reply{};
           std::vector<occ4d_msgs_BoxVoxel> voxels;
           const double t_abs = server.absoluteTime(when.t, when.relative);
           bool truncated = false;
           if (error.empty()) {
             for (const auto& v :
                  server.map().box(Eigen::AlignedBox3d(lo, hi), t_abs, max_voxels, &truncated))
               voxels.push_back({vec(v.center_world), v.probability, v.cls});
           } else {
             ++server.stats().bad_requests;
           }
           reply.header =
               replyHeader(meta, error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest, error);
           reply.t_abs = t_abs;
           reply.voxel_size = server.config().map.resolution;
           reply.truncated = truncated;
           setSeq(reply.voxels, voxels);
           server.reply(*box_ep, meta, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       }});

  // ---- flow
  auto flow_ep = std::make_shared<size_t>(0);
  *flow_ep = server.addEndpoint(
      {transport::kFlowRequestTopic, &occ4d_msgs_FlowRequest_desc, transport::kFlowReplyTopic,
       &occ4d_msgs_FlowReply_desc,
       [&server, flow_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_FlowRequest*>(sample);
         FlowQuery q;
         const RequestVerdict v = decodeFlow(req, server.config().requests, &q);
         return [&server, flow_ep, meta, error = v.error, points = std::move(q.points), when = q.when,
                 follow_dt = q.follow_dt]() {
           occ4d_msgs_FlowReply reply{};
           std::vector<occ4d_msgs_FlowResult> results;
           const double t_abs = server.absoluteTime(when.t, when.relative);
           if (error.empty()) {
             for (const auto& a : server.map().flow(
                      toWorld(points, when.points_in_ego, server.map().newestPose()), t_abs, follow_dt)) {
               occ4d_msgs_FlowResult r{};
               r.state = uint8_t(a.at.state);
               r.cls = a.at.cls;
               r.probability = a.at.probability;
               r.flow = vec(a.at.flow_world);
               r.velocity = vec(a.velocity_world);
               r.future_valid = a.future_valid;
               r.future_position = vec(a.future_position);
               results.push_back(r);
             }
           } else {
             ++server.stats().bad_requests;
           }
           reply.header =
               replyHeader(meta, error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest, error);
           reply.t_abs = t_abs;
           setSeq(reply.results, results);
           server.reply(*flow_ep, meta, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       }});

  // ---- status
  auto status_ep = std::make_shared<size_t>(0);
  *status_ep = server.addEndpoint(
      {transport::kStatusRequestTopic, &occ4d_msgs_StatusRequest_desc, transport::kStatusReplyTopic,
       &occ4d_msgs_StatusReply_desc,
       [&server, status_ep](const void*, const RequestMeta& meta) -> Occ4dServer::Job {
         return [&server, status_ep, meta]() {
           occ4d_msgs_StatusReply reply{};
           const std::string error, version = "occ4d " OCC4D_VERSION;
           ServerStats& st = server.stats();
           std::vector<std::string> reason_names;
           std::vector<occ4d_msgs_ReasonCount> reasons;
           for (size_t r = 1; r < size_t(RejectReason::kCount); ++r)
             reason_names.emplace_back(reasonName(RejectReason(r)));
           for (size_t r = 1; r < size_t(RejectReason::kCount); ++r)
             reasons.push_back({const_cast<char*>(reason_names[r - 1].c_str()), st.rejected[r].load()});
           std::vector<occ4d_msgs_LayerInfo> layers;
           for (const auto& l : server.map().layers())
             layers.push_back({l.key, l.t, uint64_t(l.voxels), uint32_t(l.coverages)});
           reply.header = replyHeader(meta, ReplyStatus::kOk, error);
           reply.version = const_cast<char*>(version.c_str());
           reply.uptime_s = server.uptimeSeconds();
           reply.newest_stamp = server.map().newestStamp();
           reply.newest_T_world_ego = transport::toMsg(server.map().newestPose());
           reply.layer_dt = server.config().map.layer_dt;
           reply.resolution = server.config().map.resolution;
           reply.frames_fused = st.frames_fused.load();
           reply.frames_rejected = st.totalRejected();
           reply.observations_received = st.observations_received.load();
           reply.queries_served = st.queries_served.load();
           reply.cancelled_queued = st.cancelled_queued.load();
           reply.cancelled_running = st.cancelled_running.load();
           reply.fuse_ms_last = st.fuse_ms.last();
           reply.fuse_ms_mean = st.fuse_ms.mean();
           reply.forecast_ms_last = st.forecast_ms.last();
           reply.requests_refused = st.bad_requests.load();
           reply.bad_client_ids = st.bad_client_ids.load();
           reply.worker_failures = st.worker_failures.load();
           reply.cancels_refused = st.cancels_refused.load();
           const auto [queued, running] = server.cancels().queuedAndRunning();
           reply.planning_queued = uint32_t(queued);
           reply.planning_running = uint32_t(running);
           setSeq(reply.rejected, reasons);
           setSeq(reply.layers, layers);
           server.reply(*status_ep, meta, &reply);
         };
       }});
}

}  // namespace occ4d::server
