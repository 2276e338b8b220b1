#pragma once
// The occupancy-based planner (Drive-OccWorld eq. 3, after ST-P3): sample candidates, cost them
// against the future BEV layers, take the argmin. Also: costing client trajectories ("check") and
// continuous forecasting and planning ("rollout", eq. 2-3) around a forecaster callback.
//
// Thread safety: a Planner is immutable after construction; plan / check / rollout are const and
// keep no state, so one instance serves any number of threads. CostMaps are immutable too.

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/action.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/planner/bev.hpp"
#include "occ4d/planner/cost.hpp"
#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/planner/params.hpp"
#include "occ4d/planner/trajectory.hpp"

namespace occ4d::planner {

struct PlanInput {
  EgoState ego;
  std::optional<Command> command;             ///< picks a third of the candidates; none: all of them
  std::optional<CostWeights> weights;         ///< replaces PlannerParams::weights for this request
  std::optional<Eigen::Vector2d> target_ego;  ///< goal point (present ego frame) for the progress term
  std::optional<uint64_t> seed;               ///< replaces PlannerParams::seed
  std::optional<int> top_k;                   ///< replaces PlannerParams::top_k

  /// Finite values, valid weights, top_k in [0, max_top_k].
  Status isValid(const PlannerParams& params) const;
};

struct [[nodiscard]] PlanResult {
  Status status = Status::error("not planned");    ///< ok, or why there is no plan
  TrajectoryEvaluation best;                       ///< waypoints at the layers' times
  std::vector<TrajectoryEvaluation> alternatives;  ///< the next top_k by total cost, best first
  size_t candidates_sampled = 0;
  size_t candidates_evaluated = 0;  ///< the command's third (all without one): the argmin is over these
  size_t candidates_costed = 0;     ///< of those, costed on the maps before the bound ruled the rest out
                                    ///< (learned: measured and scored, the hard safety groups that can win)
  Scorer scorer = Scorer::kCost;    ///< what ranked the candidates
  /// Why a learned planner ranked by cost this time (layers it was not trained on), else empty.
  std::string scorer_note;
  size_t candidates_colliding = 0;  ///< learned: candidates that failed the hard safety test
};

struct CheckInput {
  std::vector<Trajectory> trajectories;  ///< each waypoint's t must match a layer within time_tolerance
  std::optional<CostWeights> weights;
  std::optional<Eigen::Vector2d> target_ego;
  std::optional<EgoState> ego;  ///< present speed, if known: comfort then starts from it (as plan does)
  /// Waypoints with a NaN heading get it from the direction of travel (fillHeadingsFromPositions).
};

struct [[nodiscard]] CheckResult {
  Status status = Status::error("not checked");
  std::vector<TrajectoryEvaluation> evaluations;  ///< one per trajectory, same order
  /// With the learned scorer (and layers it accepts): its score per trajectory, the same number
  /// plan ranks candidates by (higher = preferred); empty otherwise.
  std::vector<double> learned_scores;
  Scorer scorer = Scorer::kCost;
  std::string scorer_note;
};

/// What the forecaster callback of a rollout receives: the executed step and the action condition
/// the next forecast is conditioned on (eq. 3-4: the planned tau_{t+1} becomes a_{t+1}).
struct RolloutAction {
  int step = 0;            ///< 1..N: the step just executed
  double t = 0.0;          ///< s since the rollout started
  ActionCondition action;  ///< velocity, curvature and trajectory (dx, dy per step) of the plan
  Eigen::Isometry2d T_prev_ego = Eigen::Isometry2d::Identity();  ///< new ego pose in the previous ego frame
  Eigen::Isometry2d T_start_ego =
      Eigen::Isometry2d::Identity();  ///< new ego pose in the rollout's start frame
  EgoState ego;                       ///< the ego state the next plan starts from
};

/// Forecast for the next horizon in the new ego frame; a failed Status stops the rollout.
using ForecastFn = std::function<StatusOr<PlanningScene>(const RolloutAction& action)>;

struct RolloutStep {
  PlanResult plan;                ///< planned in the ego frame of this step
  Eigen::Isometry2d T_start_ego;  ///< the ego pose this step planned from, in the start frame
  double t = 0.0;                 ///< s since the start
};

struct [[nodiscard]] RolloutResult {
  Status status = Status::error("not rolled out");
  std::vector<RolloutStep> steps;        ///< one per plan made
  std::vector<Waypoint> executed_start;  ///< executed poses, start frame, t since start
};

class Planner {
 public:
  /// Throws std::invalid_argument with PlannerParams::isValid's message when params are invalid,
  /// or when params.scorer is kLearned and `scorer` is null and the built-in model cannot load.
  explicit Planner(PlannerParams params = {}, std::shared_ptr<const LearnedScorer> scorer = nullptr);
  const PlannerParams& params() const { return params_; }
  /// The same planner for an ego of another size (length and width in m, > 0), sharing this one's
  /// sample cache and scorer: the candidates do not depend on the ego's size. Throws as the
  /// constructor does when the size is invalid.
  Planner withEgoSize(double length, double width) const;

  /// Best trajectory, its cost per term, per-waypoint collision and clearance, and alternatives.
  PlanResult plan(const CostMaps& maps, const PlanInput& request) const;
  /// Builds the cost maps from the scene first (use the CostMaps overload to reuse them).
  PlanResult plan(const PlanningScene& scene, const PlanInput& request) const;

  /// Cost, per-waypoint collision flags and clearance, first time of collision of each trajectory.
  CheckResult check(const CostMaps& maps, const CheckInput& request) const;
  CheckResult check(const PlanningScene& scene, const CheckInput& request) const;

  /// Continuous forecasting and planning for `steps` steps: plan on `initial`, execute the first
  /// waypoint, ask `forecast` for the next horizon conditioned on the plan, plan again.
  RolloutResult rollout(const PlanningScene& initial, const PlanInput& request, int steps,
                        const ForecastFn& forecast) const;

  /// CostMaps::build with this planner's params.
  StatusOr<CostMaps> prepare(const PlanningScene& scene) const { return CostMaps::build(scene, params_); }

 private:
  PlanResult planByCost(const CostMaps& maps, const PlanInput& request,
                        const std::vector<Candidate>& candidates, size_t begin, size_t end) const;
  PlanResult planLearned(const CostMaps& maps, const PlanInput& request,
                         const std::vector<Candidate>& candidates, size_t begin, size_t end) const;

  /// The sampler's output is a pure function of (ego state, layer times, seed): the last few are
  /// kept, so that requests from one ego state (every module of a car asks about the same ego)
  /// sample once. Shared by the planner's threads behind a mutex; the candidates are immutable.
  std::shared_ptr<const std::vector<Candidate>> candidatesFor(const EgoState& ego,
                                                              const std::vector<double>& times,
                                                              uint64_t seed) const;

  PlannerParams params_;
  std::shared_ptr<const LearnedScorer> scorer_;  ///< set when params_.scorer is kLearned
  struct SampleCache;
  std::shared_ptr<SampleCache> samples_;  ///< shared by copies of the planner (same params)
};

/// The action condition a forecaster gets from a planned trajectory (eq. 3-4): per-step (dx, dy),
/// each in the ego frame of the step before, and the first step's velocity and curvature.
ActionCondition actionFromTrajectory(const Trajectory& trajectory, std::optional<Command> command);

}  // namespace occ4d::planner
