#pragma once
// Ego trajectories and the ST-P3 trajectory sampler (straight lines, circles, clothoids).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/action.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/planner/params.hpp"

namespace occ4d::planner {

/// One future ego pose, in the present ego frame (x forward, y left).
struct Waypoint {
  double t = 0.0;                                   ///< s after the present
  Eigen::Vector2d p_ego = Eigen::Vector2d::Zero();  ///< body centre (m)
  double heading = 0.0;                             ///< rad, yaw relative to the present heading
  double speed = 0.0;                               ///< m/s (informative; costs use finite differences)
};

struct Trajectory {
  std::vector<Waypoint> waypoints;  ///< in time order; the present (t = 0, origin) is implicit
};

/// The ego at the present: what the sampler starts from.
struct EgoState {
  double speed = 0.0;      ///< v0, m/s along the heading
  double curvature = 0.0;  ///< kappa, 1/m, positive turns left
  /// Longitudinal acceleration over the last two steps (m/s^2; 0 when unknown). The sampler does
  /// not use it; the learned scorer does (where the driver's speed is heading).
  double acceleration = 0.0;

  Status isValid() const;
};

/// Which kind of curve a candidate is (for tests and diagnostics).
enum class CandidateShape : uint8_t { kStraight = 0, kCircle = 1, kClothoid = 2 };

struct Candidate {
  Trajectory trajectory;
  CandidateShape shape = CandidateShape::kStraight;
  bool mirrored = false;  ///< the curve was mirrored to the other side (ST-P3 "half mirrored")
};

/// ST-P3's sampler: params.num_candidates trajectories at the given times (s, increasing, > 0),
/// sorted by final lateral offset from most left (largest y) to most right, so that the thirds
/// are [left | forward | right] as in ST-P3's planning_model.py. Deterministic in (ego, times, seed):
/// the random draws do not depend on the horizon. Speeds never go negative: a braking candidate
/// stops and stays (ST-P3 would drive it backwards).
std::vector<Candidate> sampleCandidates(const EgoState& ego, const std::vector<double>& times,
                                        const PlannerParams& params, uint64_t seed);

/// Index range [begin, end) of the sorted candidates a command selects; all of them without one.
std::pair<size_t, size_t> commandRange(size_t num_candidates, std::optional<Command> command);

/// Heading of each waypoint from the direction of travel (for client trajectories given as points
/// only): the direction from the previous point (the origin for the first); a waypoint that does
/// not move keeps the previous heading.
void fillHeadingsFromPositions(Trajectory& trajectory);

}  // namespace occ4d::planner
