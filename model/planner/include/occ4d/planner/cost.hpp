#pragma once
// Drive-OccWorld's occupancy-based cost function (after ST-P3, stp3/cost.py), evaluated fast on
// per-layer summed-area tables.
//
// Per waypoint i, against the layer of its own time (eq. 3: f_o(s_{t+1}, tau*)):
//   safety  = w_s * ( sum_{cells in F} M  +  v_i * sum_{cells in F+margin} M )   (ST-P3 SafetyCost)
//   headway = w_h * sum_{cells in F shifted headway_distance ahead} M * [D >= thr] (HeadwayCost)
//   road    = w_r * #{cells in F with D < thr, or outside the grid}             (Rule)
//   volume  = w_v * V(cell under the waypoint)                                   (Cost_Volume)
// each clamped to [0, term_clamp]; then safety += w_s * collision_penalty when F covers a cell with
// M >= collision_threshold (not clamped; 0 = the reference cost); per trajectory
//   comfort  = w_c * sum over lat. acc., lon. acc., jerk of (max|.| - limit)_+^2  (Comfort)
//   progress = -w_p * max_i x_i  (+ w_p * |p_f - target|^2 with a target)        (Progress)
// and total = sum over waypoints + comfort + progress.
// F is the ego footprint (length x width) rotated by the heading; a cell belongs to it when its
// centre lies in the closed rectangle. Footprint sums read the movable probability quantised to
// q(M) = round(M * 65535) / 65535 (the tables hold exact integers); everything else is unquantised. M, D, V
// are the movable, driveable and volume maps; v_i the finite-difference speed |p_i - p_{i-1}| / (t_i -
// t_{i-1}). Outside the grid nothing is movable or volume, and nothing is driveable.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/planner/bev.hpp"
#include "occ4d/planner/params.hpp"
#include "occ4d/planner/trajectory.hpp"

namespace occ4d::planner {

struct CostBreakdown {
  double safety = 0.0;
  double headway = 0.0;
  double road = 0.0;
  double volume = 0.0;
  double comfort = 0.0;
  double progress = 0.0;
  double total() const { return safety + headway + road + volume + comfort + progress; }
};

struct WaypointEvaluation {
  double t = 0.0;
  double safety = 0.0, headway = 0.0, road = 0.0, volume = 0.0;  ///< this waypoint's terms
  bool collision = false;  ///< the footprint covers a cell with movable_prob >= collision_threshold
  double clearance = 0.0;  ///< m from the footprint to the nearest such cell centre (<= max_clearance)
};

/// The unweighted measurements behind one waypoint's terms (the learned scorer's inputs): sums
/// of the movable probability over the footprint and over its inflation, of movable probability on
/// road over the footprint moved ahead, footprint cells off-road / of unknown ground / off the grid,
/// cells with movable_prob >= collision_threshold, and the volume under the waypoint.
struct WaypointMeasures {
  double movable = 0.0, margin = 0.0, headway = 0.0;
  double offroad = 0.0, unknown = 0.0, obstacle = 0.0, volume = 0.0;
};

struct TrajectoryEvaluation {
  Trajectory trajectory;
  CostBreakdown cost;  ///< per term, summed over waypoints
  std::vector<WaypointEvaluation> waypoints;
  std::optional<double> first_collision_t;  ///< time of the first colliding waypoint
  int candidate_index = -1;                 ///< rank in the sorted sampler output (-1: client trajectory)
};

/// The quantisation footprint sums see: round(p * 65535), as an integer.
inline uint32_t quantizeProbability(float p) { return uint32_t(double(p) * 65535.0 + 0.5); }

/// The per-layer tables the fast cost reads, built once per scene and reusable by many requests
/// (they depend on the thresholds of the params, not on the weights). Immutable: safe to share
/// between threads.
class CostMaps {
 public:
  /// Validates the scene (sizes, finite values in [0, 1], times) and builds the tables.
  static StatusOr<CostMaps> build(const PlanningScene& scene, const PlannerParams& params);

  const BevGrid& grid() const { return grid_; }
  size_t numLayers() const { return layers_.size(); }
  double layerTime(size_t j) const { return layers_[j].t; }
  std::vector<double> layerTimes() const;

  /// Per-waypoint terms (weighted, clamped) of pose i on layer j, as in the file comment.
  /// `speed` is the finite-difference speed that weights the margin term.
  void waypointTerms(size_t j, const Waypoint& wp, double speed, const CostWeights& w, const PlannerParams& p,
                     WaypointEvaluation* out) const;
  /// The same for a pose given by position and the cosine / sine of its heading (the planner's
  /// hot loop computes those once per waypoint).
  void waypointTerms(size_t j, double x, double y, double cos_h, double sin_h, double speed,
                     const CostWeights& w, const PlannerParams& p, WaypointEvaluation* out) const;
  /// Every measurement of pose (x, y, heading) on layer j, whatever the weights: what the
  /// weighted terms are made of (road = offroad + unknown_road_cost * unknown).
  WaypointMeasures waypointMeasures(size_t j, double x, double y, double cos_h, double sin_h,
                                    const PlannerParams& p) const;
  /// Whether any cell of layer j with movable_prob >= collision_threshold has its centre in the
  /// square of half side `half_side` around (x, y): one table lookup that clears every box inside
  /// the square at once (whatever its heading).
  bool obstacleInSquare(size_t j, double x, double y, double half_side) const;
  /// Exactly waypointMeasures(j, x, y, cos_h, sin_h, p).obstacle > 0 (the footprint covers a cell
  /// with movable_prob >= collision_threshold), without the other sums: the learned planner's
  /// hard safety pass runs it on every candidate before it measures the few that can win.
  bool footprintCoversObstacle(size_t j, double x, double y, double cos_h, double sin_h,
                               const PlannerParams& p) const;
  /// Whether the rectangle (centre, unit heading (ch, sh), half sizes) covers a cell of layer j
  /// with movable_prob >= collision_threshold (the obstacle table: the bounding box first).
  bool coversObstacle(size_t j, double cx, double cy, double ch, double sh, double half_length,
                      double half_width) const;
  /// Tri-state road at a point of layer j: 1 on the driveable surface, 0 on ground known to be
  /// something else (and off the grid), 0.5 where the ground is unknown. The learned scorer probes
  /// it beside each waypoint to see where in the road a candidate is.
  /// Inline: the learned scorer probes six points per waypoint, 36 per candidate.
  float roadAt(size_t j, double x, double y) const {
    // A floor without a libm call (as Geometry's): exact in the grid and for |v| < 2^31.
    auto floorInt = [](double v) {
      v = v < -1e9 ? -1e9 : (v > 1e9 ? 1e9 : v);
      const int i = int(v);
      return i - (v < double(i));
    };
    const int ix = floorInt((x - grid_.origin.x()) * inv_resolution_),
              iy = floorInt((y - grid_.origin.y()) * inv_resolution_);
    return grid_.containsCell(ix, iy) ? layers_[j].road(ix, iy) : 0.0f;
  }
  /// Collision flag and clearance of pose on layer j (window search up to max_clearance).
  void collisionAndClearance(size_t j, const Waypoint& wp, const PlannerParams& p,
                             WaypointEvaluation* out) const;

 private:
  /// Which sums a caller reads: the weighted cost skips those its zero weights do not need.
  struct Needs {
    bool safety = true, road = true, headway = true, obstacle = true;
  };
  WaypointMeasures measure(size_t j, double x, double y, double ch, double sh, const PlannerParams& p,
                           const Needs& need) const;

  /// Summed-area table entry: sums over the cells (ix' < ix, iy' < iy) of the quantised maps.
  /// Unsigned 32-bit and modular: a rectangle's sum is exact whenever the true sum fits, i.e. for
  /// any rectangle of fewer than 65536 cells (build() rejects footprints that could be larger).
  /// The three maps interleaved, so that one cache line serves every term reading a corner.
  // 12 bytes, naturally aligned: counts fit 16 bits for every box of < 65536 cells (modular
  // sums), and small cells keep six layers' tables small (16 bytes made glibc trim and re-fault
  // them on every build). The obstacle count has a table of its own (ObstacleSat), so that no
  // field is misaligned (a packed 14-byte cell is undefined behaviour to read through uint32_t).
  struct Sat {         // no initialisers: allocated uninitialised, written once
    uint32_t movable;  ///< q(M)
    uint32_t headway;  ///< q(M) * [D >= driveable_threshold]
    uint16_t offroad;  ///< [D < driveable_threshold and the ground known]
    uint16_t unknown;  ///< [D < driveable_threshold and the ground unknown]
  };
  struct ObstacleSat {
    uint16_t count;  ///< [M >= collision_threshold]: what the collision flag tests
  };
  struct Layer {
    double t = 0.0;
    std::shared_ptr<const Sat[]> sat;  ///< (ny + 1) x (nx + 1), row-major over iy; shared by copies
    std::shared_ptr<const ObstacleSat[]> obstacles;  ///< the same layout
    BevArray movable;                                ///< raw, for the clearance search
    BevArray volume;
    BevArray road;  ///< 1 road, 0 known off-road, 0.5 unknown ground (roadAt)
  };

  BevGrid grid_;
  double inv_resolution_ = 1.0;  ///< 1 / grid_.resolution
  std::vector<Layer> layers_;
};

/// Comfort and progress of a whole trajectory (weighted, clamped as in ST-P3): ST-P3 takes the
/// velocities by finite differences from the origin, in the axes of the present ego frame.
/// With the ego's present velocity (the planner passes it; ST-P3's comfort does not know it), that
/// velocity is the one before the first step, so that jumping from v0 to a sampled speed costs
/// acceleration and jerk like any other change of speed.
void trajectoryTerms(const Trajectory& trajectory, const CostWeights& w, const PlannerParams& p,
                     const std::optional<Eigen::Vector2d>& target_ego, double* comfort, double* progress,
                     const std::optional<Eigen::Vector2d>& present_velocity_ego = std::nullopt);

/// Full evaluation of one trajectory whose waypoint i lies on layer layer_of[i].
TrajectoryEvaluation evaluateTrajectory(
    const CostMaps& maps, const Trajectory& trajectory, const std::vector<size_t>& layer_of,
    const CostWeights& w, const PlannerParams& p, const std::optional<Eigen::Vector2d>& target_ego,
    bool with_clearance, const std::optional<Eigen::Vector2d>& present_velocity_ego = std::nullopt);

}  // namespace occ4d::planner
