#include "occ4d/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "occ4d/model/classes.hpp"
#include "occ4d/model/planning_defaults.hpp"

namespace occ4d::sim {

namespace {

constexpr double kLaneWidth = 3.5;
constexpr double kRoadLength = 600.0;  // each road reaches this far from the origin
constexpr double kKerb = kSidewalkKerb;

double wrapAngle(double a) {
  while (a > M_PI) a -= 2.0 * M_PI;
  while (a < -M_PI) a += 2.0 * M_PI;
  return a;
}

Eigen::Vector2d dir(double yaw) { return {std::cos(yaw), std::sin(yaw)}; }

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

uint64_t mixHash(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  x ^= x >> 33;
  return x;
}

ShapePart part(double x0, double x1, double y0, double y1, double z0, double z1) {
  return {Eigen::Vector3d(x0, y0, z0), Eigen::Vector3d(x1, y1, z1)};
}

void addWheels(std::vector<ShapePart>& parts, double l, double w, double r, double inset) {
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0}) {
      const double cx = sx * (0.5 * l - inset), cy = sy * (0.5 * w - 0.12);
      parts.push_back(part(cx - r, cx + r, cy - 0.12, cy + 0.12, 0.0, 2.0 * r));
    }
}

}  // namespace

std::string layoutName(RoadLayout l) {
  switch (l) {
    case RoadLayout::kStraight:
      return "straight";
    case RoadLayout::kCurve:
      return "curve";
    case RoadLayout::kIntersection:
      return "intersection";
  }
  return "unknown";
}

std::optional<RoadLayout> layoutFromName(const std::string& name) {
  if (name == "straight") return RoadLayout::kStraight;
  if (name == "curve") return RoadLayout::kCurve;
  if (name == "intersection") return RoadLayout::kIntersection;
  return std::nullopt;
}

std::string trafficName(TrafficMix t) { return t == TrafficMix::kRealSpan ? "real-span" : "default"; }

std::optional<TrafficMix> trafficFromName(const std::string& name) {
  if (name == "default") return TrafficMix::kDefault;
  if (name == "real-span") return TrafficMix::kRealSpan;
  return std::nullopt;
}

Status SceneParams::isValid() const {
  std::string why;
  if (min_vehicles < 0 || max_vehicles < min_vehicles) why += "need 0 <= min_vehicles <= max_vehicles; ";
  if (max_pedestrians < 0 || max_cyclists < 0 || max_parked < 0) why += "agent counts must be >= 0; ";
  if (!(lidar_height > 0.0 && lidar_height < 5.0)) why += "lidar_height must be in (0, 5) m; ";
  if (!(ego_speed_min >= 0.0 && ego_speed_max >= ego_speed_min && ego_speed_max <= 40.0))
    why += "need 0 <= ego_speed_min <= ego_speed_max <= 40 m/s; ";
  if (!(traffic_speed_scale >= 0.05 && traffic_speed_scale <= 2.0))
    why += "traffic_speed_scale must be in [0.05, 2]; ";
  if (!(spawn_radius > 5.0)) why += "spawn_radius must be > 5 m; ";
  if (!(static_reach > 0.0)) why += "static_reach must be > 0 m; ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

// ---------------------------------------------------------------------------------------------
// Path

Path::Path(std::vector<Eigen::Vector2d> points) : pts_(std::move(points)) {
  s_.resize(pts_.size(), 0.0);
  for (size_t i = 1; i < pts_.size(); ++i) s_[i] = s_[i - 1] + (pts_[i] - pts_[i - 1]).norm();
}

size_t Path::segmentAt(double s) const {
  if (pts_.size() < 2) return 0;
  const auto it = std::upper_bound(s_.begin(), s_.end(), s);
  size_t i = size_t(std::max<ptrdiff_t>(1, it - s_.begin())) - 1;
  return std::min(i, pts_.size() - 2);
}

Eigen::Vector2d Path::point(double s) const {
  if (pts_.empty()) return Eigen::Vector2d::Zero();
  if (pts_.size() == 1) return pts_[0];
  const size_t i = segmentAt(s);
  const double len = s_[i + 1] - s_[i];
  const Eigen::Vector2d d =
      len > 0 ? Eigen::Vector2d((pts_[i + 1] - pts_[i]) / len) : Eigen::Vector2d::UnitX();
  return pts_[i] + d * (s - s_[i]);
}

double Path::heading(double s) const {
  if (pts_.size() < 2) return 0.0;
  const size_t i = segmentAt(s);
  const Eigen::Vector2d d = pts_[i + 1] - pts_[i];
  return std::atan2(d.y(), d.x());
}

Eigen::Vector2d Path::normal(double s) const {
  const double h = heading(s);
  return {-std::sin(h), std::cos(h)};
}

Path Path::offset(double left) const {
  std::vector<Eigen::Vector2d> out(pts_.size());
  for (size_t i = 0; i < pts_.size(); ++i) {
    const Eigen::Vector2d a = pts_[i > 0 ? i - 1 : i], b = pts_[i + 1 < pts_.size() ? i + 1 : i];
    const Eigen::Vector2d t = (b - a).normalized();
    out[i] = pts_[i] + left * Eigen::Vector2d(-t.y(), t.x());
  }
  return Path(out);
}

Path Path::reversed() const {
  std::vector<Eigen::Vector2d> r(pts_.rbegin(), pts_.rend());
  return Path(r);
}

double RoadPiece::distance(const Eigen::Vector2d& p) const {
  if (!arc) {
    const Eigen::Vector2d ab = b - a;
    const double u = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    return (a + u * ab - p).norm();
  }
  const Eigen::Vector2d d = p - centre;
  const double ang = std::atan2(d.y(), d.x());
  const double lo = std::min(angle0, angle1), hi = std::max(angle0, angle1);
  // Inside the arc's angular span the distance is radial; outside, to the nearer end point.
  double rel = ang;
  while (rel < lo) rel += 2.0 * M_PI;
  while (rel > lo + 2.0 * M_PI) rel -= 2.0 * M_PI;
  if (rel <= hi) return std::abs(d.norm() - radius);
  const Eigen::Vector2d e0 = centre + radius * dir(angle0), e1 = centre + radius * dir(angle1);
  return std::min((p - e0).norm(), (p - e1).norm());
}

// ---------------------------------------------------------------------------------------------
// Scene construction

/// A moving agent while the scene is simulated.
struct Mover {
  size_t agent = 0;  // index into agents_, or SIZE_MAX for the ego
  Path path;
  double s = 0.0, v = 0.0, v_des = 10.0;
  double length = 4.5, width = 1.9;
  double lateral = 0.0;  // left offset from the path (lane changes, cyclists at the kerb)
  double change_from = 0.0, change_to = 0.0, change_t0 = 1e9, change_dur = 3.0;
  double stop_s = -1.0;  // red light: stop line (arc length), < 0 if none
  bool reacts = true;    // pedestrians walk on regardless
  // Ego speed profile: v_des scaled by `slow_factor` between slow_t0 and slow_t1.
  double slow_t0 = 1e9, slow_t1 = 1e9, slow_factor = 1.0;
  double a_max = 1.5, b_comf = 2.5;

  double lateralAt(double t) const {
    return change_from + (change_to - change_from) * smoothstep((t - change_t0) / change_dur);
  }
  Eigen::Vector2d position(double t) const { return path.point(s) + path.normal(s) * lateralAt(t); }
};

class SceneBuilder {
 public:
  SceneBuilder(Scene& scene, Rng& rng) : sc_(scene), rng_(rng) {}

  void build(double t_begin, double t_end, double step) {
    sc_.t_begin_ = t_begin;
    sc_.t_end_ = t_end;
    sc_.step_ = step;
    chooseLayout();
    buildRoads();
    placeEgo();
    placeStatics();
    drawTrafficMix();
    placeVehicles();
    placeCyclists();
    placePedestrians();
    placeParked();
    simulate();
  }

 private:
  // --- layout -------------------------------------------------------------------------------
  void chooseLayout() {
    const SceneParams& p = sc_.params_;
    if (p.layout) {
      sc_.layout_ = *p.layout;
      rng_.uniform();  // keep the stream aligned with the random case
    } else {
      const double u = rng_.uniform();
      sc_.layout_ =
          u < 0.35 ? RoadLayout::kStraight : (u < 0.60 ? RoadLayout::kCurve : RoadLayout::kIntersection);
    }
    lanes_ = rng_.uniformInt(1, 2);
    sc_.sidewalk_width_ = rng_.uniform(2.5, 4.0);
    sc_.lot_salt_ = rng_.next();
    if (sc_.layout_ != RoadLayout::kIntersection && rng_.bernoulli(0.35))
      sc_.median_half_width_ = rng_.uniform(0.5, 1.5);
    sc_.road_half_width_ = sc_.median_half_width_ + lanes_ * kLaneWidth;
  }

  void buildRoads() {
    std::vector<Eigen::Vector2d> centre;
    if (sc_.layout_ == RoadLayout::kStraight) {
      sc_.pieces_.push_back({false, {-kRoadLength, 0}, {kRoadLength, 0}, Eigen::Vector2d::Zero(), 0, 0, 0});
      for (double x = -kRoadLength; x <= kRoadLength; x += 5.0) centre.push_back({x, 0.0});
      addDirectedLanes(Path(centre));
    } else if (sc_.layout_ == RoadLayout::kCurve) {
      // Straight from the west, an arc of radius R turning left or right, then straight again.
      const double R = rng_.uniform(35.0, 110.0);
      const double sweep = rng_.uniform(0.5, 1.6) * (rng_.bernoulli(0.5) ? 1.0 : -1.0);  // rad, + = left
      const double side = sweep > 0 ? 1.0 : -1.0;
      const Eigen::Vector2d c(0.0, side * R);
      const double a0 = -side * M_PI / 2.0, a1 = a0 + sweep;
      sc_.pieces_.push_back({false, {-kRoadLength, 0}, {0, 0}, Eigen::Vector2d::Zero(), 0, 0, 0});
      RoadPiece arc;
      arc.arc = true;
      arc.centre = c;
      arc.radius = R;
      arc.angle0 = a0;
      arc.angle1 = a1;
      sc_.pieces_.push_back(arc);
      const Eigen::Vector2d end = c + R * dir(a1);
      const double exit_yaw = sweep;
      sc_.pieces_.push_back(
          {false, end, end + kRoadLength * dir(exit_yaw), Eigen::Vector2d::Zero(), 0, 0, 0});
      for (double x = -kRoadLength; x < 0.0; x += 5.0) centre.push_back({x, 0.0});
      const int n = std::max(8, int(std::abs(sweep) * R / 2.0));
      for (int i = 0; i <= n; ++i) centre.push_back(c + R * dir(a0 + sweep * i / n));
      for (double u = 5.0; u <= kRoadLength; u += 5.0) centre.push_back(end + u * dir(exit_yaw));
      addDirectedLanes(Path(centre));
    } else {
      sc_.pieces_.push_back({false, {-kRoadLength, 0}, {kRoadLength, 0}, Eigen::Vector2d::Zero(), 0, 0, 0});
      sc_.pieces_.push_back({false, {0, -kRoadLength}, {0, kRoadLength}, Eigen::Vector2d::Zero(), 0, 0, 0});
      // Which road has green: the ego's (east-west) in most scenes.
      ew_green_ = rng_.bernoulli(0.8);
    }
  }

  /// Straight and curved roads: lanes are offsets of the centreline, right-hand traffic.
  void addDirectedLanes(const Path& centre) {
    for (int dirn = 0; dirn < 2; ++dirn) {
      const Path base = dirn == 0 ? centre : centre.reversed();
      for (int i = 0; i < lanes_; ++i) {
        LaneInfo li;
        li.path = base.offset(-(sc_.median_half_width_ + (i + 0.5) * kLaneWidth));
        li.direction = dirn;
        li.lane = i;
        lanes_info_.push_back(std::move(li));
      }
    }
  }

  /// Intersection route: approach from heading `yaw_in` on lane `lane` (0 = next to the centre
  /// line), then straight (turn 0), left (+1) or right (-1).
  Path intersectionRoute(double yaw_in, int lane, int turn, double* entry_s) const {
    const double W = sc_.road_half_width_;
    const double o = (lane + 0.5) * kLaneWidth;  // to the right of the centre line
    const Eigen::Vector2d d = dir(yaw_in), nr(std::sin(yaw_in), -std::cos(yaw_in));
    std::vector<Eigen::Vector2d> pts;
    for (double u = -kRoadLength; u < -W; u += 5.0) pts.push_back(nr * o + d * u);
    pts.push_back(nr * o - d * W);
    if (entry_s) *entry_s = kRoadLength - W;
    if (turn == 0) {
      for (double u = -W + 5.0; u <= kRoadLength; u += 5.0) pts.push_back(nr * o + d * u);
      return Path(pts);
    }
    const Eigen::Vector2d corner =
        turn < 0 ? Eigen::Vector2d(nr * W - d * W) : Eigen::Vector2d(-nr * W - d * W);
    const double r = turn < 0 ? W - o : W + o;
    const Eigen::Vector2d p0 = nr * o - d * W;
    const Eigen::Vector2d d_out = turn < 0 ? nr : Eigen::Vector2d(-nr);
    const Eigen::Vector2d nr_out(d_out.y(), -d_out.x());
    const Eigen::Vector2d p1 = nr_out * o + d_out * W;
    const double a0 = std::atan2((p0 - corner).y(), (p0 - corner).x());
    double a1 = std::atan2((p1 - corner).y(), (p1 - corner).x());
    double sweep = wrapAngle(a1 - a0);
    // Right turns sweep clockwise, left turns counter-clockwise, a quarter circle either way.
    if (turn < 0 && sweep > 0) sweep -= 2.0 * M_PI;
    if (turn > 0 && sweep < 0) sweep += 2.0 * M_PI;
    const int n = std::max(6, int(std::abs(sweep) * r / 1.5));
    for (int i = 1; i <= n; ++i) pts.push_back(corner + r * dir(a0 + sweep * i / n));
    for (double u = W + 5.0; u <= kRoadLength; u += 5.0) pts.push_back(nr_out * o + d_out * u);
    return Path(pts);
  }

  // --- ego ----------------------------------------------------------------------------------
  void placeEgo() {
    const SceneParams& p = sc_.params_;
    Mover ego;
    ego.agent = SIZE_MAX;
    ego.length = kEgoLength;
    ego.width = kEgoWidth;
    ego.v_des = rng_.uniform(p.ego_speed_min, p.ego_speed_max);
    if (sc_.layout_ == RoadLayout::kIntersection) {
      const double u = rng_.uniform();
      const int turn = u < 0.4 ? 0 : (u < 0.7 ? 1 : -1);
      const int lane = turn > 0 ? 0 : (turn < 0 ? lanes_ - 1 : rng_.uniformInt(0, lanes_ - 1));
      double entry = 0.0;
      ego.path = intersectionRoute(0.0, lane, turn, &entry);
      if (turn != 0) ego.v_des = std::min(ego.v_des, rng_.uniform(5.0, 8.0));
      // At the present the ego is 0..25 m before the junction, so the turn is in the future.
      ego.s = entry - rng_.uniform(0.0, 25.0) - ego.v_des * 0.7 * (0.0 - sc_.t_begin_);
      if (!ew_green_) ego.stop_s = entry - 2.0;
    } else {
      const int lane = rng_.uniformInt(0, lanes_ - 1);
      const LaneInfo& li = lanes_info_[size_t(lane)];  // direction 0 lanes come first
      ego.path = li.path;
      // Curves: the arc starts at centreline x = 0, 0..40 m ahead of the present position.
      const double ahead =
          sc_.layout_ == RoadLayout::kCurve ? rng_.uniform(0.0, 40.0) : rng_.uniform(-200.0, 200.0);
      ego.s = kRoadLength - ahead - ego.v_des * 0.7 * (0.0 - sc_.t_begin_);
      if (lanes_ > 1 && rng_.bernoulli(0.3)) {
        // A lane change towards the other lane of the same direction.
        const double target = lane == 0 ? -kLaneWidth : kLaneWidth;
        ego.change_to = target;
        ego.change_t0 = rng_.uniform(-0.5, 1.0);
        ego.change_dur = rng_.uniform(2.5, 4.0);
      }
    }
    if (rng_.bernoulli(0.3)) {
      ego.slow_t0 = rng_.uniform(sc_.t_begin_, sc_.t_end_);
      ego.slow_t1 = ego.slow_t0 + rng_.uniform(1.0, 3.0);
      ego.slow_factor = rng_.uniform(0.0, 0.5);
    }
    ego.v = ego.v_des * rng_.uniform(0.7, 1.0);
    // Where the ego is at the present, roughly: spawning is relative to it.
    ego_present_ = ego.path.point(ego.s + ego.v * (0.0 - sc_.t_begin_));
    movers_.push_back(ego);
  }

  // --- static world -------------------------------------------------------------------------
  double roadDistance(const Eigen::Vector2d& p) const {
    double d = std::numeric_limits<double>::max();
    for (const RoadPiece& piece : sc_.pieces_) d = std::min(d, piece.distance(p));
    return d;
  }

  bool footprintClear(const GroundBox& b, double min_road_distance) const {
    const Eigen::Vector2d ax = dir(b.yaw), ay(-ax.y(), ax.x());
    for (double sx : {-0.5, 0.0, 0.5})
      for (double sy : {-0.5, 0.0, 0.5}) {
        const Eigen::Vector2d q = b.centre + sx * b.size.x() * ax + sy * b.size.y() * ay;
        if (roadDistance(q) < min_road_distance) return false;
      }
    for (const StaticObject& o : sc_.statics_) {
      const double reach = 0.5 * (b.size.head<2>().norm() + o.box.size.head<2>().norm());
      if ((o.box.centre - b.centre).norm() < reach * 0.8) return false;
    }
    return true;
  }

  /// Walks along each road piece on both sides, placing buildings, trees, poles, barriers, cones.
  void placeStatics() {
    const double kerb_edge = sc_.road_half_width_ + sc_.sidewalk_width_;
    const double reach = sc_.params_.static_reach;  // only what can enter the grid matters
    for (const RoadPiece& piece : sc_.pieces_) {
      const Path line = piecePath(piece);
      for (double side : {1.0, -1.0}) {
        // Buildings and tree groups, set back from the sidewalk.
        for (double s = 0.0; s < line.length();) {
          const double len = rng_.uniform(8.0, 26.0);
          const double gap = rng_.uniform(1.0, 10.0);
          const double mid = s + 0.5 * len;
          s += len + gap;
          const Eigen::Vector2d c0 = line.point(mid);
          if ((c0 - ego_present_).norm() > reach) continue;
          const double yaw = line.heading(mid);
          const Eigen::Vector2d n = line.normal(mid) * side;
          const double u = rng_.uniform();
          if (u < 0.6) {
            const double depth = rng_.uniform(8.0, 18.0), setback = rng_.uniform(1.5, 10.0);
            GroundBox b{c0 + n * (kerb_edge + setback + 0.5 * depth),
                        yaw,
                        {len, depth, rng_.uniform(4.0, 16.0)},
                        0.0};
            if (footprintClear(b, kerb_edge + 0.5))
              sc_.statics_.push_back({b, uint8_t(SemanticClass::kManmade), true});
          } else if (u < 0.85) {
            const int trees = rng_.uniformInt(1, 4);
            for (int k = 0; k < trees; ++k) {
              const Eigen::Vector2d c = c0 + dir(yaw) * rng_.uniform(-0.5 * len, 0.5 * len) +
                                        n * (kerb_edge + rng_.uniform(1.5, 8.0));
              addTree(c, kerb_edge + 0.3);
            }
          } else {
            const double depth = rng_.uniform(1.0, 2.5);
            GroundBox b{
                c0 + n * (kerb_edge + 0.8 + 0.5 * depth), yaw, {len, depth, rng_.uniform(0.8, 1.8)}, 0.0};
            if (footprintClear(b, kerb_edge + 0.3))
              sc_.statics_.push_back({b, uint8_t(SemanticClass::kVegetation), false});
          }
        }
        // Street furniture on the sidewalk: poles (manmade) and street trees.
        for (double s = rng_.uniform(0.0, 20.0); s < line.length(); s += rng_.uniform(15.0, 35.0)) {
          const Eigen::Vector2d c0 = line.point(s);
          if ((c0 - ego_present_).norm() > reach) continue;
          const Eigen::Vector2d n = line.normal(s) * side;
          if (rng_.bernoulli(0.5)) {
            GroundBox b{
                c0 + n * (sc_.road_half_width_ + 0.5), 0.0, {0.25, 0.25, rng_.uniform(3.0, 7.0)}, kKerb};
            if (footprintClear(b, sc_.road_half_width_ + 0.2))
              sc_.statics_.push_back({b, uint8_t(SemanticClass::kManmade), false});
          } else {
            addTree(c0 + n * (sc_.road_half_width_ + sc_.sidewalk_width_ - 0.8), sc_.road_half_width_ + 0.5);
          }
        }
      }
    }
    // A concrete barrier line in the median, or along the edge of a stretch of road.
    if (sc_.layout_ != RoadLayout::kIntersection && rng_.bernoulli(0.5)) {
      const Path line = piecePath(sc_.pieces_[0]);
      const double s_ego = nearestS(line, ego_present_);
      const double s0 = s_ego + rng_.uniform(-40.0, 20.0), len = rng_.uniform(10.0, 40.0);
      const double off =
          sc_.median_half_width_ > 0.0 ? 0.0 : (sc_.road_half_width_ - 0.4) * (rng_.bernoulli(0.5) ? 1 : -1);
      for (double s = s0; s < s0 + len; s += 3.0) {
        const Eigen::Vector2d c = line.point(s + 1.5) + line.normal(s + 1.5) * off;
        sc_.statics_.push_back({GroundBox{c, line.heading(s + 1.5), {2.9, 0.5, 0.85}, 0.0},
                                uint8_t(SemanticClass::kBarrier), false});
      }
    }
    // A work zone: cones along the kerb, a construction vehicle parked behind them on the shoulder.
    if (rng_.bernoulli(0.35)) {
      const Path line = piecePath(sc_.pieces_[0]);
      const double s_ego = nearestS(line, ego_present_);
      const double s0 = s_ego + rng_.uniform(-30.0, 40.0);
      const double side = rng_.bernoulli(0.5) ? 1.0 : -1.0;
      const int n = rng_.uniformInt(4, 9);
      for (int k = 0; k < n; ++k) {
        const double s = s0 + 2.5 * k;
        const Eigen::Vector2d c = line.point(s) + line.normal(s) * side * (sc_.road_half_width_ - 0.35);
        sc_.statics_.push_back(
            {GroundBox{c, 0.0, {0.4, 0.4, 0.7}, 0.0}, uint8_t(SemanticClass::kTrafficCone), false});
      }
      if (rng_.bernoulli(0.6)) {
        const double s = s0 + 1.25 * n;
        Agent a = makeAgent(uint8_t(SemanticClass::kConstructionVehicle), AgentKind::kParked);
        const Eigen::Vector2d c =
            line.point(s) +
            line.normal(s) * side * (sc_.road_half_width_ + sc_.sidewalk_width_ + 0.5 * a.size.y() + 0.5);
        addParked(std::move(a), c, line.heading(s));
      }
    }
  }

  void addTree(const Eigen::Vector2d& c, double min_road) {
    const double h = rng_.uniform(4.0, 9.0), crown = rng_.uniform(2.0, 5.0);
    GroundBox trunk{c, 0.0, {0.4, 0.4, h * 0.45}, 0.0};
    GroundBox top{c, rng_.uniform(0.0, M_PI), {crown, crown, h * 0.6}, h * 0.4};
    GroundBox probe{c, 0.0, {crown, crown, h}, 0.0};
    if (!footprintClear(probe, min_road)) return;
    sc_.statics_.push_back({trunk, uint8_t(SemanticClass::kVegetation), false});
    sc_.statics_.push_back({top, uint8_t(SemanticClass::kVegetation), false});
  }

  static Path piecePath(const RoadPiece& p) {
    if (!p.arc) return Path({p.a, p.b});
    std::vector<Eigen::Vector2d> pts;
    const int n = std::max(8, int(std::abs(p.angle1 - p.angle0) * p.radius / 2.0));
    for (int i = 0; i <= n; ++i)
      pts.push_back(p.centre + p.radius * dir(p.angle0 + (p.angle1 - p.angle0) * i / n));
    return Path(pts);
  }

  static double nearestS(const Path& path, const Eigen::Vector2d& q) {
    double best = std::numeric_limits<double>::max(), best_s = 0.0;
    for (double s = 0.0; s <= path.length(); s += 1.0) {
      const double d = (path.point(s) - q).squaredNorm();
      if (d < best) {
        best = d;
        best_s = s;
      }
    }
    return best_s;
  }

  // --- agents -------------------------------------------------------------------------------
  Agent makeAgent(uint8_t cls, AgentKind kind) {
    Agent a;
    a.id = next_id_++;
    a.cls = cls;
    a.kind = kind;
    double l = 4.5, w = 1.9, h = 1.6;
    switch (SemanticClass(cls)) {
      case SemanticClass::kCar: {
        l = rng_.uniform(3.9, 4.9), w = rng_.uniform(1.75, 2.0), h = rng_.uniform(1.45, 1.75);
        const double top = 0.25 + 0.5 * (h - 0.25);
        a.parts.push_back(part(-0.5 * l, 0.5 * l, -0.5 * w, 0.5 * w, 0.25, top));
        a.parts.push_back(part(-0.35 * l, 0.2 * l, -0.5 * w + 0.08, 0.5 * w - 0.08, top, h));
        addWheels(a.parts, l, w, 0.33, 0.8);
        break;
      }
      case SemanticClass::kTruck: {
        l = rng_.uniform(6.5, 10.0), w = rng_.uniform(2.3, 2.5), h = rng_.uniform(3.0, 3.6);
        a.parts.push_back(part(0.5 * l - 2.2, 0.5 * l, -0.5 * w, 0.5 * w, 0.45, h - 0.4));
        a.parts.push_back(part(-0.5 * l, 0.5 * l - 2.4, -0.5 * w, 0.5 * w, 0.95, h));
        a.parts.push_back(part(-0.5 * l, 0.5 * l - 2.2, -0.35 * w, 0.35 * w, 0.45, 0.95));
        addWheels(a.parts, l, w, 0.5, 1.2);
        break;
      }
      case SemanticClass::kBus: {
        l = rng_.uniform(10.0, 12.5), w = rng_.uniform(2.5, 2.6), h = rng_.uniform(3.0, 3.3);
        a.parts.push_back(part(-0.5 * l, 0.5 * l, -0.5 * w, 0.5 * w, 0.35, h));
        addWheels(a.parts, l, w, 0.5, 2.5);
        break;
      }
      case SemanticClass::kConstructionVehicle: {
        l = rng_.uniform(5.5, 7.5), w = rng_.uniform(2.4, 2.8), h = rng_.uniform(3.0, 3.6);
        a.parts.push_back(part(-0.5 * l, 0.5 * l - 1.5, -0.5 * w, 0.5 * w, 0.5, 1.6));
        a.parts.push_back(part(-0.5 * l, -0.5 * l + 2.0, -0.4 * w, 0.4 * w, 1.6, h));
        a.parts.push_back(part(0.5 * l - 1.6, 0.5 * l, -0.5 * w, 0.5 * w, 0.2, 1.2));  // bucket
        addWheels(a.parts, l - 1.5, w, 0.55, 0.8);
        break;
      }
      case SemanticClass::kMotorcycle: {
        l = rng_.uniform(1.9, 2.3), w = 0.8, h = rng_.uniform(1.4, 1.6);
        a.parts.push_back(part(-0.5 * l, 0.5 * l, -0.15, 0.15, 0.0, 1.0));
        a.parts.push_back(part(-0.35, 0.15, -0.25, 0.25, 1.0, h));
        break;
      }
      case SemanticClass::kBicycle: {
        l = rng_.uniform(1.6, 1.9), w = 0.6, h = rng_.uniform(1.6, 1.85);
        a.parts.push_back(part(-0.5 * l, 0.5 * l, -0.06, 0.06, 0.0, 0.95));
        a.parts.push_back(part(-0.35, 0.1, -0.22, 0.22, 0.95, h));
        break;
      }
      case SemanticClass::kPedestrian: {
        l = 0.6, w = 0.65, h = rng_.uniform(1.55, 1.9);
        a.parts.push_back(part(-0.12, 0.12, -0.2, -0.02, 0.0, 0.85));
        a.parts.push_back(part(-0.12, 0.12, 0.02, 0.2, 0.0, 0.85));
        a.parts.push_back(part(-0.14, 0.14, -0.24, 0.24, 0.85, h - 0.25));
        a.parts.push_back(part(-0.1, 0.1, -0.1, 0.1, h - 0.25, h));
        break;
      }
      default: {
        a.parts.push_back(part(-0.5 * l, 0.5 * l, -0.5 * w, 0.5 * w, 0.0, h));
        break;
      }
    }
    a.size = {l, w, h};
    return a;
  }

  /// Free if nothing is within `clearance` of `present` (where the newcomer is at t = 0) and,
  /// for movers, of `start` (where it is at the first simulated step): both ends of the warm-up
  /// must be clear, or two agents could start on top of each other and lock up.
  bool spotFree(const Eigen::Vector2d& present, const Eigen::Vector2d& start, double clearance) const {
    for (const Mover& m : movers_) {
      const double sm = m.s + m.v * (0.0 - sc_.t_begin_);  // rough present position
      if ((m.path.point(sm) - present).norm() < clearance) return false;
      if ((m.path.point(m.s) - start).norm() < clearance) return false;
    }
    for (const Agent& a : sc_.agents_)
      if (a.kind == AgentKind::kParked && ((a.track.front().position - present).norm() < clearance ||
                                           (a.track.front().position - start).norm() < clearance))
        return false;
    return true;
  }

  /// Lane paths for vehicles: lanes of straight/curved roads, or a random intersection route.
  Path randomVehiclePath(double* stop_s, int* lane_out, int* dir_out, double* lane_lateral_step) {
    *stop_s = -1.0;
    *lane_out = 0;
    *dir_out = 0;
    *lane_lateral_step = 0.0;
    if (sc_.layout_ != RoadLayout::kIntersection) {
      const size_t k = size_t(rng_.uniformInt(0, int(lanes_info_.size()) - 1));
      *lane_out = lanes_info_[k].lane;
      *dir_out = lanes_info_[k].direction;
      // Lane i is offset right of lane i-1 by one lane width: a change to lane i+1 is -3.5 m left.
      *lane_lateral_step = kLaneWidth;
      return lanes_info_[k].path;
    }
    const int approach = rng_.uniformInt(0, 3);
    const double yaw = approach * M_PI / 2.0;
    const double u = rng_.uniform();
    const int turn = u < 0.6 ? 0 : (u < 0.8 ? 1 : -1);
    const int lane = turn > 0 ? 0 : (turn < 0 ? lanes_ - 1 : rng_.uniformInt(0, lanes_ - 1));
    double entry = 0.0;
    Path p = intersectionRoute(yaw, lane, turn, &entry);
    const bool ew = approach % 2 == 0;
    if (ew != ew_green_) *stop_s = entry - 2.0;
    return p;
  }

  void placeVehicles() {
    const SceneParams& p = sc_.params_;
    const int n = rng_.uniformInt(p.min_vehicles, p.max_vehicles);
    for (int i = 0; i < n; ++i) {
      const double u = rng_.uniform();
      const uint8_t cls =
          uint8_t(u < 0.72 ? SemanticClass::kCar
                           : (u < 0.84 ? SemanticClass::kTruck
                                       : (u < 0.92 ? SemanticClass::kBus : SemanticClass::kMotorcycle)));
      Mover m;
      double lat_step = 0.0;
      int lane = 0, dirn = 0;
      m.path = randomVehiclePath(&m.stop_s, &lane, &dirn, &lat_step);
      Agent a = makeAgent(cls, AgentKind::kVehicle);
      m.length = a.size.x();
      m.width = a.size.y();
      switch (SemanticClass(cls)) {
        case SemanticClass::kTruck:
          m.v_des = rng_.uniform(6.0, 11.0), m.a_max = 1.0;
          break;
        case SemanticClass::kBus:
          m.v_des = rng_.uniform(5.0, 10.0), m.a_max = 1.0;
          break;
        case SemanticClass::kMotorcycle:
          m.v_des = rng_.uniform(8.0, 15.0), m.a_max = 2.5;
          break;
        default:
          m.v_des = rng_.uniform(6.0, 14.0);
      }
      m.v_des *= speed_scale_;
      bool placed = false;
      for (int attempt = 0; attempt < 40 && !placed; ++attempt) {
        const double s = rng_.uniform(0.0, m.path.length());
        const Eigen::Vector2d q = m.path.point(s);
        if ((q - ego_present_).norm() > p.spawn_radius) continue;
        // Start early enough to be here at the present.
        m.v = m.v_des * rng_.uniform(0.5, 1.0);
        m.s = s - m.v * (0.0 - sc_.t_begin_);
        if (m.s < 0.0) continue;
        if (m.stop_s > 0.0 && m.s > m.stop_s - 1.0 && m.s < m.stop_s + 2.0 * sc_.road_half_width_ + 4.0)
          continue;
        if (!spotFree(q, m.path.point(m.s), 0.5 * m.length + 7.0)) continue;
        placed = true;
      }
      if (!placed) {
        --next_id_;
        continue;
      }
      if (sc_.layout_ != RoadLayout::kIntersection && lanes_ > 1 && rng_.bernoulli(0.25)) {
        // Lane 0 is next to the centre: its neighbour is one lane width to the right, and back.
        m.change_to = lane == 0 ? -lat_step : lat_step;
        m.change_t0 = rng_.uniform(sc_.t_begin_, sc_.t_end_ - 1.0);
        m.change_dur = rng_.uniform(2.5, 4.0);
      }
      m.agent = sc_.agents_.size();
      sc_.agents_.push_back(std::move(a));
      movers_.push_back(std::move(m));
    }
  }

  void placeCyclists() {
    const int n = rng_.uniformInt(0, sc_.params_.max_cyclists);
    for (int i = 0; i < n; ++i) {
      Mover m;
      int lane = 0, dirn = 0;
      double step = 0.0;
      m.path = randomVehiclePath(&m.stop_s, &lane, &dirn, &step);
      // Keep to the kerb: the right edge of the rightmost lane.
      const double to_kerb = (sc_.road_half_width_ - sc_.median_half_width_) - (lane + 0.5) * kLaneWidth;
      m.change_from = m.change_to = -(to_kerb - 0.8);
      Agent a = makeAgent(uint8_t(SemanticClass::kBicycle), AgentKind::kCyclist);
      m.length = a.size.x();
      m.width = a.size.y();
      m.v_des = rng_.uniform(3.0, 6.0) * speed_scale_;
      m.a_max = 1.0;
      bool placed = false;
      for (int attempt = 0; attempt < 40 && !placed; ++attempt) {
        const double s = rng_.uniform(0.0, m.path.length());
        const Eigen::Vector2d q = m.path.point(s);
        if ((q - ego_present_).norm() > 0.8 * sc_.params_.spawn_radius) continue;
        m.v = m.v_des * rng_.uniform(0.7, 1.0);
        m.s = s - m.v * (0.0 - sc_.t_begin_);
        if (m.s < 0.0 || !spotFree(q, m.path.point(m.s), 6.0)) continue;
        placed = true;
      }
      if (!placed) {
        --next_id_;
        continue;
      }
      m.agent = sc_.agents_.size();
      sc_.agents_.push_back(std::move(a));
      movers_.push_back(std::move(m));
    }
  }

  /// The scene's traffic knobs: the default mix takes the parameters as they are (and draws
  /// nothing); kRealSpan draws a slower or faster, more or less parked scene.
  void drawTrafficMix() {
    const SceneParams& p = sc_.params_;
    speed_scale_ = p.traffic_speed_scale;
    max_parked_ = p.max_parked;
    if (p.traffic != TrafficMix::kRealSpan) return;
    speed_scale_ *= rng_.uniform(0.25, 1.3);
    max_parked_ = 5 * p.max_parked;
    standing_share_ = rng_.uniform(0.0, 0.9);
  }

  void placePedestrians() {
    const int n = rng_.uniformInt(0, sc_.params_.max_pedestrians);
    const Path road = piecePath(sc_.pieces_[0]);
    for (int i = 0; i < n; ++i) {
      Mover m;
      m.reacts = false;
      m.v = m.v_des = rng_.uniform(0.9, 1.6);
      m.length = 0.6;
      m.width = 0.65;
      const double s_ego = nearestS(road, ego_present_);
      if (rng_.bernoulli(0.3)) {
        // Crossing the road ahead of the ego, perpendicular to it, from one sidewalk to the other.
        const double s = std::clamp(s_ego + rng_.uniform(8.0, 45.0), 0.0, road.length());
        const Eigen::Vector2d c = road.point(s), nrm = road.normal(s);
        const double side = rng_.bernoulli(0.5) ? 1.0 : -1.0;
        const double half = sc_.road_half_width_ + sc_.sidewalk_width_;
        m.path = Path({c + side * nrm * (half + 5.0), c - side * nrm * (half + 5.0)});
        // Somewhere between just stepping off the kerb and halfway over at the present.
        const double at_present = 5.0 + sc_.sidewalk_width_ + rng_.uniform(-2.0, sc_.road_half_width_);
        m.s = at_present - m.v * (0.0 - sc_.t_begin_);
      } else {
        const double side = rng_.bernoulli(0.5) ? 1.0 : -1.0;
        Path walk =
            road.offset(side * (sc_.road_half_width_ + 0.5 * sc_.sidewalk_width_ + rng_.uniform(-0.6, 0.6)));
        if (rng_.bernoulli(0.5)) walk = walk.reversed();
        const double sw = nearestS(walk, ego_present_) + rng_.uniform(-50.0, 50.0);
        m.path = walk;
        if (standing_share_ > 0.0 && rng_.bernoulli(standing_share_)) m.v = m.v_des = 0.0;  // waiting
        m.s = sw - m.v * (0.0 - sc_.t_begin_);
      }
      Agent a = makeAgent(uint8_t(SemanticClass::kPedestrian), AgentKind::kPedestrian);
      m.agent = sc_.agents_.size();
      sc_.agents_.push_back(std::move(a));
      movers_.push_back(std::move(m));
    }
  }

  void addParked(Agent a, const Eigen::Vector2d& c, double yaw) {
    const size_t steps = size_t(std::llround((sc_.t_end_ - sc_.t_begin_) / sc_.step_)) + 1;
    a.track.assign(steps, AgentState{c, yaw, 0.0});
    sc_.agents_.push_back(std::move(a));
  }

  /// Parked cars in the lots (other flat) beside the road.
  void placeParked() {
    const int n = rng_.uniformInt(0, max_parked_);
    const Path road = piecePath(sc_.pieces_[0]);
    const double s_ego = nearestS(road, ego_present_);
    for (int i = 0; i < n; ++i) {
      const double s = std::clamp(s_ego + rng_.uniform(-50.0, 50.0), 0.0, road.length());
      const double side = rng_.bernoulli(0.5) ? 1.0 : -1.0;
      Agent a = makeAgent(uint8_t(SemanticClass::kCar), AgentKind::kParked);
      const double off =
          sc_.road_half_width_ + sc_.sidewalk_width_ + rng_.uniform(1.5, 12.0) + 0.5 * a.size.y();
      const Eigen::Vector2d c = road.point(s) + road.normal(s) * side * off;
      const double yaw = road.heading(s) + (rng_.bernoulli(0.5) ? 0.0 : M_PI / 2.0);
      GroundBox probe{c, yaw, a.size, 0.0};
      if (!footprintClear(probe, sc_.road_half_width_ + sc_.sidewalk_width_ + 0.5) || !spotFree(c, c, 5.0)) {
        --next_id_;
        continue;
      }
      addParked(std::move(a), c, yaw);
    }
  }

  // --- simulation ---------------------------------------------------------------------------
  /// Gap (m, bumper to bumper) to the nearest thing on the mover's path ahead and its speed
  /// along the path; +inf if nothing within 80 m.
  void leader(size_t self, double t, double* gap, double* lead_speed) const {
    const Mover& m = movers_[self];
    *gap = std::numeric_limits<double>::infinity();
    *lead_speed = 0.0;
    const Eigen::Vector2d pos = m.position(t);
    const double lat = m.lateralAt(t + 1.0);  // where it is heading during a lane change
    for (size_t k = 0; k < movers_.size() + parked_.size(); ++k) {
      if (k == self) continue;
      Eigen::Vector2d q;
      double len, wid, spd, yaw;
      if (k < movers_.size()) {
        const Mover& o = movers_[k];
        q = o.position(t);
        len = o.length;
        wid = o.width;
        spd = o.v;
        yaw = o.path.heading(o.s);
      } else {
        const AgentState& st = sc_.agents_[parked_[k - movers_.size()]].track.front();
        q = st.position;
        const Agent& a = sc_.agents_[parked_[k - movers_.size()]];
        len = a.size.x();
        wid = a.size.y();
        spd = 0.0;
        yaw = st.yaw;
      }
      if ((q - pos).squaredNorm() > 85.0 * 85.0) continue;
      // Oncoming traffic keeps to its own lanes: braking for it would lock both up.
      if (k < movers_.size() && movers_[k].reacts && std::cos(wrapAngle(yaw - m.path.heading(m.s))) < -0.5)
        continue;
      const double corridor = 0.5 * (m.width + wid) + 0.2;
      for (double ahead = 1.0; ahead <= 80.0; ahead += 1.0) {
        const double s = m.s + ahead;
        const Eigen::Vector2d d = q - (m.path.point(s) + m.path.normal(s) * lat);
        const double h = m.path.heading(s);
        const double lon = d.x() * std::cos(h) + d.y() * std::sin(h),
                     lat_off = -d.x() * std::sin(h) + d.y() * std::cos(h);
        if (std::abs(lon) <= 0.5 && std::abs(lat_off) < corridor) {
          const double g = ahead - 0.5 * (m.length + len);
          if (g < *gap) {
            *gap = g;
            *lead_speed = spd * std::cos(wrapAngle(yaw - m.path.heading(s)));
          }
          break;
        }
      }
    }
    if (m.stop_s > 0.0 && m.s < m.stop_s) {
      const double g = m.stop_s - m.s - 0.5 * m.length;
      if (g < *gap) {
        *gap = g;
        *lead_speed = 0.0;
      }
    }
  }

  void simulate() {
    for (size_t i = 0; i < sc_.agents_.size(); ++i)
      if (sc_.agents_[i].kind == AgentKind::kParked) parked_.push_back(i);
    const size_t steps = size_t(std::llround((sc_.t_end_ - sc_.t_begin_) / sc_.step_)) + 1;
    std::vector<std::vector<AgentState>> tracks(movers_.size());
    const double dt = sc_.step_;
    for (size_t k = 0; k < steps; ++k) {
      const double t = sc_.t_begin_ + double(k) * dt;
      for (size_t i = 0; i < movers_.size(); ++i) {
        const Mover& m = movers_[i];
        const double ds = 0.05;
        const double lat0 = m.lateralAt(t), lat1 = m.lateralAt(t + ds / std::max(m.v, 0.5));
        const double slope = m.v > 0.05 ? std::atan2(lat1 - lat0, ds) : 0.0;
        tracks[i].push_back({m.position(t), wrapAngle(m.path.heading(m.s) + slope), m.v});
      }
      if (k + 1 == steps) break;
      // Intelligent Driver Model (Treiber et al.) for everything that reacts.
      std::vector<double> accel(movers_.size(), 0.0);
      for (size_t i = 0; i < movers_.size(); ++i) {
        const Mover& m = movers_[i];
        if (!m.reacts) continue;
        double v0 = m.v_des;
        if (t >= m.slow_t0 && t < m.slow_t1) v0 *= m.slow_factor;
        v0 = std::max(v0, 0.1);
        double gap, vl;
        leader(i, t, &gap, &vl);
        const double s0 = 2.0, T = 1.2;
        double a = m.a_max * (1.0 - std::pow(m.v / v0, 4.0));
        if (std::isfinite(gap)) {
          const double s_star =
              s0 + std::max(0.0, m.v * T + m.v * (m.v - vl) / (2.0 * std::sqrt(m.a_max * m.b_comf)));
          a -= m.a_max * std::pow(s_star / std::max(gap, 0.1), 2.0);
        }
        accel[i] = std::clamp(a, -8.0, m.a_max);
      }
      for (size_t i = 0; i < movers_.size(); ++i) {
        Mover& m = movers_[i];
        if (m.reacts) {
          const double v_new = std::max(0.0, m.v + accel[i] * dt);
          m.s += 0.5 * (m.v + v_new) * dt;
          m.v = v_new;
        } else {
          m.s += m.v * dt;
        }
      }
    }
    for (size_t i = 0; i < movers_.size(); ++i) {
      if (movers_[i].agent == SIZE_MAX)
        sc_.ego_track_ = std::move(tracks[i]);
      else
        sc_.agents_[movers_[i].agent].track = std::move(tracks[i]);
    }
  }

  struct LaneInfo {
    Path path;
    int direction = 0;
    int lane = 0;
  };

  Scene& sc_;
  Rng& rng_;
  int lanes_ = 1;
  bool ew_green_ = true;
  double speed_scale_ = 1.0;     // desired speeds of vehicles and cyclists x this (drawTrafficMix)
  int max_parked_ = 0;           // parked cars: 0..this
  double standing_share_ = 0.0;  // sidewalk pedestrians standing still

  uint32_t next_id_ = 1;
  Eigen::Vector2d ego_present_ = Eigen::Vector2d::Zero();
  std::vector<LaneInfo> lanes_info_;
  std::vector<Mover> movers_;
  std::vector<size_t> parked_;
};

Scene Scene::generate(const SceneParams& params, Rng& rng, double t_begin, double t_end, double step) {
  Scene s;
  s.params_ = params;
  SceneBuilder(s, rng).build(t_begin, t_end, step);
  return s;
}

uint8_t Scene::groundClassAt(const Eigen::Vector2d& p) const {
  double d = std::numeric_limits<double>::max();
  for (const RoadPiece& piece : pieces_) d = std::min(d, piece.distance(p));
  if (d < median_half_width_) return uint8_t(SemanticClass::kOtherFlat);
  if (d < road_half_width_) return uint8_t(SemanticClass::kDriveableSurface);
  if (d < road_half_width_ + sidewalk_width_) return uint8_t(SemanticClass::kSidewalk);
  // Beyond the sidewalk: terrain, with 12 m blocks of paved lots (other flat) here and there.
  const int64_t bx = int64_t(std::floor(p.x() / 12.0)), by = int64_t(std::floor(p.y() / 12.0));
  const uint64_t h =
      mixHash(uint64_t(bx) * 0x9e3779b97f4a7c15ULL ^ uint64_t(by) * 0xc2b2ae3d27d4eb4fULL ^ lot_salt_);
  return (h % 5 == 0) ? uint8_t(SemanticClass::kOtherFlat) : uint8_t(SemanticClass::kTerrain);
}

double Scene::groundHeightAt(const Eigen::Vector2d& p) const {
  return groundClassAt(p) == uint8_t(SemanticClass::kSidewalk) ? kKerb : 0.0;
}

AgentState Scene::stateAt(const std::vector<AgentState>& track, double t) const {
  if (track.empty()) return {};
  const double x = (t - t_begin_) / step_;
  const long k = std::clamp<long>(long(std::floor(x)), 0, long(track.size()) - 1);
  const long k1 = std::min<long>(k + 1, long(track.size()) - 1);
  const double f = std::clamp(x - double(k), 0.0, 1.0);
  AgentState a = track[size_t(k)], b = track[size_t(k1)];
  if (f < 1e-9) return a;
  AgentState r;
  r.position = a.position + f * (b.position - a.position);
  r.yaw = wrapAngle(a.yaw + f * wrapAngle(b.yaw - a.yaw));
  r.speed = a.speed + f * (b.speed - a.speed);
  return r;
}

Eigen::Isometry3d Scene::egoPose(double t) const {
  const AgentState e = egoAt(t);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(e.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(e.position.x(), e.position.y(), params_.lidar_height);
  return T;
}

}  // namespace occ4d::sim
