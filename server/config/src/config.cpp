#include "occ4d/server/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include "occ4d/forecast/learned.hpp"
#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/planner/params.hpp"

namespace occ4d::server {

namespace {

template <typename T>
Status parseScalar(const std::string& text, T* out) {
  try {
    const YAML::Node node = YAML::Load(text);
    if constexpr (std::is_same_v<T, std::string>) {
      // `--set key=` and `key:` (YAML null) mean the empty string: "none" / "the default" for the
      // keys that take one (plan_sampler, learned_model, persist.path, ...).
      if (node.IsNull()) {
        out->clear();
        return Status::success();
      }
    }
    *out = node.as<T>();
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(*out)) return Status::error("'" + text + "' is not a finite number");
    }
    return Status::success();
  } catch (const std::exception&) {
    return Status::error("'" + text + "' is not a valid " +
                         (std::is_same_v<T, bool>       ? "boolean (true/false)"
                          : std::is_integral_v<T>       ? "integer"
                          : std::is_floating_point_v<T> ? "number"
                                                        : "string"));
  }
}

template <typename T>
std::string show(const T& v) {
  std::ostringstream s;
  if constexpr (std::is_same_v<T, bool>)
    s << (v ? "true" : "false");
  else
    s << v;
  return s.str();
}

template <typename T>
ConfigKey key(std::string name, std::string description, T ServerConfig::*member) {
  return {std::move(name), std::move(description),
          [member](const ServerConfig& c) { return show(c.*member); },
          [member](ServerConfig& c, const std::string& v) { return parseScalar(v, &(c.*member)); }};
}

template <typename T>
ConfigKey key(std::string name, std::string description, std::function<T&(ServerConfig&)> ref) {
  return {std::move(name), std::move(description),
          [ref](const ServerConfig& c) { return show(ref(const_cast<ServerConfig&>(c))); },
          [ref](ServerConfig& c, const std::string& v) { return parseScalar(v, &ref(c)); }};
}

constexpr planner::PlannerProfile kPlannerProfiles[] = {planner::PlannerProfile::kLearned,
                                                        planner::PlannerProfile::kEgoSpeed,
                                                        planner::PlannerProfile::kReference};

/// "learned, ego-speed or reference".
std::string plannerNameList() {
  std::string s;
  const size_t n = std::size(kPlannerProfiles);
  for (size_t i = 0; i < n; ++i)
    s += std::string(i == 0       ? ""
                     : i + 1 == n ? " or "
                                  : ", ") +
         std::string(planner::plannerProfileName(kPlannerProfiles[i]));
  return s;
}

/// The sampler a planner profile sets (compared field by field, so that it follows params.cpp).
std::optional<planner::SamplerProfile> samplerOfProfile(planner::PlannerProfile profile) {
  planner::PlannerParams p;
  planner::applyPlannerProfile(profile, &p);
  for (planner::SamplerProfile s :
       {planner::SamplerProfile::kReference, planner::SamplerProfile::kEgoSpeed}) {
    planner::PlannerParams q = p;
    planner::applySamplerProfile(s, &q);
    if (q.accel_min == p.accel_min && q.accel_max == p.accel_max &&
        q.random_speed_probability == p.random_speed_probability)
      return s;
  }
  return std::nullopt;
}

using F = std::function<double&(ServerConfig&)>;
using FF = std::function<float&(ServerConfig&)>;
using S = std::function<size_t&(ServerConfig&)>;
using I = std::function<int&(ServerConfig&)>;
using U = std::function<uint32_t&(ServerConfig&)>;
using B = std::function<bool&(ServerConfig&)>;
using Str = std::function<std::string&(ServerConfig&)>;

// The process: DDS domain, logging, query workers.
void addServerKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("domain_id", "DDS domain id (clients must use the same)", &ServerConfig::domain_id));
  k.push_back(key("log_level", "trace, debug, info, warn or error", &ServerConfig::log_level));
  k.push_back(key("query_threads", "workers answering occupancy, box, flow and status requests",
                  &ServerConfig::query_threads));
  k.push_back(key("status_log_period_s", "seconds between one-line status logs (0 = never)",
                  &ServerConfig::status_log_period_s));
}

// The map and the fusion rule (server/core).
void addMapKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("map.resolution", "map voxel edge (m); frames of other voxel sizes are resampled",
                  F([](ServerConfig& c) -> double& { return c.map.resolution; })));
  k.push_back(key("map.layer_dt", "time layer spacing Delta (s); layer key k = round(t / Delta)",
                  F([](ServerConfig& c) -> double& { return c.map.layer_dt; })));
  k.push_back(key("map.window_radius",
                  "rolling window: horizontal radius (m) kept around the newest ego pose",
                  F([](ServerConfig& c) -> double& { return c.map.window_radius; })));
  k.push_back(key("map.history_s", "past layers older than newest stamp minus this (s) are dropped",
                  F([](ServerConfig& c) -> double& { return c.map.history_s; })));
  k.push_back(key("map.max_coverages_per_layer",
                  "frame coverages remembered per layer for implicit free space",
                  S([](ServerConfig& c) -> size_t& { return c.map.max_coverages_per_layer; })));
  k.push_back(key("map.fusion_threads", "threads fusing the layers of one frame in parallel",
                  I([](ServerConfig& c) -> int& { return c.map.fusion_threads; })));
  k.push_back(key("fusion.forgetting", "lambda in L <- clamp(lambda L + w_j logit p); older forecasts fade",
                  F([](ServerConfig& c) -> double& { return c.map.fusion.forgetting; })));
  k.push_back(key("fusion.horizon_weight", "w_0, the weight of step j = 0",
                  F([](ServerConfig& c) -> double& { return c.map.fusion.horizon_weight; })));
  k.push_back(key("fusion.horizon_decay", "w_j = w_0 * decay^j: further steps count less",
                  F([](ServerConfig& c) -> double& { return c.map.fusion.horizon_decay; })));
  k.push_back(key("fusion.clamp_min", "log-odds floor",
                  FF([](ServerConfig& c) -> float& { return c.map.fusion.clamp_min; })));
  k.push_back(key("fusion.clamp_max", "log-odds ceiling",
                  FF([](ServerConfig& c) -> float& { return c.map.fusion.clamp_max; })));
  k.push_back(key("fusion.occupied_threshold", "P(occupied) above which a voxel answers occupied",
                  FF([](ServerConfig& c) -> float& { return c.map.fusion.occupied_threshold; })));
  k.push_back(key("limits.max_steps", "most steps a forecast frame may carry",
                  S([](ServerConfig& c) -> size_t& { return c.limits.max_steps; })));
  k.push_back(key("limits.max_voxels_per_step", "most voxels one step may list",
                  S([](ServerConfig& c) -> size_t& { return c.limits.max_voxels_per_step; })));
  k.push_back(key("limits.max_total_voxels", "most voxels one frame may list in all",
                  S([](ServerConfig& c) -> size_t& { return c.limits.max_total_voxels; })));
}

// The server's own forecaster and the planner.
void addForecastAndPlanKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("forecaster",
                  "the server's own forecaster for observations, any registered one (built in: kinematic, "
                  "static, learned (the network with a kinematic fallback), learned-net (the network alone)) "
                  "or none",
                  &ServerConfig::forecaster));
  // The learned forecaster (docs/LEARNED.md).
  k.push_back(key("learned_model",
                  "ONNX model file of forecaster: learned or learned-net; empty = the model built into occ4d "
                  "(model/learned/learned.onnx)",
                  &ServerConfig::learned_model));
  k.push_back(key("forecast_history", "observed frames (h + 1) given to the forecaster",
                  &ServerConfig::forecast_history));
  k.push_back(
      key("forecast_horizon", "future steps f the forecaster produces", &ServerConfig::forecast_horizon));
  k.push_back(
      key("plan_threads", "workers for plan, check and rollout requests", &ServerConfig::plan_threads));
  k.push_back(key("plan_nice",
                  "nice increment of the planning workers (0..19): queries get the CPU first when both wait",
                  &ServerConfig::plan_nice));
  k.push_back(key("query_slice_us",
                  "scheduler time slice (us) of the threads a query crosses (DDS receive, dispatch, query "
                  "workers; 0 = the kernel's): short, they preempt planning at once when they wake",
                  &ServerConfig::query_slice_us));
  k.push_back(key("planner",
                  "planner of plan, check and rollout: " + plannerNameList() +
                      " (learned: ego-speed sampler, candidates ranked by the learned scorer after hard "
                      "safety; ego-speed and reference: cost argmin with that sampler)",
                  &ServerConfig::planner));
  k.push_back(
      key("plan_sampler",
          "overrides the sampler of the chosen planner: reference (ST-P3 speeds and accelerations) or "
          "ego-speed (candidates start at the ego's speed, a in [-3, 2] m/s^2); empty = the planner's",
          &ServerConfig::plan_sampler));
  k.push_back(key("plan_unknown_road_cost",
                  "road cost of a footprint cell of unknown ground, as a fraction of an off-road cell's "
                  "(0..1; 1 = unknown counts as off-road, 0 = free to drive)",
                  &ServerConfig::plan_unknown_road_cost));
}

// Exports and the dashboard.
void addOutputKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("export_dir", "server-side exports are written below this directory (no path escapes it)",
                  &ServerConfig::export_dir));
  k.push_back(key("auto_export_period_s", "0 = off; else every layer is exported as PCD this often (s)",
                  &ServerConfig::auto_export_period_s));
  k.push_back(key("dashboard.enabled", "serve the HTTP dashboard and /metrics",
                  B([](ServerConfig& c) -> bool& { return c.dashboard_enabled; })));
  k.push_back(key("dashboard.bind", "dashboard address (loopback by default)",
                  Str([](ServerConfig& c) -> std::string& { return c.dashboard_bind; })));
  k.push_back(key("dashboard.port", "dashboard TCP port",
                  I([](ServerConfig& c) -> int& { return c.dashboard_port; })));
}

// Request bounds (server/daemon/request_validation.hpp).
void addRequestKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("requests.max_points", "points of one occupancy or flow request",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_points; })));
  k.push_back(key("requests.max_flow_point_seconds",
                  "flow requests: points x follow_dt at most this (following a point costs time per second)",
                  F([](ServerConfig& c) -> double& { return c.requests.max_flow_point_seconds; })));
  k.push_back(key("requests.max_box_voxels", "box requests: max_voxels at most this",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_box_voxels; })));
  k.push_back(key("requests.max_trajectories", "check requests: trajectories per request",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_trajectories; })));
  k.push_back(key("requests.max_check_waypoints", "check requests: waypoints of all trajectories together",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_check_waypoints; })));
  k.push_back(key("requests.max_horizon_steps", "plan and rollout requests: horizon_steps at most this",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_horizon_steps; })));
  k.push_back(key("requests.max_rollout_steps", "rollout requests: steps at most this",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_rollout_steps; })));
  k.push_back(key("requests.max_top_k", "plan requests: top_k alternatives at most this",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.max_top_k; })));
  k.push_back(key("requests.max_render_pixels", "render requests: pixels of all frames of one image",
                  F([](ServerConfig& c) -> double& { return c.requests.max_render_pixels; })));
  k.push_back(key("requests.export_max_disk_mb",
                  "exports are refused when export_dir would exceed this many MB (0 = no bound)",
                  F([](ServerConfig& c) -> double& { return c.requests.export_max_disk_mb; })));
  k.push_back(key("requests.max_stream_mb", "streamed export and render bytes of one reply (MB)",
                  F([](ServerConfig& c) -> double& { return c.requests.max_stream_mb; })));
  k.push_back(
      key("requests.max_unacked_stream_mb",
          "streamed replies of all clients not yet acknowledged by their readers (MB); more are refused",
          F([](ServerConfig& c) -> double& { return c.requests.max_unacked_stream_mb; })));
  k.push_back(key("requests.query_queue_max",
                  "occupancy, box, flow and status requests waiting for a query worker; more are refused",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.query_queue_max; })));
  k.push_back(key("requests.plan_queue_max",
                  "plan, check, rollout, export and render requests waiting for a worker; more are refused",
                  U([](ServerConfig& c) -> uint32_t& { return c.requests.plan_queue_max; })));
}

// ROS 2 output (server/ros2, docs/PROTOCOL.md "ROS 2 output").
void addRos2Keys(std::vector<ConfigKey>& k) {
  k.push_back(key("ros2.enabled", "publish layers as ROS 2 sensor_msgs/PointCloud2 on rt/occ4d/layer_<step>",
                  B([](ServerConfig& c) -> bool& { return c.ros2_enabled; })));
  k.push_back(key("ros2.layers", "layers published: step 0 = the newest, then the future ones (1..16)",
                  I([](ServerConfig& c) -> int& { return c.ros2_layers; })));
  k.push_back(key("ros2.frame",
                  "frame of the published points: ego (frame_id occ4d_ego) or world (occ4d_world)",
                  Str([](ServerConfig& c) -> std::string& { return c.ros2_frame; })));
  k.push_back(key("ros2.rate_hz",
                  "how often (Hz) the layers are checked and the changed ones published (0.1..5)",
                  F([](ServerConfig& c) -> double& { return c.ros2_rate_hz; })));
  k.push_back(key("ros2.stamp",
                  "header.stamp: valid (each layer's own time) or issue (the present; future frames "
                  "occ4d_<frame>_plus_<ms>ms)",
                  Str([](ServerConfig& c) -> std::string& { return c.ros2_stamp; })));
  k.push_back(key("ros2.voxel_stride",
                  "PointCloud2: one point (the most probable) per stride^3 voxels; 1 = all (1..16)",
                  I([](ServerConfig& c) -> int& { return c.ros2_voxel_stride; })));
  k.push_back(key("ros2.grid",
                  "publish nav_msgs/OccupancyGrid on rt/occ4d/grid (present) and rt/occ4d/grid_future",
                  B([](ServerConfig& c) -> bool& { return c.ros2_grid; })));
  k.push_back(key("ros2.grid_t", "the future grid's time: seconds after the present, rounded to a layer",
                  F([](ServerConfig& c) -> double& { return c.ros2_grid_t; })));
  k.push_back(key("ros2.grid_size_m", "side of the square grids (m), centred on the ego",
                  F([](ServerConfig& c) -> double& { return c.ros2_grid_size_m; })));
  k.push_back(key("ros2.grid_z_min", "grids: lowest voxel centre z that counts (m, published frame)",
                  F([](ServerConfig& c) -> double& { return c.ros2_grid_z_min; })));
  k.push_back(key("ros2.grid_z_max", "grids: highest voxel centre z that counts (m, published frame)",
                  F([](ServerConfig& c) -> double& { return c.ros2_grid_z_max; })));
  k.push_back(key("ros2.octomap",
                  "publish octomap_msgs/Octomap (binary, with free space) on rt/occ4d/octomap_<step>",
                  B([](ServerConfig& c) -> bool& { return c.ros2_octomap; })));
}

// Operations: persistence, failover, DDS Security (server/persist, docs/OPERATIONS.md).
void addOperationsKeys(std::vector<ConfigKey>& k) {
  k.push_back(key("persist.path",
                  "snapshot file of the map's frames, source stamps and counters; empty = nothing kept",
                  Str([](ServerConfig& c) -> std::string& { return c.persist_path; })));
  k.push_back(key("persist.interval_s",
                  "seconds between snapshots (one more at shutdown): what a crash can lose",
                  F([](ServerConfig& c) -> double& { return c.persist_interval_s; })));
  k.push_back(key("persist.max_snapshot_mb",
                  "largest snapshot written or read (MB); a larger file at persist.path is set aside unread",
                  F([](ServerConfig& c) -> double& { return c.persist_max_snapshot_mb; })));
  k.push_back(key("failover.id", "this server's id in failover.members; empty = answer alone (no group)",
                  Str([](ServerConfig& c) -> std::string& { return c.failover_id; })));
  k.push_back(key("failover.members",
                  "the hot-standby group, id=priority[,id=priority...], alike on every member; the live "
                  "one of highest priority answers",
                  Str([](ServerConfig& c) -> std::string& { return c.failover_members; })));
  k.push_back(key("failover.lease_ms", "a group member silent this long is taken for dead (takeover time)",
                  I([](ServerConfig& c) -> int& { return c.failover_lease_ms; })));
  k.push_back(key("failover.heartbeat_ms", "how often a group member announces itself",
                  I([](ServerConfig& c) -> int& { return c.failover_heartbeat_ms; })));
  k.push_back(key("security.enabled", "DDS Security: only peers with certificates the CA signed may join",
                  B([](ServerConfig& c) -> bool& { return c.security_enabled; })));
  k.push_back(key("security.identity_ca", "identity CA certificate (PEM)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_identity_ca; })));
  k.push_back(key("security.identity_certificate", "this server's identity certificate (PEM)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_identity_certificate; })));
  k.push_back(key("security.private_key", "this server's private key (PEM)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_private_key; })));
  k.push_back(key("security.permissions_ca", "permissions CA certificate (PEM)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_permissions_ca; })));
  k.push_back(key("security.governance", "signed governance document (S/MIME)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_governance; })));
  k.push_back(key("security.permissions", "this server's signed permissions document (S/MIME)",
                  Str([](ServerConfig& c) -> std::string& { return c.security_permissions; })));
}

std::vector<ConfigKey> makeKeys() {
  std::vector<ConfigKey> k;
  addServerKeys(k);
  addMapKeys(k);
  addForecastAndPlanKeys(k);
  addOutputKeys(k);
  addRequestKeys(k);
  addRos2Keys(k);
  addOperationsKeys(k);
  return k;
}

// A config file's keys are at most a few levels deep ("map.resolution"): anything deeper is a
// mistake, or a YAML alias that refers to the map holding it (`a: &x {b: *x}`), which would
// otherwise be walked without end (issue 30 C3). Aliases are references, so a small file can
// also expand to very many values ("billion laughs"): the walk stops at kMaxConfigValues.
constexpr int kMaxConfigDepth = 8;
constexpr size_t kMaxConfigValues = 4096;

std::string yamlKind(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Sequence:
      return "a sequence";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "a value";
  }
}

Status flatten(const YAML::Node& node, const std::string& prefix, int depth,
               std::map<std::string, YAML::Node>* out) {
  if (!node.IsMap()) {
    if (out->size() >= kMaxConfigValues)
      return Status::error("more than " + std::to_string(kMaxConfigValues) +
                           " values (YAML aliases expanding?); give each key once");
    (*out)[prefix] = node;
    return Status::success();
  }
  if (depth >= kMaxConfigDepth)
    return Status::error("'" + prefix.substr(0, 200) + (prefix.size() > 200 ? "..." : "") +
                         "' is nested deeper than " + std::to_string(kMaxConfigDepth) +
                         " levels (a YAML alias that refers to the map holding it?); keys are at most "
                         "two levels deep, e.g. map.resolution");
  for (const auto& kv : node) {
    if (!kv.first.IsScalar())
      return Status::error("a key " + (prefix.empty() ? std::string() : "under '" + prefix + "' ") + "is " +
                           yamlKind(kv.first) + ", not a plain name");
    const std::string name = prefix.empty() ? kv.first.Scalar() : prefix + "." + kv.first.Scalar();
    if (Status st = flatten(kv.second, name, depth + 1, out); !st.ok()) return st;
  }
  return Status::success();
}

// A learned_model file must be a model the learned forecaster can run: read and tried here (cv::dnn
// parses it and runs it once), so that `--print-config` and startup name a bad file. Only a
// check: the server builds its forecaster from the file itself (makeForecastExtension), and
// nothing is registered process-wide.
Status checkLearnedModel(const std::string& path) {
  if (path.empty()) return Status::success();  // the built-in model
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return Status::error("learned_model '" + path + "' cannot be read (missing file or no permission)");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (auto probe = forecast::LearnedForecaster::create(bytes.str()); !probe.ok())
    return Status::error("learned_model '" + path + "': " + probe.status().message);
  return Status::success();
}

/// "kinematic, learned, learned-net, static or none": the registered forecasters.
std::string forecasterNameList() {
  std::string s;
  for (const std::string& n : forecast::forecasterNames()) s += n + ", ";
  return s.substr(0, s.size() - 2) + " or none";
}

const ConfigKey* findKey(const std::string& name) {
  for (const auto& k : configKeys())
    if (k.name == name) return &k;
  return nullptr;
}

/// A bound or a value as users write it: integers in full (268435456, not 2.68435e+08).
template <typename T>
std::string rangeText(T v) {
  if constexpr (std::is_floating_point_v<T>) {
    if (std::isfinite(v) && std::abs(v) < 1e15 && v == std::floor(v)) return std::to_string(int64_t(v));
    std::ostringstream s;
    s << v;
    return s.str();
  } else {
    return std::to_string(v);
  }
}

/// Appends "<key> must be in [lo, hi]<unit> (got v); " unless lo <= value <= hi (NaN fails).
/// `zero_means` (e.g. "off"): 0 is allowed too and the message says what it means.
template <typename T>
void checkRange(std::ostream& why, const char* key, T value, T lo, T hi, const char* unit = "",
                const char* zero_means = nullptr, const char* note = nullptr) {
  if (value >= lo && value <= hi) return;
  if (zero_means && value == T(0)) return;
  why << key << " must be ";
  if (zero_means) why << "0 (" << zero_means << ") or ";
  why << "in [" << rangeText(lo) << ", " << rangeText(hi) << "]" << unit;
  if (note) why << " (" << note << ")";
  why << " (got " << rangeText(value) << "); ";
}

}  // namespace

const std::vector<ConfigKey>& configKeys() {
  static const std::vector<ConfigKey> keys = makeKeys();
  return keys;
}

Status ServerConfig::isValid() const {
  std::ostringstream why;
  if (domain_id < 0 || domain_id > 232) why << "domain_id must be in 0..232; ";
  if (const Status st = map.isValid(); !st.ok()) why << st.message << "; ";
  // Every duration, period and size, against a range (issue 30 H2: 1e300 s overflowed the
  // waits into spinning or continuous work, and 2 * INT_MAX-ish milliseconds wrapped).
  checkRange(why, "status_log_period_s", status_log_period_s, 0.1, 86400.0, " s", "never");
  checkRange(why, "limits.max_steps", limits.max_steps, size_t(2), size_t(64));
  checkRange(why, "limits.max_voxels_per_step", limits.max_voxels_per_step, size_t(1), size_t(1) << 24);
  checkRange(why, "limits.max_total_voxels", limits.max_total_voxels, size_t(1), size_t(1) << 28);
  if (query_threads < 1 || query_threads > 64) why << "query_threads must be in 1..64; ";
  if (plan_threads < 1 || plan_threads > 64) why << "plan_threads must be in 1..64; ";
  if (plan_nice < 0 || plan_nice > 19) why << "plan_nice must be in 0..19; ";
  if (query_slice_us < 0 || query_slice_us > 100000) why << "query_slice_us must be in 0..100000; ";
  if (const auto profile = planner::plannerProfileFromName(planner); !profile) {
    why << "planner must be " << plannerNameList() << " (got '" << planner << "'); ";
  } else if (*profile == planner::PlannerProfile::kLearned) {
    // Loaded once and kept (LearnedScorer::builtin): a model that does not load stops the server
    // at startup, not each plan request.
    if (const auto scorer = planner::LearnedScorer::builtin(); !scorer.ok())
      why << "planner learned: the built-in learned planner model does not load (" << scorer.status().message
          << "); pick another planner; ";
  }
  if (!plan_sampler.empty() && !planner::samplerProfileFromName(plan_sampler))
    why << "plan_sampler must be reference, ego-speed or empty for the planner's own (got '" << plan_sampler
        << "'); ";
  if (!(plan_unknown_road_cost >= 0.0 && plan_unknown_road_cost <= 1.0))
    why << "plan_unknown_road_cost must be in [0, 1] (got " << plan_unknown_road_cost << "); ";
  const std::vector<std::string> forecasters = forecast::forecasterNames();
  if (forecaster != "none" &&
      std::find(forecasters.begin(), forecasters.end(), forecaster) == forecasters.end())
    why << "forecaster must be " << forecasterNameList() << " (got '" << forecaster << "'); ";
  if (forecaster == "learned" || forecaster == "learned-net") {
    if (const Status st = checkLearnedModel(learned_model); !st.ok()) why << st.message << "; ";
  }
  if (forecast_history < 1 || forecast_history > 16) why << "forecast_history must be in 1..16; ";
  if (forecast_horizon < 1 || size_t(forecast_horizon) + 1 > limits.max_steps)
    why << "forecast_horizon must be >= 1 and < limits.max_steps; ";
  static const char* levels[] = {"trace", "debug", "info", "warn", "error"};
  bool level_ok = false;
  for (const char* l : levels) level_ok |= log_level == l;
  if (!level_ok) why << "log_level must be trace, debug, info, warn or error; ";
  if (dashboard_port < 1 || dashboard_port > 65535) why << "dashboard.port must be in 1..65535; ";
  if (ros2_layers < 1 || ros2_layers > 16) why << "ros2.layers must be in 1..16; ";
  if (ros2_frame != "ego" && ros2_frame != "world")
    why << "ros2.frame must be ego or world (got '" << ros2_frame << "'); ";
  checkRange(why, "ros2.rate_hz", ros2_rate_hz, 0.1, 5.0, " Hz");
  if (ros2_stamp != "valid" && ros2_stamp != "issue")
    why << "ros2.stamp must be valid or issue (got '" << ros2_stamp << "'); ";
  checkRange(why, "ros2.voxel_stride", ros2_voxel_stride, 1, 16);
  checkRange(why, "ros2.grid_t", ros2_grid_t, 0.0, 3600.0, " s");
  checkRange(why, "ros2.grid_size_m", ros2_grid_size_m, 1.0, 2000.0, " m");
  if (!(ros2_grid_z_min < ros2_grid_z_max)) why << "ros2.grid_z_min must be below ros2.grid_z_max; ";
  checkRange(why, "auto_export_period_s", auto_export_period_s, 0.5, 86400.0, " s", "off");
  if (export_dir.empty()) why << "export_dir must not be empty; ";
  const RequestLimits& r = requests;
  checkRange(why, "requests.max_points", r.max_points, 1u, 10'000'000u);
  checkRange(why, "requests.max_flow_point_seconds", r.max_flow_point_seconds, 0.0, 1e9, " s");
  checkRange(why, "requests.max_box_voxels", r.max_box_voxels, 1u, 100'000'000u);
  checkRange(why, "requests.max_trajectories", r.max_trajectories, 1u, 4096u);
  checkRange(why, "requests.max_check_waypoints", r.max_check_waypoints, 2u, 1'000'000u);
  checkRange(why, "requests.max_horizon_steps", r.max_horizon_steps, 1u, 64u);
  checkRange(why, "requests.max_rollout_steps", r.max_rollout_steps, 1u, 1000u);
  checkRange(why, "requests.max_top_k", r.max_top_k, 1u, 1024u);
  checkRange(why, "requests.max_render_pixels", r.max_render_pixels, 256.0, double(1 << 28));
  checkRange(why, "requests.export_max_disk_mb", r.export_max_disk_mb, 0.0, double(1 << 24), " MB", nullptr,
             "0 = no bound");
  if (!(r.max_unacked_stream_mb >= r.max_stream_mb && r.max_unacked_stream_mb <= double(1 << 20)))
    why << "requests.max_unacked_stream_mb must be in [requests.max_stream_mb, 1048576] MB (got "
        << r.max_unacked_stream_mb << "); ";
  checkRange(why, "requests.query_queue_max", r.query_queue_max, 1u, 100'000u);
  checkRange(why, "requests.plan_queue_max", r.plan_queue_max, 1u, 100'000u);
  if (!(requests.max_stream_mb > 0 && requests.max_stream_mb <= 1024))
    why << "requests.max_stream_mb must be in (0, 1024] MB (got " << requests.max_stream_mb << "); ";
  // ---- operations
  checkRange(why, "persist.interval_s", persist_interval_s, 0.1, 86400.0, " s");
  checkRange(why, "persist.max_snapshot_mb", persist_max_snapshot_mb, 1.0, double(1 << 20), " MB");
  if (!failover_id.empty() || !failover_members.empty()) {
    const StatusOr<std::map<std::string, int>> members = parseFailoverMembers(failover_members);
    if (!members.ok())
      why << members.status().message << "; ";
    else if (!members->count(failover_id))
      why << "failover.id must name one of failover.members (got '" << printableFailoverId(failover_id)
          << "'); ";
  }
  checkRange(why, "failover.heartbeat_ms", failover_heartbeat_ms, 10, 60'000, " ms");
  // In 64 bits: 2 * a heartbeat near INT_MAX wrapped negative and let any lease pass.
  checkRange(why, "failover.lease_ms", int64_t(failover_lease_ms),
             2 * int64_t(std::clamp(failover_heartbeat_ms, 10, 60'000)), int64_t(600'000), " ms", nullptr,
             "at least 2 * failover.heartbeat_ms");
  if (security_enabled)
    for (const auto& [name, value] : {std::pair{"identity_ca", &security_identity_ca},
                                      {"identity_certificate", &security_identity_certificate},
                                      {"private_key", &security_private_key},
                                      {"permissions_ca", &security_permissions_ca},
                                      {"governance", &security_governance},
                                      {"permissions", &security_permissions}})
      if (value->empty()) why << "security.enabled needs security." << name << " (a file path); ";
  const std::string s = why.str();
  if (s.empty()) return Status::success();
  return Status::error(s.substr(0, s.size() - 2));
}

std::string ServerConfig::defaultPlannerName() {
  return std::string(planner::plannerProfileName(planner::kDefaultPlannerProfile));
}

double ServerConfig::defaultUnknownRoadCost() { return planner::PlannerParams{}.unknown_road_cost; }

std::string plannerDescription(const ServerConfig& config) {
  const auto profile = planner::plannerProfileFromName(config.planner);
  const auto sampler = planner::samplerProfileFromName(config.plan_sampler);
  if (profile && sampler && samplerOfProfile(*profile) != sampler)
    return config.planner + ", " + config.plan_sampler + " sampler";
  return config.planner;
}

Status loadConfigFile(const std::string& path, ServerConfig* config) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& e) {
    return Status::error("cannot read config '" + path + "': " + e.what());
  }
  if (root.IsNull()) return Status::success();
  if (!root.IsMap()) return Status::error("config '" + path + "' must be a YAML map of keys");
  std::map<std::string, YAML::Node> flat;
  if (Status st = flatten(root, "", 0, &flat); !st.ok())
    return Status::error("config '" + path + "': " + st.message);
  for (const auto& [name, node] : flat) {
    const ConfigKey* k = findKey(name);
    if (!k)
      return Status::error("config '" + path + "': unknown key '" + name +
                           "' (see occ4d-server --print-config for all keys)");
    // Every key takes one scalar (or nothing); a sequence could even hold itself (`&y [*y]`),
    // which YAML::Dump below would write out without end.
    if (!node.IsScalar() && !node.IsNull())
      return Status::error("config '" + path + "': " + name + ": expected one value, got " + yamlKind(node));
    if (const Status st = k->set(*config, YAML::Dump(node)); !st.ok())
      return Status::error("config '" + path + "': " + name + ": " + st.message);
  }
  return Status::success();
}

/// A failover id as it may be shown in a message (an id comes from the config or from a peer),
/// between '...': so the quote is escaped too, and a cut shows a bare "...".
std::string printableFailoverId(const std::string& id) {
  return printableId(id, PrintableIdStyle{kMaxFailoverIdLength, '\'', false});
}

bool isValidFailoverId(const std::string& id) {
  if (id.empty() || id.size() > kMaxFailoverIdLength) return false;
  for (const char c : id)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) return false;
  return true;
}

StatusOr<std::map<std::string, int>> parseFailoverMembers(const std::string& members) {
  const auto bad = [&](const std::string& why) {
    return Status::error(
        "failover.members must be id=priority[,id=priority...] (ids of letters, digits, "
        "'.', '_', '-', at most " +
        std::to_string(kMaxFailoverIdLength) + " characters; priorities 1..1000000): " + why);
  };
  std::map<std::string, int> out;
  if (members.empty()) return bad("empty");
  size_t begin = 0;
  for (;;) {
    const size_t end = std::min(members.find(',', begin), members.size());
    std::string item = members.substr(begin, end - begin);
    item.erase(0, std::min(item.find_first_not_of(' '), item.size()));  // "a=2, b=1" too
    item.erase(item.find_last_not_of(' ') + 1);
    const size_t eq = item.find('=');
    if (eq == std::string::npos) return bad("'" + printableFailoverId(item) + "' has no '='");
    const std::string id = item.substr(0, eq), prio = item.substr(eq + 1);
    if (!isValidFailoverId(id)) return bad("bad id '" + printableFailoverId(id) + "'");
    if (prio.empty() || prio.size() > 7 ||
        !std::all_of(prio.begin(), prio.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return bad("bad priority '" + printableFailoverId(prio) + "' of " + id);
    const int p = std::stoi(prio);
    if (p < 1 || p > 1'000'000) return bad("priority " + prio + " of " + id + " out of range");
    if (!out.emplace(id, p).second) return bad(id + " given twice");
    if (end == members.size()) break;
    begin = end + 1;
  }
  return out;
}

Status applyOverride(const std::string& assignment, ServerConfig* config) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos) return Status::error("override '" + assignment + "' must look like key=value");
  const std::string name = assignment.substr(0, eq), value = assignment.substr(eq + 1);
  const ConfigKey* k = findKey(name);
  if (!k) return Status::error("unknown config key '" + name + "' (see occ4d-server --print-config)");
  if (const Status st = k->set(*config, value); !st.ok()) return Status::error(name + ": " + st.message);
  return Status::success();
}

std::string dumpConfig(const ServerConfig& config) {
  std::ostringstream out;
  for (const auto& k : configKeys())
    out << k.name << ": " << k.get(config) << "  # " << k.description << "\n";
  return out.str();
}

std::string configReferenceMarkdown() {
  const ServerConfig defaults;
  std::ostringstream out;
  out << "| key | default | meaning |\n|---|---|---|\n";
  for (const auto& k : configKeys())
    out << "| `" << k.name << "` | `" << k.get(defaults) << "` | " << k.description << " |\n";
  return out.str();
}

}  // namespace occ4d::server
