#pragma once
// A procedural driving scene in a flat world frame (x, y on the ground, z up, ground at z = 0):
// road geometry (straight, curve or four-way intersection) with lanes and sidewalks, terrain and
// parking lots beside it, buildings, vegetation, poles, barriers and cones, and agents that move
// on their own: vehicles following lanes with IDM car-following (braking for whatever is on their
// path, the ego included), lane changes, turns at the intersection, a red light for the crossing
// road; pedestrians walking the sidewalks or crossing; cyclists at the kerb; parked cars.
// The ego follows a route with a speed profile and brakes for what is ahead like the others.
//
// Everything is drawn from one Rng, in a fixed order, so a seed fixes the scene.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/sim/rng.hpp"

namespace occ4d::sim {

/// Sidewalks are raised above the road by this kerb (m).
constexpr double kSidewalkKerb = 0.15;

enum class RoadLayout : uint8_t { kStraight = 0, kCurve = 1, kIntersection = 2 };
std::string layoutName(RoadLayout l);
std::optional<RoadLayout> layoutFromName(const std::string& name);

/// How the scene's traffic is drawn. kRealSpan widens the default mix to cover both real
/// sequences (docs/SIMULATOR.md, measured with occ4d-sim-stats): per scene, the vehicles' and
/// cyclists' desired speeds x U(0.25, 1.3), up to 5x max_parked parked cars, and a share
/// U(0, 0.9) of the sidewalk pedestrians standing still.
enum class TrafficMix : uint8_t { kDefault = 0, kRealSpan = 1 };
std::string trafficName(TrafficMix t);
std::optional<TrafficMix> trafficFromName(const std::string& name);

struct SceneParams {
  std::optional<RoadLayout> layout;  ///< unset: straight 35%, curve 25%, intersection 40%
  int min_vehicles = 6;
  int max_vehicles = 14;
  int max_pedestrians = 8;
  int max_cyclists = 2;
  int max_parked = 6;
  double lidar_height = 1.84;   ///< ego LiDAR above ground (m): the ground is at z_ego = -1.84
  double ego_speed_min = 3.0;   ///< m/s
  double ego_speed_max = 13.0;  ///< m/s
  /// Desired speeds of the vehicles and cyclists (not the ego's, not the pedestrians') are scaled
  /// by this: < 1 gives slow or queueing traffic, where most objects barely move (as on the
  /// real nuScenes sequence: docs/SIMULATOR.md). 1 = the default mix, drawn identically.
  double traffic_speed_scale = 1.0;
  TrafficMix traffic = TrafficMix::kDefault;  ///< kDefault draws the default scenes identically
  double spawn_radius = 65.0;                 ///< agents start within this distance (m) of the ego
  double static_reach = 110.0;  ///< static objects are placed within this distance (m) of the ego
  Status isValid() const;
};

/// A polyline parameterised by arc length; beyond its ends it continues straight.
class Path {
 public:
  Path() = default;
  explicit Path(std::vector<Eigen::Vector2d> points);
  double length() const { return s_.empty() ? 0.0 : s_.back(); }
  Eigen::Vector2d point(double s) const;
  double heading(double s) const;
  /// Left normal at s.
  Eigen::Vector2d normal(double s) const;
  const std::vector<Eigen::Vector2d>& points() const { return pts_; }
  /// The polyline shifted by `left` metres to its left.
  Path offset(double left) const;
  Path reversed() const;

 private:
  size_t segmentAt(double s) const;
  std::vector<Eigen::Vector2d> pts_;
  std::vector<double> s_;
};

/// Oriented box standing on the ground: centre (x, y), yaw, size (length along yaw, width, height),
/// bottom at z0.
struct GroundBox {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double yaw = 0.0;
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double z0 = 0.0;
};

struct StaticObject {
  GroundBox box;
  uint8_t cls = 0;
  bool shell = false;  ///< only the surface is occupied (buildings)
};

/// Part of an agent's detailed shape, in its body frame (x forward, y left, z up from the ground).
struct ShapePart {
  Eigen::Vector3d min;
  Eigen::Vector3d max;
};

enum class AgentKind : uint8_t { kVehicle, kCyclist, kPedestrian, kParked };

struct AgentState {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double yaw = 0.0;
  double speed = 0.0;
};

struct Agent {
  uint32_t id = 0;  ///< instance id, 1.., unique in the scene
  uint8_t cls = 0;
  AgentKind kind = AgentKind::kVehicle;
  Eigen::Vector3d size = Eigen::Vector3d::Ones();  ///< bounding box: length, width, height
  std::vector<ShapePart> parts;                    ///< fine shape inside the box
  std::vector<AgentState> track;                   ///< one state per simulation step
};

/// A piece of road centreline for ground classification: a segment or a circular arc.
struct RoadPiece {
  bool arc = false;
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();  ///< segment ends
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0, angle0 = 0.0, angle1 = 0.0;  ///< arc from angle0 to angle1 (either order)
  double distance(const Eigen::Vector2d& p) const;
};

class Scene {
 public:
  /// Builds and simulates a scene over [t_begin, t_end] with steps of `step` seconds.
  static Scene generate(const SceneParams& params, Rng& rng, double t_begin, double t_end, double step);

  RoadLayout layout() const { return layout_; }
  uint8_t groundClassAt(const Eigen::Vector2d& p_world) const;
  /// Ground surface height (m, world) at p: sidewalks are raised by a kerb.
  double groundHeightAt(const Eigen::Vector2d& p_world) const;
  const std::vector<StaticObject>& statics() const { return statics_; }
  const std::vector<Agent>& agents() const { return agents_; }
  AgentState egoAt(double t) const { return stateAt(ego_track_, t); }
  AgentState agentAt(size_t i, double t) const { return stateAt(agents_[i].track, t); }
  /// T_world_ego of the ego LiDAR at t (z = lidar height).
  Eigen::Isometry3d egoPose(double t) const;
  const SceneParams& params() const { return params_; }
  double tBegin() const { return t_begin_; }
  double tEnd() const { return t_end_; }

 private:
  AgentState stateAt(const std::vector<AgentState>& track, double t) const;

  SceneParams params_;
  RoadLayout layout_ = RoadLayout::kStraight;
  std::vector<RoadPiece> pieces_;
  double road_half_width_ = 7.0;
  double median_half_width_ = 0.0;
  double sidewalk_width_ = 3.0;
  uint64_t lot_salt_ = 0;
  std::vector<StaticObject> statics_;
  std::vector<Agent> agents_;
  std::vector<AgentState> ego_track_;
  double t_begin_ = 0.0, t_end_ = 0.0, step_ = 0.1;

  friend class SceneBuilder;
};

}  // namespace occ4d::sim
