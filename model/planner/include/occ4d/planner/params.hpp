#pragma once
// Every tunable of the planner, with its defaults in one place (docs/DESIGN.md "Planner": ST-P3's
// sampler and Drive-OccWorld's occupancy-based cost). YAML / CLI / requests only override these.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "occ4d/model/planning_defaults.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/planner/bev.hpp"

namespace occ4d::planner {

/// The cost weights (model/core planning_defaults.hpp: one definition for planner, server and
/// client; docs/DESIGN.md; ST-P3 cfg.COST_FUNCTION).
using occ4d::CostWeights;

/// What ranks the sampled candidates: the occupancy-based cost (argmin, ST-P3 / Drive-OccWorld's
/// hand-set weights) or the learned scorer (learned_scorer.hpp) among the candidates that pass the
/// hard safety test.
enum class Scorer : uint8_t { kCost, kLearned };

struct PlannerParams {
  Scorer scorer = Scorer::kCost;

  // --- Sampler (ST-P3 stp3/utils/sampler.py) ---
  int num_candidates = 1800;           ///< divisible by 3: the command picks a third
  double straight_fraction = 0.2;      ///< straight lines; the rest are curves, half mirrored
  double circle_probability = 0.2;     ///< a curve is a circle with this probability, else a clothoid
  double min_circle_curvature = 0.01;  ///< 1/m; circles of the ego's curvature, at least this
  double clothoid_alpha_min = 6.0;     ///< clothoid scale alpha ~ U(min, max) m: curvature rate pi/alpha^2
  double clothoid_alpha_max = 80.0;
  double accel_min = -3.0;  ///< m/s^2, a ~ U(min, max)
  double accel_max = 7.0;
  double speed_max = 15.0;  ///< m/s, v ~ U(0, max) with random_speed_probability, else v0
  double random_speed_probability = 0.8;
  uint64_t seed = 20220711;  ///< sampler seed: same seed and ego state, same candidates

  // --- Ego vehicle (occ4d::kEgoLength x kEgoWidth: the nuScenes ego, as in ST-P3 cfg.EGO) ---
  double ego_length = kEgoLength;  ///< m, along the heading
  double ego_width = kEgoWidth;    ///< m
  /// Footprint centre ahead of the waypoint along the heading (m). ST-P3 uses 0.5 m for the
  /// nuScenes LiDAR-to-body offset; occ4d waypoints are the body centre, hence 0.
  double footprint_forward_offset = 0.0;

  // --- Cost terms (ST-P3 stp3/cost.py, Drive-OccWorld "Occupancy-based Cost Function") ---
  CostWeights weights;
  double safety_margin = 1.0;        ///< m, the footprint inflated on each side for the speed term
  double headway_distance = 10.0;    ///< m ahead along the heading where the footprint is tested
  double driveable_threshold = 0.5;  ///< a cell with driveable_prob below is off-road (where known)
  /// Road safety of a footprint cell whose ground is unknown (BevLayer::known_prob below
  /// driveable_threshold: never observed, or only free space above it), as a fraction of an
  /// off-road cell's: unobserved road is neither road nor off-road. 1 = today's rule before the
  /// tri-state (unknown counts as off-road); 0 = unknown is free to drive.
  double unknown_road_cost = 0.5;
  double collision_threshold = 0.5;  ///< a cell with movable_prob at or above is an obstacle
  /// Added to agent safety (times its weight, outside the term clamp) for each waypoint whose
  /// footprint covers an obstacle cell (the test of the collision flag). 0 = the reference cost,
  /// where a collision costs its overlapping cells (~8 for a car's corner) -- less than following a
  /// car 10 m behind costs in headway, so the planner would stop and be run into from behind.
  double collision_penalty = 1000.0;
  /// The learned planner's hard safety test also checks the box the collision metric scores
  /// (ST-P3 / UniAD, occ4d-plan-eval): heading from the previous waypoint, centre this far ahead
  /// along it (m); on a tight turn it parts from the curve's own heading by tens of degrees.
  double safety_extend_ahead = 0.5;
  /// ... widened by this on each side (m), a margin for the discretisation of the two grids.
  double safety_extend_side = 0.2;
  /// ... and lengthened by this at each end (m): half a BEV cell (0.25 m). An object's edge can lie
  /// up to half a cell beyond the cells it marks, and the metric tests the objects' own voxels.
  double safety_extend_length = 0.25;
  double term_clamp = 100.0;         ///< each term per waypoint is clamped to [0, this] (ST-P3)
  double comfort_max_lat_acc = 3.0;  ///< m/s^2 before comfort costs anything
  double comfort_max_lon_acc = 3.0;  ///< m/s^2
  double comfort_max_jerk = 1.0;     ///< m/s^3

  // --- Outputs ---
  int top_k = 5;                 ///< alternatives returned besides the best
  int max_top_k = 100;           ///< requests asking more are rejected
  double max_clearance = 10.0;   ///< m; clearances are searched (and reported) up to this
  double time_tolerance = 0.05;  ///< s; a checked waypoint must be this close to a layer's time

  // --- Inputs ---
  BevGrid grid;  ///< default BEV grid the server rasterises into
  RasterParams raster;
  int max_layers = 16;  ///< scenes with more future layers are rejected

  Status isValid() const;
};

/// Named sampler settings (the speed and acceleration draws; shapes and count stay ST-P3's).
///  - kReference: docs/DESIGN.md / ST-P3: a ~ U(-3, 7) m/s^2, start speed ~ U(0, 15) m/s for 80 % of the
///    candidates, else the ego's present speed. The defaults of PlannerParams.
///  - kEgoSpeed: every candidate starts at the ego's present speed (a car cannot jump to another
///    speed within the first 0.5 s) and a ~ U(kEgoSpeedAccelMin, kEgoSpeedAccelMax): the
///    reference's braking, a moderate acceleration. With the reference weights (progress 0.5 per
///    metre against comfort 0.1) the reference draws make the planner take the fastest candidate
///    that looks safe, 2-3 times the distance the driver covers, into what an imperfect forecast
///    misses; these keep it near the ego's own speed unless the cost says otherwise
///    (docs/PLANNER.md "Planning on simulated sequences" has the measurements).
enum class SamplerProfile : uint8_t { kReference, kEgoSpeed };
inline constexpr double kEgoSpeedAccelMin = -3.0;
inline constexpr double kEgoSpeedAccelMax = 2.0;

/// The planners a user picks by name (server key `planner`, occ4d-plan-eval --planner): a sampler
/// profile and a scorer.
///  - kReference: reference sampler, cost argmin (ST-P3 / docs/DESIGN.md as written).
///  - kEgoSpeed: ego-speed sampler, cost argmin.
///  - kLearned: ego-speed sampler, learned scorer; the default (docs/PLANNER.md has the figures).
enum class PlannerProfile : uint8_t { kReference, kEgoSpeed, kLearned };
inline constexpr PlannerProfile kDefaultPlannerProfile = PlannerProfile::kLearned;
std::string_view plannerProfileName(PlannerProfile p);
/// "reference", "ego-speed" or "learned"; nullopt for anything else.
std::optional<PlannerProfile> plannerProfileFromName(std::string_view name);
/// Sets the sampler fields and the scorer the profile names; the others keep their values.
void applyPlannerProfile(PlannerProfile profile, PlannerParams* params);
std::string_view scorerName(Scorer s);

std::string_view samplerProfileName(SamplerProfile s);
/// "reference" or "ego-speed"; nullopt for anything else.
std::optional<SamplerProfile> samplerProfileFromName(std::string_view name);
/// Sets the sampler fields of `params` that the profile names; the others keep their values.
void applySamplerProfile(SamplerProfile s, PlannerParams* params);

}  // namespace occ4d::planner
