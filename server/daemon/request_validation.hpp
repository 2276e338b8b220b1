#pragma once
// Request decoding and validation of every occ4d-server endpoint, as plain functions without DDS
// calls: a decode* function reads a DDS request sample (the generated C struct; no DDS runtime is
// touched), checks sizes BEFORE copying anything out of it, copies what the job needs into a
// plain struct and validates it. Each returns a RequestVerdict: ok, or the reason the request is
// refused (sent back to the client in the reply's error). Unit tests and libFuzzer targets call
// these directly (tests/robustness, fuzz/); the endpoints call exactly these, so what is tested
// is what the server does. Names here are kept stable for the fuzz targets.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "occ4d/server/config.hpp"
#include "occ4d_export.h"
#include "occ4d_plan.h"
#include "occ4d_query.h"

namespace occ4d::server {

/// The result of decoding or validating one request: ok, or why it is refused.
struct RequestVerdict {
  bool ok = true;
  std::string error;  ///< what is wrong and what to change; empty when ok
  static RequestVerdict pass() { return {}; }
  static RequestVerdict refuse(std::string why) { return {false, std::move(why)}; }
  explicit operator bool() const { return ok; }
};

// ---- client identity ---------------------------------------------------------------------------

/// Longest client id accepted (it becomes part of a DDS partition name).
inline constexpr size_t kMaxClientIdLength = 128;  // = transport::kMaxClientIdLength

/// Client ids: 1..kMaxClientIdLength characters of [A-Za-z0-9._-], not starting with '.', no "..".
/// So no partition wildcard (* ? [ ] \), no path separator, no "../", no control bytes.
RequestVerdict validateClientId(std::string_view id);

/// Who sent a request, copied from its RequestHeader (client_id is checked before it is copied:
/// an over-long id is not copied whole).
struct RequestIdentity {
  std::string client_id;
  uint64_t session = 0;  ///< the client process's random session (part of its reply partition)
  uint64_t seq = 0;
  uint64_t nonce = 0;  ///< random per request; the reply echoes it
};
RequestVerdict decodeIdentity(const occ4d_msgs_RequestHeader& header, RequestIdentity* out);

// ---- queries -----------------------------------------------------------------------------------

struct QueryWhen {
  double t = 0.0;
  bool relative = true;
  bool points_in_ego = false;
};

struct OccupancyQuery {
  QueryWhen when;
  std::vector<Eigen::Vector3d> points;
};
RequestVerdict decodeOccupancy(const occ4d_msgs_OccupancyRequest& req, const RequestLimits& limits,
                               OccupancyQuery* out);

struct BoxQuery {
  QueryWhen when;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  uint32_t max_voxels = 0;
};
RequestVerdict decodeBox(const occ4d_msgs_BoxRequest& req, const RequestLimits& limits, BoxQuery* out);

struct FlowQuery {
  QueryWhen when;
  double follow_dt = 0.0;
  std::vector<Eigen::Vector3d> points;
};
RequestVerdict decodeFlow(const occ4d_msgs_FlowRequest& req, const RequestLimits& limits, FlowQuery* out);

// ---- planning ----------------------------------------------------------------------------------

struct EgoQuery {
  double speed = -1, curvature = 0, length = 0, width = 0;
};
RequestVerdict validateEgo(const EgoQuery& ego);

struct PlanQuery {
  EgoQuery ego;
  int8_t command = -1;
  uint32_t horizon_steps = 0;
  bool has_weights = false;
  double weights[6] = {0, 0, 0, 0, 0, 0};  ///< safety, headway, road, volume, comfort, progress
  uint32_t top_k = 0;
};
RequestVerdict decodePlan(const occ4d_msgs_PlanRequest& req, const RequestLimits& limits, PlanQuery* out);

struct CheckWaypoint {
  double t = 0, x = 0, y = 0, heading = 0, speed = 0;
};
struct CheckQuery {
  EgoQuery ego;
  std::vector<std::vector<CheckWaypoint>> trajectories;
  double t_max = 0.0;  ///< latest waypoint time (s after now)
};
RequestVerdict decodeCheck(const occ4d_msgs_CheckRequest& req, const RequestLimits& limits, CheckQuery* out);

struct RolloutQuery {
  EgoQuery ego;
  int8_t command = -1;
  uint32_t steps = 0;
  uint32_t horizon_steps = 0;  ///< 0 = default 4
};
RequestVerdict decodeRollout(const occ4d_msgs_RolloutRequest& req, const RequestLimits& limits,
                             RolloutQuery* out);

struct CancelQuery {
  uint64_t target_seq = 0;
};
RequestVerdict decodeCancel(const occ4d_msgs_CancelRequest& req, CancelQuery* out);

// ---- export and render -------------------------------------------------------------------------

struct ExportQuery {
  std::vector<int64_t> layer_keys;
  bool relative_keys = false;
  bool ego_frame = false;
  std::vector<std::string> formats;
  std::string name_prefix;
  bool stream = false;
};
RequestVerdict decodeExport(const occ4d_msgs_ExportRequest& req, const RequestLimits& limits,
                            ExportQuery* out);

struct RenderQuery {
  std::vector<int64_t> layer_keys;
  bool relative_keys = false;
  std::string mode;  ///< bev, strip or gif ("" = bev)
  double range_m = 0, px_per_m = 0;
};
RequestVerdict decodeRender(const occ4d_msgs_RenderRequest& req, const RequestLimits& limits,
                            RenderQuery* out);
/// Pixels a render of `layers` layers would draw (every frame of a strip or gif), with the
/// renderer's defaults for 0 fields; refused above limits.max_render_pixels.
RequestVerdict validateRenderSize(const RenderQuery& q, size_t layers, const RequestLimits& limits);

/// Longest string field accepted anywhere in a request (modes, formats, prefixes).
inline constexpr size_t kMaxRequestString = 256;
/// Most layer keys / formats one export or render request may list.
inline constexpr size_t kMaxRequestKeys = 1024;
inline constexpr size_t kMaxRequestFormats = 16;

}  // namespace occ4d::server
