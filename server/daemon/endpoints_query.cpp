// occupancy / box / flow / status requests, on the query pool (an occupancy query of a few points
// on the dispatch thread itself: server.cpp). The DDS side only: each request is decoded
// (request_validation.hpp), answered by QueryService (query_service.hpp: the map's answers, no
// DDS) and its answer converted into the reply (addServiceEndpoint, endpoints.hpp; status has no
// request to decode and is written out here).

#include <memory>

#include "endpoints.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_query.h"
#include "query_service.hpp"

namespace occ4d::server {

namespace {

occ4d_msgs_Vec3 vec(const Eigen::Vector3f& v) { return {double(v.x()), double(v.y()), double(v.z())}; }

/// Occupancy queries of at most this many points are answered on the dispatch thread (~0.1 us a point).
constexpr uint32_t kInlinePoints = 64;

/// Counts an answered occupancy / box / flow query (refused ones too) and its handling time.
void countServed(Occ4dServer& server, const RequestMeta& meta) {
  ++server.stats().queries_served;
  server.stats().query_ms.add(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - meta.received).count());
}

/// occupancy: state, class and probability per point at one time (a few points on the dispatch
/// thread itself).
void addOccupancyEndpoint(Occ4dServer& server, const std::shared_ptr<const QueryService>& service) {
  addServiceEndpoint(
      server,
      {transport::kOccupancyRequestTopic, &occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyReplyTopic,
       &occ4d_msgs_OccupancyReply_desc, nullptr, /*heavy=*/false,
       // A few points are answered on the dispatch thread (see EndpointSpec::answer_inline).
       [](const void* sample) {
         return static_cast<const occ4d_msgs_OccupancyRequest*>(sample)->points.xyz._length <=
                3 * kInlinePoints;
       }},
      decodeOccupancy, [service](const OccupancyQuery& q) { return service->occupancy(q); },
      [service](const OccupancyQuery& q, std::string why) { return service->refused(q, std::move(why)); },
      [&server](const OccupancyOutcome& a, const RequestMeta& meta, const auto& send) {
        const size_t n = a.results.size();
        std::vector<uint8_t> states(n), classes(n);
        std::vector<float> probabilities(n);
        for (size_t i = 0; i < n; ++i) {
          states[i] = uint8_t(a.results[i].state);
          classes[i] = a.results[i].cls;
          probabilities[i] = a.results[i].probability;
        }
        occ4d_msgs_OccupancyReply reply{};
        reply.header = replyHeader(meta, a.status, a.error);
        reply.t_abs = a.t_abs;
        setSeq(reply.state, states);
        setSeq(reply.cls, classes);
        setSeq(reply.probability, probabilities);
        send(&reply);
        countServed(server, meta);
      });
}

/// box: the occupied voxels inside an axis-aligned box at one time.
void addBoxEndpoint(Occ4dServer& server, const std::shared_ptr<const QueryService>& service) {
  addServiceEndpoint(
      server,
      {transport::kBoxRequestTopic, &occ4d_msgs_BoxRequest_desc, transport::kBoxReplyTopic,
       &occ4d_msgs_BoxReply_desc, nullptr},
      decodeBox, [service](const BoxQuery& q) { return service->box(q); },
      [service](const BoxQuery& q, std::string why) { return service->refused(q, std::move(why)); },
      [&server](const BoxOutcome& a, const RequestMeta& meta, const auto& send) {
        std::vector<occ4d_msgs_BoxVoxel> voxels;
        voxels.reserve(a.voxels.size());
        for (const auto& x : a.voxels) voxels.push_back({vec(x.center_world), x.probability, x.cls});
        occ4d_msgs_BoxReply reply{};
        reply.header = replyHeader(meta, a.status, a.error);
        reply.t_abs = a.t_abs;
        reply.voxel_size = a.voxel_size;
        reply.truncated = a.truncated;
        setSeq(reply.voxels, voxels);
        send(&reply);
        countServed(server, meta);
      });
}

/// flow: each point's flow, optionally followed over time.
void addFlowEndpoint(Occ4dServer& server, const std::shared_ptr<const QueryService>& service) {
  addServiceEndpoint(
      server,
      {transport::kFlowRequestTopic, &occ4d_msgs_FlowRequest_desc, transport::kFlowReplyTopic,
       &occ4d_msgs_FlowReply_desc, nullptr},
      decodeFlow, [service](const FlowQuery& q) { return service->flow(q); },
      [service](const FlowQuery& q, std::string why) { return service->refused(q, std::move(why)); },
      [&server](const FlowOutcome& a, const RequestMeta& meta, const auto& send) {
        std::vector<occ4d_msgs_FlowResult> results;
        results.reserve(a.results.size());
        for (const auto& f : a.results) {
          occ4d_msgs_FlowResult r{};
          r.state = uint8_t(f.at.state);
          r.cls = f.at.cls;
          r.probability = f.at.probability;
          r.flow = vec(f.at.flow_world);
          r.velocity = vec(f.velocity_world);
          r.future_valid = f.future_valid;
          r.future_position = vec(f.future_position);
          results.push_back(r);
        }
        occ4d_msgs_FlowReply reply{};
        reply.header = replyHeader(meta, a.status, a.error);
        reply.t_abs = a.t_abs;
        setSeq(reply.results, results);
        send(&reply);
        countServed(server, meta);
      });
}

/// status: the server's counters, map and layers (no request to decode). Answered on the dispatch
/// thread whenever the server answers inline at all (EndpointSpec::answer_inline: reply writer
/// matched, no frame being applied, no planning in flight), so that status still answers while
/// every query worker is busy and can say how many queries wait (queries_queued / _running).
void addStatusEndpoint(Occ4dServer& server, const std::shared_ptr<const QueryService>& service) {
  auto status_ep = std::make_shared<size_t>(0);
  *status_ep = server.addEndpoint(
      {transport::kStatusRequestTopic, &occ4d_msgs_StatusRequest_desc, transport::kStatusReplyTopic,
       &occ4d_msgs_StatusReply_desc,
       [&server, status_ep, service](const void*, const RequestMeta& meta) -> Occ4dServer::Job {
         return [&server, status_ep, service, meta]() {
           const StatusOutcome a = service->status(server.uptimeSeconds(), server.queryLoad());
           // Per-reason counts as the wire's sequences (they borrow the answer's strings).
           auto onWire = [](const std::vector<StatusOutcome::ReasonCount>& counts) {
             std::vector<occ4d_msgs_ReasonCount> out;
             for (const auto& r : counts) out.push_back({const_cast<char*>(r.reason.c_str()), r.count});
             return out;
           };
           std::vector<occ4d_msgs_ReasonCount> reasons = onWire(a.rejected);
           std::vector<occ4d_msgs_ReasonCount> ignored = onWire(a.heartbeats_ignored);
           std::vector<occ4d_msgs_LayerInfo> layers;
           for (const auto& l : a.layers)
             layers.push_back({l.key, l.t, uint64_t(l.voxels), uint32_t(l.coverages)});
           occ4d_msgs_StatusReply reply{};
           reply.header = replyHeader(meta, a.status, a.error);
           reply.version = const_cast<char*>(a.version.c_str());
           reply.uptime_s = a.uptime_s;
           reply.newest_stamp = a.newest_stamp;
           reply.newest_T_world_ego = transport::toMsg(a.newest_T_world_ego);
           reply.layer_dt = a.layer_dt;
           reply.resolution = a.resolution;
           reply.frames_fused = a.frames_fused;
           reply.frames_rejected = a.frames_rejected;
           reply.observations_received = a.observations_received;
           reply.queries_served = a.queries_served;
           reply.cancelled_queued = a.cancelled_queued;
           reply.cancelled_running = a.cancelled_running;
           reply.fuse_ms_last = a.fuse_ms_last;
           reply.fuse_ms_mean = a.fuse_ms_mean;
           reply.forecast_ms_last = a.forecast_ms_last;
           reply.requests_refused = a.requests_refused;
           reply.bad_client_ids = a.bad_client_ids;
           reply.worker_failures = a.worker_failures;
           reply.cancels_refused = a.cancels_refused;
           reply.planning_queued = a.planning_queued;
           reply.planning_running = a.planning_running;
           reply.queries_queued = a.queries_queued;
           reply.queries_running = a.queries_running;
           setSeq(reply.rejected, reasons);
           setSeq(reply.layers, layers);
           setSeq(reply.heartbeats_ignored, ignored);
           server.reply(*status_ep, meta, &reply);
         };
       },
       /*heavy=*/false, /*answer_inline=*/[](const void*) { return true; }});
}

}  // namespace

void registerQueryEndpoints(Occ4dServer& server) {
  auto service =
      std::make_shared<const QueryService>(server.map(), server.config(), server.stats(), server.cancels());
  addOccupancyEndpoint(server, service);
  addBoxEndpoint(server, service);
  addFlowEndpoint(server, service);
  addStatusEndpoint(server, service);
}

}  // namespace occ4d::server
