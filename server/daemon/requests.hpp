#pragma once
// What each request of occ4d-server asks, as plain structs (no DDS type): the decoders of
// request_validation.hpp fill them from DDS samples, and the endpoint services (plan_service.hpp)
// take them. RequestVerdict (an occ4d::Status) is the "ok or why not" of request decoding and validation.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/server/config.hpp"

namespace occ4d::server {

/// The result of decoding or validating one request: ok, or why it is refused (the one result
/// shape, occ4d::Status; the name says what it judges).
using RequestVerdict = occ4d::Status;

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

struct BoxQuery {
  QueryWhen when;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  uint32_t max_voxels = 0;
};

struct FlowQuery {
  QueryWhen when;
  double follow_dt = 0.0;
  std::vector<Eigen::Vector3d> points;
};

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

struct CheckWaypoint {
  double t = 0, x = 0, y = 0, heading = 0, speed = 0;
};
struct CheckQuery {
  EgoQuery ego;
  std::vector<std::vector<CheckWaypoint>> trajectories;
  double t_max = 0.0;  ///< latest waypoint time (s after now)
};

struct RolloutQuery {
  EgoQuery ego;
  int8_t command = -1;
  uint32_t steps = 0;
  uint32_t horizon_steps = 0;  ///< 0 = default 4
};

struct CancelQuery {
  uint64_t target_seq = 0;
};

// ---- export and render -------------------------------------------------------------------------

struct ExportQuery {
  std::vector<int64_t> layer_keys;
  bool relative_keys = false;
  bool ego_frame = false;
  std::vector<std::string> formats;
  std::string name_prefix;
  bool stream = false;
};

struct RenderQuery {
  std::vector<int64_t> layer_keys;
  bool relative_keys = false;
  std::string mode;  ///< bev, strip or gif ("" = bev)
  double range_m = 0, px_per_m = 0;
};
/// Pixels a render of `layers` layers would draw (every frame of a strip or gif), with the
/// renderer's defaults for 0 fields; refused above limits.max_render_pixels.
RequestVerdict validateRenderSize(const RenderQuery& q, size_t layers, const RequestLimits& limits);

/// Longest string field accepted anywhere in a request (modes, formats, prefixes).
inline constexpr size_t kMaxRequestString = 256;
/// Most layer keys / formats one export or render request may list.
inline constexpr size_t kMaxRequestKeys = 1024;
inline constexpr size_t kMaxRequestFormats = 16;

}  // namespace occ4d::server
