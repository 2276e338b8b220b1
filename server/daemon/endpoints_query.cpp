// Occupancy, box, flow and status requests.

#include <spdlog/spdlog.h>

#include <cmath>

#include "endpoints.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_query.h"

namespace occ4d::server {

namespace {

constexpr uint32_t kMaxPointsPerRequest = 100000;
constexpr uint32_t kMaxBoxVoxels = 2000000;
constexpr double kMaxFollowSeconds = 10.0;

struct QueryWhen {
  double t = 0.0;
  bool relative = true;
  bool points_in_ego = false;
};

QueryWhen copyTime(const occ4d_msgs_QueryTime& q) { return {q.t, q.t_relative, q.points_in_ego}; }

bool checkTime(const QueryWhen& w, std::string* error) {
  if (!std::isfinite(w.t)) {
    *error = "query time t is NaN/Inf";
    return false;
  }
  return true;
}

std::vector<Eigen::Vector3d> toWorld(const std::vector<Eigen::Vector3d>& pts, bool in_ego, const Eigen::Isometry3d& T_world_ego) {
  if (!in_ego) return pts;
  std::vector<Eigen::Vector3d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(T_world_ego * p);
  return out;
}

std::vector<Eigen::Vector3d> copyPoints(const occ4d_msgs_Vec3* p, uint32_t n) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(n);
  for (uint32_t i = 0; i < n; ++i) out.emplace_back(p[i].x, p[i].y, p[i].z);
  return out;
}

occ4d_msgs_Vec3 vec(const Eigen::Vector3f& v) { return {double(v.x()), double(v.y()), double(v.z())}; }

double elapsedMs(const RequestMeta& m) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - m.received).count();
}

}  // namespace

bool checkPoints(const occ4d_msgs_Vec3* points, uint32_t n, uint32_t max_points, std::string* error) {
  if (n > max_points) {
    *error = "request has " + std::to_string(n) + " points; at most " + std::to_string(max_points) + " per request";
    return false;
  }
  for (uint32_t i = 0; i < n; ++i)
    if (!std::isfinite(points[i].x) || !std::isfinite(points[i].y) || !std::isfinite(points[i].z)) {
      *error = "point " + std::to_string(i) + " has a NaN/Inf coordinate";
      return false;
    }
  return true;
}

void registerQueryEndpoints(Occ4dServer& server) {
  // ---- occupancy
  auto occupancy_ep = std::make_shared<size_t>(0);
  *occupancy_ep = server.addEndpoint(
      {transport::kOccupancyRequestTopic, &occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyReplyTopic,
       &occ4d_msgs_OccupancyReply_desc,
       [&server, occupancy_ep](const void* sample) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_OccupancyRequest*>(sample);
         RequestMeta meta = requestMeta(req.header);
         std::string error;
         std::vector<Eigen::Vector3d> points;
         const QueryWhen when = copyTime(req.time);
         if (checkPoints(req.points._buffer, req.points._length, kMaxPointsPerRequest, &error) && checkTime(when, &error))
           points = copyPoints(req.points._buffer, req.points._length);
         return [&server, occupancy_ep, meta, error, points = std::move(points), when]() {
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
           reply.header = replyHeader(meta, error.empty() ? kOk : kBadRequest, error);
           reply.t_abs = t_abs;
           setSeq(reply.results, results);
           server.reply(*occupancy_ep, meta.client_id, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       }});

  // ---- box
  auto box_ep = std::make_shared<size_t>(0);
  *box_ep = server.addEndpoint(
      {transport::kBoxRequestTopic, &occ4d_msgs_BoxRequest_desc, transport::kBoxReplyTopic, &occ4d_msgs_BoxReply_desc,
       [&server, box_ep](const void* sample) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_BoxRequest*>(sample);
         RequestMeta meta = requestMeta(req.header);
         std::string error;
         const QueryWhen when = copyTime(req.time);
         const occ4d_msgs_Vec3 corners[2] = {req.min_corner, req.max_corner};
         Eigen::Vector3d lo(req.min_corner.x, req.min_corner.y, req.min_corner.z);
         Eigen::Vector3d hi(req.max_corner.x, req.max_corner.y, req.max_corner.z);
         if (checkPoints(corners, 2, 2, &error) && checkTime(when, &error)) {
           if ((lo.array() > hi.array()).any())
             error = "box min_corner must not exceed max_corner on any axis";
           else if (req.max_voxels == 0 || req.max_voxels > kMaxBoxVoxels)
             error = "max_voxels must be in 1.." + std::to_string(kMaxBoxVoxels);
           else if (when.points_in_ego)
             error = "box queries take world-frame corners (points_in_ego is not supported for boxes)";
         }
         const uint32_t max_voxels = req.max_voxels;
         return [&server, box_ep, meta, error, lo, hi, when, max_voxels]() {
           occ4d_msgs_BoxReply reply{};
           std::vector<occ4d_msgs_BoxVoxel> voxels;
           const double t_abs = server.absoluteTime(when.t, when.relative);
           bool truncated = false;
           if (error.empty()) {
             for (const auto& v : server.map().box(Eigen::AlignedBox3d(lo, hi), t_abs, max_voxels, &truncated))
               voxels.push_back({vec(v.center_world), v.probability, v.cls});
           } else {
             ++server.stats().bad_requests;
           }
           reply.header = replyHeader(meta, error.empty() ? kOk : kBadRequest, error);
           reply.t_abs = t_abs;
           reply.voxel_size = server.config().map.resolution;
           reply.truncated = truncated;
           setSeq(reply.voxels, voxels);
           server.reply(*box_ep, meta.client_id, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       }});

  // ---- flow
  auto flow_ep = std::make_shared<size_t>(0);
  *flow_ep = server.addEndpoint(
      {transport::kFlowRequestTopic, &occ4d_msgs_FlowRequest_desc, transport::kFlowReplyTopic, &occ4d_msgs_FlowReply_desc,
       [&server, flow_ep](const void* sample) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_FlowRequest*>(sample);
         RequestMeta meta = requestMeta(req.header);
         std::string error;
         std::vector<Eigen::Vector3d> points;
         const QueryWhen when = copyTime(req.time);
         const double follow_dt = req.follow_dt;
         if (checkPoints(req.points._buffer, req.points._length, kMaxPointsPerRequest, &error) && checkTime(when, &error)) {
           if (!std::isfinite(follow_dt) || follow_dt < 0 || follow_dt > kMaxFollowSeconds)
             error = "follow_dt must be in [0, " + std::to_string(int(kMaxFollowSeconds)) + "] s";
           else
             points = copyPoints(req.points._buffer, req.points._length);
         }
         return [&server, flow_ep, meta, error, points = std::move(points), when, follow_dt]() {
           occ4d_msgs_FlowReply reply{};
           std::vector<occ4d_msgs_FlowResult> results;
           const double t_abs = server.absoluteTime(when.t, when.relative);
           if (error.empty()) {
             for (const auto& a :
                  server.map().flow(toWorld(points, when.points_in_ego, server.map().newestPose()), t_abs, follow_dt)) {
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
           reply.header = replyHeader(meta, error.empty() ? kOk : kBadRequest, error);
           reply.t_abs = t_abs;
           setSeq(reply.results, results);
           server.reply(*flow_ep, meta.client_id, &reply);
           ++server.stats().queries_served;
           server.stats().query_ms.add(elapsedMs(meta));
         };
       }});

  // ---- status
  auto status_ep = std::make_shared<size_t>(0);
  *status_ep = server.addEndpoint(
      {transport::kStatusRequestTopic, &occ4d_msgs_StatusRequest_desc, transport::kStatusReplyTopic,
       &occ4d_msgs_StatusReply_desc, [&server, status_ep](const void* sample) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_StatusRequest*>(sample);
         RequestMeta meta = requestMeta(req.header);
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
           reply.header = replyHeader(meta, kOk, error);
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
           setSeq(reply.rejected, reasons);
           setSeq(reply.layers, layers);
           server.reply(*status_ep, meta.client_id, &reply);
         };
       }});
}

}  // namespace occ4d::server
