#pragma once
// occ4d-server configuration: one struct with every default, and one table of keys from which
// YAML loading, `--set key=value` overrides, `--print-config` and docs/CONFIGURATION.md's table
// all come (a test checks docs/CONFIGURATION.md against the table).

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

/// Bounds of one request, checked before any work or allocation (server/daemon/request_validation.hpp;
/// docs/PROTOCOL.md's request table). Keys requests.*.
struct RequestLimits {
  uint32_t max_points = 100000;           ///< points of one occupancy or flow request
  double max_flow_point_seconds = 20000;  ///< flow: points x follow_dt (each point is followed that long)
  uint32_t max_box_voxels = 2000000;      ///< box: max_voxels
  uint32_t max_trajectories = 64;         ///< check: trajectories
  uint32_t max_check_waypoints = 4096;    ///< check: waypoints of all trajectories together
  uint32_t max_horizon_steps = 12;        ///< plan, rollout: future layers a plan looks at
  uint32_t max_rollout_steps = 20;        ///< rollout: steps
  uint32_t max_top_k = 64;                ///< plan: alternatives returned
  double max_render_pixels = 70e6;   ///< render: pixels of all frames of one image (one 8192 px BEV fits)
  double export_max_disk_mb = 2048;  ///< export: total size of export_dir after a request (0 = unbounded)
  double max_stream_mb = 64;         ///< streamed export / render bytes of one reply
  /// streamed export / render bytes of all sessions whose readers have not acknowledged them yet
  double max_unacked_stream_mb = 256;
  uint32_t query_queue_max = 256;  ///< occupancy / box / flow / status requests waiting for a worker
  uint32_t plan_queue_max = 64;    ///< plan / check / rollout / export / render requests waiting
};

struct ServerConfig {
  int domain_id = 0;                  ///< DDS domain
  std::string log_level = "info";     ///< trace, debug, info, warn, error
  int query_threads = 2;              ///< workers answering occupancy / box / flow / status
  double status_log_period_s = 10.0;  ///< how often a one-line status is logged (0 = never)
  MapParams map;
  FrameLimits limits;

  // The server's own forecaster (observations in, forecasts fused).
  /// A registered forecaster (forecast::forecasterNames(): kinematic, static, learned,
  /// learned-net, ...), or none (external forecasts only).
  std::string forecaster = "kinematic";
  /// ONNX file for `forecaster: learned` / `learned-net`; empty = the model built into occ4d.
  /// isValid() tries it (a missing or malformed file is a config error); the server builds its
  /// forecaster from it.
  std::string learned_model;
  int forecast_history = 3;  ///< observed frames (h + 1) the forecaster gets
  int forecast_horizon = 4;  ///< future steps f it produces

  // Planner service.
  int plan_threads = 1;  ///< workers for plan / check / rollout
  /// Nice increment of the planning workers: on a busy machine the scheduler then runs query
  /// workers first, so planning load costs occupancy queries less latency (0 = same priority).
  int plan_nice = 5;
  /// Scheduler time slice (us) of the threads a query crosses (DDS receive, dispatch, query
  /// workers); 0 = the kernel's default. Short, a waking query thread preempts a planning
  /// worker at once instead of waiting for its slice to end (Linux >= 6.12, no privilege).
  int query_slice_us = 100;
  /// The planner of plan / check / rollout (occ4d::planner::PlannerProfile: a sampler and a
  /// scorer): "learned" (ego-speed sampler, learned scorer), "ego-speed" or "reference" (cost
  /// argmin). The default is the planner library's kDefaultPlannerProfile.
  std::string planner = defaultPlannerName();
  /// Overrides the sampler of the chosen planner: "reference" (docs/DESIGN.md, ST-P3) or "ego-speed"
  /// (every candidate starts at the ego's speed, a in [-3, 2] m/s^2; occ4d::planner::SamplerProfile).
  /// Empty = the planner's own sampler.
  std::string plan_sampler;
  /// Road safety of a footprint cell whose ground is unknown, as a fraction of an off-road cell's
  /// (occ4d::planner::PlannerParams::unknown_road_cost).
  double plan_unknown_road_cost = defaultUnknownRoadCost();

  // Export.
  std::string export_dir = "occ4d-export";  ///< every server-side export is written below this
  double auto_export_period_s = 0.0;        ///< 0 = off; else export all layers as PCD this often

  // Dashboard.
  bool dashboard_enabled = false;
  std::string dashboard_bind = "127.0.0.1";
  int dashboard_port = 8088;

  // Request bounds (robustness; keys requests.*).
  RequestLimits requests;
  // ROS 2 output (server/ros2): layers as sensor_msgs/PointCloud2 on rt/occ4d/layer_<step>.
  bool ros2_enabled = false;
  int ros2_layers = 6;               ///< steps published: 0 = the newest layer, 1.. future ones
  std::string ros2_frame = "ego";    ///< "ego" (newest ego frame) or "world"
  double ros2_rate_hz = 2.0;         ///< how often the layers are checked and changed ones go out
  std::string ros2_stamp = "valid";  ///< "valid" (each layer's own time) or "issue" (the present)
  int ros2_voxel_stride = 1;         ///< PointCloud2: one point per stride^3 voxels (1 = every voxel)
  bool ros2_grid = false;            ///< nav_msgs/OccupancyGrid of the present and of ros2.grid_t
  double ros2_grid_t = 1.0;          ///< the future grid's time: seconds after the present
  double ros2_grid_size_m = 40.0;    ///< the grids' side (m), centred on the ego
  double ros2_grid_z_min = -2.0;     ///< height band of the projection, in the published frame (m)
  double ros2_grid_z_max = 3.0;
  bool ros2_octomap = false;  ///< octomap_msgs/Octomap (binary, with free space) per published layer
  // Operations (server/persist, failover, DDS Security; docs/OPERATIONS.md).
  std::string persist_path;         ///< snapshot file; empty = nothing is kept across restarts
  double persist_interval_s = 5.0;  ///< seconds between snapshots (one more at shutdown)
  /// Largest snapshot file written or read (MB): a larger one is refused unread at startup
  /// (a huge or endless file at persist.path), and not written.
  double persist_max_snapshot_mb = 1024;
  /// This server's id in failover.members; empty = not a failover group member (answers alone).
  std::string failover_id;
  /// Every member of the failover group, "id=priority[,id=priority...]", configured alike on all
  /// of them (parseFailoverMembers): heartbeats of other ids or other priorities are ignored.
  std::string failover_members;
  int failover_lease_ms = 400;      ///< a silent peer is taken for dead after this
  int failover_heartbeat_ms = 100;  ///< how often a group member announces itself
  bool security_enabled = false;    ///< DDS Security (authentication, access control, encryption)
  std::string security_identity_ca, security_identity_certificate, security_private_key;
  std::string security_permissions_ca, security_governance, security_permissions;

  Status isValid() const;

  /// planner::plannerProfileName(planner::kDefaultPlannerProfile).
  static std::string defaultPlannerName();
  /// planner::PlannerParams{}.unknown_road_cost.
  static double defaultUnknownRoadCost();
};

/// What the configured planner is called in replies and logs: the `planner` name, and the
/// plan_sampler override when it names another sampler than the planner's own, e.g.
/// "learned, reference sampler".
std::string plannerDescription(const ServerConfig& config);

/// The longest failover member id, and the characters an id may have (letters, digits, '.', '_', '-').
inline constexpr size_t kMaxFailoverIdLength = 64;
bool isValidFailoverId(const std::string& id);
/// Any text (a failover id from the config or a peer) as it may go into a log line or message:
/// bytes other than printable ASCII, '\\' and '\'' as \xNN, at most kMaxFailoverIdLength
/// characters of it and then "...".
std::string printableFailoverId(const std::string& id);
/// failover.members ("a=2,b=1": ids as isValidFailoverId, priorities 1..1000000, each id once) as a
/// map id -> priority; why not otherwise.
StatusOr<std::map<std::string, int>> parseFailoverMembers(const std::string& members);

struct ConfigKey {
  std::string name;  ///< dotted YAML path, e.g. "map.resolution"
  std::string description;
  std::function<std::string(const ServerConfig&)> get;
  /// Parses `value` (YAML scalar text) into the config; why not on bad input.
  std::function<Status(ServerConfig&, const std::string& value)> set;
};

const std::vector<ConfigKey>& configKeys();

/// Loads YAML (unknown keys are errors, so typos don't pass silently).
Status loadConfigFile(const std::string& path, ServerConfig* config);
/// Applies "key=value".
Status applyOverride(const std::string& assignment, ServerConfig* config);
/// The whole config as YAML, every key with its current value.
std::string dumpConfig(const ServerConfig& config);
/// Markdown table of every key with its default and description.
std::string configReferenceMarkdown();

}  // namespace occ4d::server
