#pragma once
// The fuzzers' seeds, generated from code (nothing binary is committed): good and bent frames
// and one or more requests of every request topic, each as the little-endian CDR its topic
// carries. make_seeds.cpp writes them for the in-process libFuzzer targets; occ4d_fuzz_peer
// mutates them and sends them to a running server over DDS.

#include <dds/dds.h>

#include <string>
#include <vector>

#include "../robustness/raw_frames.hpp"
#include "cdr.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d_export.h"
#include "occ4d_plan.h"
#include "occ4d_query.h"

namespace occ4d::fuzz {

/// One seed: which topic it goes to, the topic's type, and the sample's CDR.
struct Seed {
  std::string name;
  std::string topic;
  const dds_topic_descriptor_t* desc = nullptr;
  std::vector<uint8_t> cdr;
};

/// A request topic of occ4d and its type (replies are read by header only).
struct RequestTopic {
  const char* topic;
  const dds_topic_descriptor_t* desc;
  const char* reply_topic;
  const dds_topic_descriptor_t* reply_desc;
};

inline const std::vector<RequestTopic>& requestTopics() {
  using namespace transport;
  static const std::vector<RequestTopic> topics = {
      {kOccupancyRequestTopic, &occ4d_msgs_OccupancyRequest_desc, kOccupancyReplyTopic,
       &occ4d_msgs_OccupancyReply_desc},
      {kBoxRequestTopic, &occ4d_msgs_BoxRequest_desc, kBoxReplyTopic, &occ4d_msgs_BoxReply_desc},
      {kFlowRequestTopic, &occ4d_msgs_FlowRequest_desc, kFlowReplyTopic, &occ4d_msgs_FlowReply_desc},
      {kStatusRequestTopic, &occ4d_msgs_StatusRequest_desc, kStatusReplyTopic, &occ4d_msgs_StatusReply_desc},
      {kPlanRequestTopic, &occ4d_msgs_PlanRequest_desc, kPlanReplyTopic, &occ4d_msgs_PlanReply_desc},
      {kCheckRequestTopic, &occ4d_msgs_CheckRequest_desc, kCheckReplyTopic, &occ4d_msgs_CheckReply_desc},
      {kRolloutRequestTopic, &occ4d_msgs_RolloutRequest_desc, kRolloutReplyTopic,
       &occ4d_msgs_RolloutReply_desc},
      {kCancelRequestTopic, &occ4d_msgs_CancelRequest_desc, kCancelReplyTopic, &occ4d_msgs_CancelReply_desc},
      {kExportRequestTopic, &occ4d_msgs_ExportRequest_desc, kExportReplyTopic, &occ4d_msgs_ExportReply_desc},
      {kRenderRequestTopic, &occ4d_msgs_RenderRequest_desc, kRenderReplyTopic, &occ4d_msgs_RenderReply_desc},
  };
  return topics;
}

/// The client id and session every request seed carries.
inline constexpr const char* kSeedClientId = "fuzz-client";
inline constexpr uint64_t kSeedSession = 1;

inline hostile::RawForecast smallForecast() {
  hostile::RawForecast f;
  f.grid = {-4, -4, -1, 0.5f, 0.5f, 0.5f, 16, 16, 4};
  for (uint32_t j = 0; j < 3; ++j)
    f.steps.push_back(
        {j, 0.1f, {{5 + j, 4, 0.9f, 0.1f, 0, 0}, {70, 1, 0.6f, 0, 0, 0}, {300 + j, 9, 0.99f, 0, 0.2f, 0}}});
  return f;
}

/// Good and bent ForecastFrames and ObservationFrames (each a hostile-frame corpus case in miniature).
inline std::vector<Seed> frameSeeds() {
  std::vector<std::pair<std::string, hostile::RawForecast>> forecasts;
  forecasts.emplace_back("good", smallForecast());
  auto bend = [&](const std::string& name, auto&& f) {
    auto r = smallForecast();
    f(r);
    forecasts.emplace_back(name, std::move(r));
  };
  bend("coarse_grid", [](auto& r) { r.grid = {-51.2f, -51.2f, -5, 0.512f, 0.512f, 0.5f, 200, 200, 16}; });
  bend("yawed", [](auto& r) { r.pose = {10, 5, 0, 0.9238795, 0, 0, 0.3826834}; });
  bend("pitched", [](auto& r) { r.pose = {0, 0, 0, 0.9961947, 0.0871557, 0, 0}; });
  bend("grid_2e30", [](auto& r) { r.grid.nx = r.grid.ny = 1u << 30; });
  bend("voxel_100m", [](auto& r) { r.grid.voxel_x = r.grid.voxel_y = r.grid.voxel_z = 100; });
  bend("quaternion_2", [](auto& r) { r.pose.qw = 2; });
  bend("stamp_1e30", [](auto& r) { r.stamp = 1e30; });
  bend("duplicate", [](auto& r) { r.steps[0].voxels.push_back(r.steps[0].voxels[0]); });
  bend("no_steps", [](auto& r) { r.steps.clear(); });
  bend("all_free", [](auto& r) {
    for (auto& s : r.steps) s.voxels.clear();
  });
  std::vector<Seed> seeds;
  for (auto& [name, r] : forecasts)
    seeds.push_back({"forecast_" + name, transport::kForecastTopic, &occ4d_msgs_ForecastFrame_desc,
                     encode(occ4d_msgs_ForecastFrame_desc, r.sample())});
  hostile::RawObservation o;
  o.grid = {-4, -4, -1, 0.5f, 0.5f, 0.5f, 16, 16, 4};
  o.voxels = {{5, 4, 0.9f, 0, 0, 0}, {6, 4, 0.9f, 0, 0, 0}};
  seeds.push_back({"observation_good", transport::kObservationTopic, &occ4d_msgs_ObservationFrame_desc,
                   encode(occ4d_msgs_ObservationFrame_desc, o.sample())});
  o.grid.nx = 65535;
  o.grid.ny = 65535;
  seeds.push_back({"observation_grid_65535", transport::kObservationTopic, &occ4d_msgs_ObservationFrame_desc,
                   encode(occ4d_msgs_ObservationFrame_desc, o.sample())});
  return seeds;
}

/// One zeroed request of every topic (with its header), then typed ones with points,
/// trajectories, formats and modes, so that mutations start past the first checks.
inline std::vector<Seed> requestSeeds() {
  std::vector<Seed> seeds;
  char client_id[] = "fuzz-client";
  const occ4d_msgs_RequestHeader header{client_id, kSeedSession, /*seq=*/1, /*nonce=*/0};
  for (const RequestTopic& t : requestTopics()) {
    std::vector<uint8_t> storage(t.desc->m_size, 0);
    // Every request type starts with its RequestHeader {client_id, session, seq, nonce}.
    *reinterpret_cast<occ4d_msgs_RequestHeader*>(storage.data()) = header;
    seeds.push_back({std::string(t.topic) + "_empty", t.topic, t.desc, encode(*t.desc, storage.data())});
  }
  auto add = [&](const std::string& name, const dds_topic_descriptor_t& desc, const char* topic,
                 const void* s) {
    seeds.push_back({name, topic, &desc, encode(desc, s)});
  };
  using namespace transport;
  std::vector<occ4d_msgs_Vec3> points = {{40, 0, -1}, {52, 0, -1}, {0, 0, 0}};
  std::vector<float> packed;  // the same points as an occupancy request packs them (PackedPoints)
  for (const auto& p : points) packed.insert(packed.end(), {float(p.x), float(p.y), float(p.z)});
  {
    occ4d_msgs_OccupancyRequest r{};
    r.header = header;
    r.time = {1.5, true, false};
    r.points.xyz = {uint32_t(packed.size()), uint32_t(packed.size()), packed.data(), false};
    add("occupancy_points", occ4d_msgs_OccupancyRequest_desc, kOccupancyRequestTopic, &r);
    r.points.origin = {1024, -2048, 0};  // far from the world origin: offsets from it
    add("occupancy_origin", occ4d_msgs_OccupancyRequest_desc, kOccupancyRequestTopic, &r);
  }
  {
    occ4d_msgs_FlowRequest r{};
    r.header = header;
    r.time = {0, true, false};
    r.follow_dt = 1.5;
    r.points = {uint32_t(points.size()), uint32_t(points.size()), points.data(), false};
    add("flow_follow", occ4d_msgs_FlowRequest_desc, kFlowRequestTopic, &r);
  }
  {
    occ4d_msgs_BoxRequest r{};
    r.header = header;
    r.min_corner = {-5, -5, -2};
    r.max_corner = {5, 5, 2};
    r.max_voxels = 1000;
    add("box_10m", occ4d_msgs_BoxRequest_desc, kBoxRequestTopic, &r);
  }
  {
    occ4d_msgs_PlanRequest r{};
    r.header = header;
    r.ego = {5.0, 0.01, 0, 0};
    r.command = 1;
    r.horizon_steps = 4;
    r.has_weights = true;
    r.weights = {1, 0.5, 1, 0.2, 0.1, 0.3};
    r.top_k = 3;
    add("plan_weights", occ4d_msgs_PlanRequest_desc, kPlanRequestTopic, &r);
  }
  std::vector<occ4d_msgs_PlanWaypoint> waypoints;
  for (int i = 0; i <= 6; ++i) waypoints.push_back({0.5 * i, 2.5 * i, 0.1 * i, 0.02 * i, 5, false, 0});
  occ4d_msgs_TrajectoryInput trajectory{};
  trajectory.waypoints = {uint32_t(waypoints.size()), uint32_t(waypoints.size()), waypoints.data(), false};
  {
    occ4d_msgs_CheckRequest r{};
    r.header = header;
    r.ego = {5.0, 0, 0, 0};
    r.trajectories = {1, 1, &trajectory, false};
    add("check_one", occ4d_msgs_CheckRequest_desc, kCheckRequestTopic, &r);
  }
  {
    occ4d_msgs_RolloutRequest r{};
    r.header = header;
    r.ego = {5.0, 0, 0, 0};
    r.command = 1;
    r.steps = 3;
    r.horizon_steps = 4;
    add("rollout_3", occ4d_msgs_RolloutRequest_desc, kRolloutRequestTopic, &r);
  }
  {
    occ4d_msgs_CancelRequest r{};
    r.header = header;
    r.target_seq = 1;
    add("cancel_1", occ4d_msgs_CancelRequest_desc, kCancelRequestTopic, &r);
  }
  {
    char pcd[] = "pcd", ot[] = "ot", prefix[] = "fuzz/";
    char* formats[] = {pcd, ot};
    int64_t keys[] = {0, 1};
    occ4d_msgs_ExportRequest r{};
    r.header = header;
    r.layer_keys = {2, 2, keys, false};
    r.relative_keys = true;
    r.formats = {2, 2, formats, false};
    r.name_prefix = prefix;
    add("export_files", occ4d_msgs_ExportRequest_desc, kExportRequestTopic, &r);
    r.stream = true;
    r.formats = {1, 1, formats, false};
    add("export_stream", occ4d_msgs_ExportRequest_desc, kExportRequestTopic, &r);
  }
  {
    char strip[] = "strip";
    occ4d_msgs_RenderRequest r{};
    r.header = header;
    r.mode = strip;
    r.range_m = 20;
    r.px_per_m = 4;
    add("render_strip", occ4d_msgs_RenderRequest_desc, kRenderRequestTopic, &r);
  }
  return seeds;
}

}  // namespace occ4d::fuzz
