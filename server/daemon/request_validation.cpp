#include "request_validation.hpp"

#include <cmath>
#include <cstring>

#include "occ4d/transport/participant.hpp"

namespace occ4d::server {

namespace {

bool finite3(const occ4d_msgs_Vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// Length of a C string from DDS, but counting no further than `cap` (a hostile string may be
/// megabytes long; we only need to know it is too long).
size_t boundedLength(const char* s, size_t cap) { return s ? strnlen(s, cap + 1) : 0; }

RequestVerdict copyString(const char* s, const char* what, std::string* out) {
  const size_t n = boundedLength(s, kMaxRequestString);
  if (n > kMaxRequestString)
    return Status::error(std::string(what) + " is longer than " + std::to_string(kMaxRequestString) +
                         " characters");
  out->assign(s ? s : "", n);
  for (unsigned char c : *out)
    if (c < 0x20 || c == 0x7f) return Status::error(std::string(what) + " contains a control character");
  return Status::success();
}

RequestVerdict decodeWhen(const occ4d_msgs_QueryTime& q, QueryWhen* out) {
  *out = {q.t, q.t_relative, q.points_in_ego};
  if (!std::isfinite(q.t)) return Status::error("query time t is NaN/Inf");
  // Absolute stamps are seconds; relative ones are "in t seconds". Anything beyond a year either
  // way cannot name a layer and would overflow the layer key arithmetic.
  if (std::abs(q.t) > 1e12)
    return Status::error("query time t = " + num(q.t) + " is out of range (|t| <= 1e12 s)");
  return Status::success();
}

/// Checks count and finiteness before copying the points.
RequestVerdict decodePoints(const occ4d_msgs_Vec3* p, uint32_t n, uint32_t max_points,
                            std::vector<Eigen::Vector3d>* out) {
  if (n > max_points)
    return Status::error("request has " + std::to_string(n) + " points; at most " +
                         std::to_string(max_points) + " per request (config requests.max_points)");
  if (n > 0 && !p) return Status::error("points sequence has a length but no data");
  for (uint32_t i = 0; i < n; ++i)
    if (!finite3(p[i])) return Status::error("point " + std::to_string(i) + " has a NaN/Inf coordinate");
  out->clear();
  out->reserve(n);
  for (uint32_t i = 0; i < n; ++i) out->emplace_back(p[i].x, p[i].y, p[i].z);
  return Status::success();
}

/// The same checks and messages for packed points (PackedPoints, occ4d_query.idl): point i is
/// origin + (xyz[3i], xyz[3i+1], xyz[3i+2]).
RequestVerdict decodePackedPoints(const occ4d_msgs_PackedPoints& p, uint32_t max_points,
                                  std::vector<Eigen::Vector3d>* out) {
  if (p.xyz._length % 3 != 0)
    return Status::error("points.xyz has " + std::to_string(p.xyz._length) + " values; it needs 3 per point");
  const uint32_t n = p.xyz._length / 3;
  if (n > max_points)
    return Status::error("request has " + std::to_string(n) + " points; at most " +
                         std::to_string(max_points) + " per request (config requests.max_points)");
  const float* xyz = p.xyz._buffer;
  if (n > 0 && !xyz) return Status::error("points sequence has a length but no data");
  if (!finite3(p.origin)) return Status::error("points origin has a NaN/Inf coordinate");
  // A float is finite iff its exponent bits are not all ones: one pass without branches per value.
  uint32_t bad = 0;
  for (uint32_t i = 0; i < 3 * n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &xyz[i], sizeof bits);
    bad |= uint32_t((bits & 0x7f800000u) == 0x7f800000u);
  }
  if (bad)
    for (uint32_t i = 0; i < n; ++i)
      if (!std::isfinite(xyz[3 * i]) || !std::isfinite(xyz[3 * i + 1]) || !std::isfinite(xyz[3 * i + 2]))
        return Status::error("point " + std::to_string(i) + " has a NaN/Inf coordinate");
  out->resize(n);
  const Eigen::Vector3d o(p.origin.x, p.origin.y, p.origin.z);
  for (uint32_t i = 0; i < n; ++i)
    (*out)[i] = o + Eigen::Vector3d(double(xyz[3 * i]), double(xyz[3 * i + 1]), double(xyz[3 * i + 2]));
  return Status::success();
}

EgoQuery egoOf(const occ4d_msgs_EgoInput& e) { return {e.speed, e.curvature, e.length, e.width}; }

RequestVerdict checkCommand(int8_t c) {
  if (c < -1 || c > 2)
    return Status::error("command " + std::to_string(int(c)) +
                         " is unknown: use -1 (none), 0 left, 1 forward or 2 right");
  return Status::success();
}

RequestVerdict copyKeys(const dds_sequence_int64& seq, std::vector<int64_t>* out) {
  if (seq._length > kMaxRequestKeys)
    return Status::error("request lists " + std::to_string(seq._length) + " layer keys; at most " +
                         std::to_string(kMaxRequestKeys));
  if (seq._length > 0 && !seq._buffer) return Status::error("layer_keys has a length but no data");
  out->assign(seq._buffer, seq._buffer + seq._length);
  for (int64_t k : *out)
    if (k > (int64_t(1) << 52) || k < -(int64_t(1) << 52))
      return Status::error("layer key " + std::to_string(k) + " is out of range");
  return Status::success();
}

}  // namespace

RequestVerdict validateClientId(std::string_view id) { return transport::isValidClientId(id); }

RequestVerdict decodeIdentity(const occ4d_msgs_RequestHeader& header, RequestIdentity* out) {
  const size_t n = boundedLength(header.client_id, kMaxClientIdLength);
  out->session = header.session;
  out->seq = header.seq;
  out->nonce = header.nonce;
  if (n > kMaxClientIdLength) {
    out->client_id.clear();
    return Status::error("client id is longer than " + std::to_string(kMaxClientIdLength) + " characters");
  }
  out->client_id.assign(header.client_id ? header.client_id : "", n);
  RequestVerdict v = validateClientId(out->client_id);
  if (!v.ok()) out->client_id.clear();
  return v;
}

RequestVerdict decodeOccupancy(const occ4d_msgs_OccupancyRequest& req, const RequestLimits& limits,
                               OccupancyQuery* out) {
  if (auto v = decodeWhen(req.time, &out->when); !v.ok()) return v;
  return decodePackedPoints(req.points, limits.max_points, &out->points);
}

RequestVerdict decodeBox(const occ4d_msgs_BoxRequest& req, const RequestLimits& limits, BoxQuery* out) {
  if (auto v = decodeWhen(req.time, &out->when); !v.ok()) return v;
  if (!finite3(req.min_corner) || !finite3(req.max_corner))
    return Status::error("box corner has a NaN/Inf coordinate");
  out->lo = {req.min_corner.x, req.min_corner.y, req.min_corner.z};
  out->hi = {req.max_corner.x, req.max_corner.y, req.max_corner.z};
  out->max_voxels = req.max_voxels;
  if ((out->lo.array() > out->hi.array()).any())
    return Status::error("box min_corner must not exceed max_corner on any axis");
  if (((out->hi - out->lo).array() > 1e5).any()) return Status::error("box is larger than 100 km on an axis");
  if (req.max_voxels == 0 || req.max_voxels > limits.max_box_voxels)
    return Status::error("max_voxels must be in 1.." + std::to_string(limits.max_box_voxels) +
                         " (config requests.max_box_voxels)");
  if (out->when.points_in_ego)
    return Status::error("box queries take world-frame corners (points_in_ego is not supported for boxes)");
  return Status::success();
}

RequestVerdict decodeFlow(const occ4d_msgs_FlowRequest& req, const RequestLimits& limits, FlowQuery* out) {
  if (auto v = decodeWhen(req.time, &out->when); !v.ok()) return v;
  out->follow_dt = req.follow_dt;
  if (!std::isfinite(req.follow_dt) || req.follow_dt < 0 || req.follow_dt > 10.0)
    return Status::error("follow_dt must be in [0, 10] s");
  if (req.points._length > limits.max_points)
    return decodePoints(req.points._buffer, req.points._length, limits.max_points, &out->points);
  // Following a point costs time per second followed: bound points x follow_dt before any work.
  const double point_seconds = double(req.points._length) * req.follow_dt;
  if (point_seconds > limits.max_flow_point_seconds)
    return Status::error(std::to_string(req.points._length) + " points followed for " + num(req.follow_dt) +
                         " s is " + num(point_seconds) + " point-seconds; at most " +
                         num(limits.max_flow_point_seconds) +
                         " per request (config requests.max_flow_point_seconds): send fewer points or "
                         "a shorter follow_dt, or split the request");
  return decodePoints(req.points._buffer, req.points._length, limits.max_points, &out->points);
}

RequestVerdict validateEgo(const EgoQuery& e) {
  if (!std::isfinite(e.speed) || !std::isfinite(e.curvature) || !std::isfinite(e.length) ||
      !std::isfinite(e.width))
    return Status::error("ego speed, curvature and size must be finite");
  if (e.length < 0 || e.width < 0 || e.length > 30 || e.width > 5)
    return Status::error("ego length must be in (0, 30] m and width in (0, 5] m (0 = default)");
  if (e.speed > 80)
    return Status::error("ego speed " + num(e.speed) + " m/s is above 80 m/s (< 0 = from the poses)");
  if (std::abs(e.curvature) > 1.0) return Status::error("ego curvature must be in [-1, 1] 1/m");
  return Status::success();
}

RequestVerdict decodePlan(const occ4d_msgs_PlanRequest& req, const RequestLimits& limits, PlanQuery* out) {
  out->ego = egoOf(req.ego);
  out->command = req.command;
  out->horizon_steps = req.horizon_steps;
  out->has_weights = req.has_weights;
  const double w[6] = {req.weights.safety, req.weights.headway, req.weights.road,
                       req.weights.volume, req.weights.comfort, req.weights.progress};
  std::copy(w, w + 6, out->weights);
  out->top_k = req.top_k;
  if (auto v = validateEgo(out->ego); !v.ok()) return v;
  if (auto v = checkCommand(req.command); !v.ok()) return v;
  if (req.horizon_steps > limits.max_horizon_steps)
    return Status::error("horizon_steps " + std::to_string(req.horizon_steps) + " is above " +
                         std::to_string(limits.max_horizon_steps) + " (0 = as far as the layers reach)");
  if (req.top_k > limits.max_top_k)
    return Status::error("top_k " + std::to_string(req.top_k) + " is above " +
                         std::to_string(limits.max_top_k));
  if (req.has_weights)
    for (double x : w)
      if (!std::isfinite(x) || x < 0 || x > 1e6)
        return Status::error("cost weights must be finite and in [0, 1e6]");
  return Status::success();
}

RequestVerdict decodeCheck(const occ4d_msgs_CheckRequest& req, const RequestLimits& limits, CheckQuery* out) {
  out->ego = egoOf(req.ego);
  out->trajectories.clear();
  out->t_max = 0.0;
  if (req.trajectories._length == 0) return Status::error("no trajectories to check");
  if (req.trajectories._length > limits.max_trajectories)
    return Status::error(std::to_string(req.trajectories._length) + " trajectories; at most " +
                         std::to_string(limits.max_trajectories) +
                         " per check (config requests.max_trajectories)");
  if (!req.trajectories._buffer) return Status::error("trajectories sequence has a length but no data");
  // Count first, copy after: a million waypoints are refused without being touched.
  uint64_t total = 0;
  for (uint32_t i = 0; i < req.trajectories._length; ++i)
    total += req.trajectories._buffer[i].waypoints._length;
  if (total > limits.max_check_waypoints)
    return Status::error(std::to_string(total) + " waypoints; at most " +
                         std::to_string(limits.max_check_waypoints) +
                         " per check over all trajectories (config requests.max_check_waypoints)");
  if (auto v = validateEgo(out->ego); !v.ok()) return v;
  const double horizon_s = 30.0;  // no forecast reaches further; the check needs layers up to t_max
  for (uint32_t i = 0; i < req.trajectories._length; ++i) {
    const auto& in = req.trajectories._buffer[i].waypoints;
    if (in._length > 0 && !in._buffer) return Status::error("waypoints sequence has a length but no data");
    if (in._length == 0) return Status::error("trajectory " + std::to_string(i) + " has no waypoints");
    std::vector<CheckWaypoint> tr;
    tr.reserve(in._length);
    for (uint32_t k = 0; k < in._length; ++k) {
      const auto& w = in._buffer[k];
      if (!std::isfinite(w.t) || !std::isfinite(w.x) || !std::isfinite(w.y) || !std::isfinite(w.heading) ||
          !std::isfinite(w.speed))
        return Status::error("trajectory " + std::to_string(i) + " waypoint " + std::to_string(k) +
                             " has NaN/Inf");
      if (w.t < 0 || w.t > horizon_s)
        return Status::error("trajectory " + std::to_string(i) + " waypoint " + std::to_string(k) +
                             " t = " + num(w.t) + " s; waypoint times must be in [0, 30] s after now");
      if (std::abs(w.x) > 1e4 || std::abs(w.y) > 1e4)
        return Status::error("trajectory " + std::to_string(i) + " waypoint " + std::to_string(k) +
                             " is more than 10 km from the ego");
      tr.push_back({w.t, w.x, w.y, w.heading, w.speed});
      out->t_max = std::max(out->t_max, w.t);
    }
    out->trajectories.push_back(std::move(tr));
  }
  return Status::success();
}

RequestVerdict decodeRollout(const occ4d_msgs_RolloutRequest& req, const RequestLimits& limits,
                             RolloutQuery* out) {
  out->ego = egoOf(req.ego);
  out->command = req.command;
  out->steps = req.steps;
  out->horizon_steps = req.horizon_steps;
  if (auto v = validateEgo(out->ego); !v.ok()) return v;
  if (auto v = checkCommand(req.command); !v.ok()) return v;
  if (req.steps < 1 || req.steps > limits.max_rollout_steps)
    return Status::error("steps must be in 1.." + std::to_string(limits.max_rollout_steps) +
                         " (config requests.max_rollout_steps)");
  if (req.horizon_steps > limits.max_horizon_steps)
    return Status::error("horizon_steps " + std::to_string(req.horizon_steps) + " is above " +
                         std::to_string(limits.max_horizon_steps) + " (0 = default 4)");
  return Status::success();
}

RequestVerdict decodeCancel(const occ4d_msgs_CancelRequest& req, CancelQuery* out) {
  out->target_seq = req.target_seq;
  if (req.target_seq == 0)
    return Status::error("target_seq 0 names no request (sequence numbers start at 1)");
  return Status::success();
}

RequestVerdict decodeExport(const occ4d_msgs_ExportRequest& req, const RequestLimits& /*limits*/,
                            ExportQuery* out) {
  if (auto v = copyKeys(req.layer_keys, &out->layer_keys); !v.ok()) return v;
  out->relative_keys = req.relative_keys;
  out->ego_frame = req.ego_frame;
  out->stream = req.stream;
  if (req.formats._length > kMaxRequestFormats)
    return Status::error("at most " + std::to_string(kMaxRequestFormats) + " formats per request");
  if (req.formats._length > 0 && !req.formats._buffer)
    return Status::error("formats has a length but no data");
  out->formats.clear();
  for (uint32_t i = 0; i < req.formats._length; ++i) {
    std::string f;
    if (auto v = copyString(req.formats._buffer[i], "format name", &f); !v.ok()) return v;
    out->formats.push_back(std::move(f));
  }
  if (auto v = copyString(req.name_prefix, "name_prefix", &out->name_prefix); !v.ok()) return v;
  // The export library resolves the prefix inside export_dir again (symlinks); these are the
  // plain refusals that need no file system.
  const std::string& p = out->name_prefix;
  if (!p.empty() && (p.front() == '/' || p.front() == '\\'))
    return Status::error(
        "name_prefix '" + p +
        "' is refused: it is absolute; give a relative name inside the export directory, e.g. 'run1/'");
  if (p.find('\\') != std::string::npos)
    return Status::error("name_prefix '" + p + "' is refused: it must not contain '\\'");
  for (size_t start = 0; start <= p.size();) {
    const size_t end = p.find('/', start);
    const std::string part = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (part == "..")
      return Status::error("name_prefix '" + p +
                           "' is refused: it contains '..'; it must stay inside the export directory");
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return Status::success();
}

RequestVerdict decodeRender(const occ4d_msgs_RenderRequest& req, const RequestLimits& limits,
                            RenderQuery* out) {
  if (auto v = copyKeys(req.layer_keys, &out->layer_keys); !v.ok()) return v;
  out->relative_keys = req.relative_keys;
  if (auto v = copyString(req.mode, "render mode", &out->mode); !v.ok()) return v;
  out->range_m = req.range_m;
  out->px_per_m = req.px_per_m;
  if (!out->mode.empty() && out->mode != "bev" && out->mode != "strip" && out->mode != "gif")
    return Status::error("unknown render mode '" + out->mode + "'; use bev, strip or gif");
  if (!std::isfinite(req.range_m) || !std::isfinite(req.px_per_m) || req.range_m < 0 || req.px_per_m < 0)
    return Status::error("range_m and px_per_m must be finite and >= 0 (0 = default)");
  // One layer at least is drawn: refuse a single frame that is already too big.
  return validateRenderSize(*out, 1, limits);
}

RequestVerdict validateRenderSize(const RenderQuery& q, size_t layers, const RequestLimits& limits) {
  const double range = q.range_m > 0 ? q.range_m : 51.2;  // render::RenderOptions defaults
  const double ppm = q.px_per_m > 0 ? q.px_per_m : 5.0;
  const double side = 2.0 * range * ppm;
  if (!(side >= 16 && side <= 8192))
    return Status::error("image would be " + num(side) +
                         " px wide; allowed 16..8192 (2 x range_m x px_per_m)");
  const double frames = (q.mode == "strip" || q.mode == "gif") ? double(std::max<size_t>(layers, 1)) : 1.0;
  const double pixels = side * side * frames;
  if (pixels > limits.max_render_pixels)
    return Status::error(
        "render of " + num(frames) + " layer(s) at " + num(side) + " px would draw " + num(pixels) +
        " pixels; at most " + num(limits.max_render_pixels) +
        " (config requests.max_render_pixels): lower px_per_m or range_m, or ask for fewer layers");
  return Status::success();
}

}  // namespace occ4d::server
