#pragma once
// The learned planner's scorer (Drive-OccWorld's planner is learned from demonstrations; ST-P3's
// cost alone is hand-set): a small network that scores each sampled candidate from what the
// occupancy-based cost measures along it (model/planner cost.hpp WaypointMeasures on every future
// BEV layer), its shape, the ego state and the command. Trained by imitation of the simulator's
// expert with a margin against candidates that collide (model/learned_planner/train.py,
// MODEL_CARD.md); run here with OpenCV dnn on the CPU, the same machinery as the learned
// forecaster. The ONNX model is compiled into the library, so that model/ reads no files.
//
// The scorer only ranks: the planner keeps hard safety itself (planner.cpp): a candidate whose
// footprint covers a cell of forecast movable probability >= collision_threshold is never
// preferred over one that does not.

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/action.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/planner/cost.hpp"
#include "occ4d/planner/params.hpp"
#include "occ4d/planner/trajectory.hpp"

namespace occ4d::planner {

/// The layout the network was trained on: six waypoints at 0.5 s (3 s), sixteen values per
/// waypoint, then the trajectory's and the ego's.
struct LearnedScorerLayout {
  static constexpr int kSteps = 6;
  static constexpr double kDt = 0.5;
  static constexpr int kPerStep = 16;
  static constexpr int kGlobal = 17;
  static constexpr int kFeatures = kSteps * kPerStep + kGlobal;  // 113
  /// Lateral offsets (m, left positive) of the road probes beside each waypoint and the ego.
  static constexpr double kProbes[6] = {5.25, 3.5, 1.75, -1.75, -3.5, -5.25};
};

/// The network's input for candidates [begin, end) of `candidates`, row-major
/// (end - begin) x kFeatures, scaled to order one (the scaling is part of the definition: train.py
/// reads exactly these rows from occ4d-plan-data). Per waypoint j: log1p of the movable sums over
/// the footprint, its margin and the headway box; off-road and unknown-ground footprint cells / 20;
/// [obstacle cells > 0]; volume; x / 30, y / 10 and the heading. Then: the final speed (finite difference) /
/// 15, its change from v0 / 5, max lateral and longitudinal acceleration and jerk / 5, v0 / 15, curvature *
/// 10 and the command one-hot (left, forward, right; all 0 without one). `colliding[k]` gets the number of
/// waypoints whose footprint covers an obstacle cell (the hard safety test); with `colliding` null
/// the test is not run (the planner has it from learnedScorerCollisions). The maps must have kSteps
/// layers.
void learnedScorerFeatures(const CostMaps& maps, const std::vector<Candidate>& candidates, size_t begin,
                           size_t end, const EgoState& ego, std::optional<Command> command,
                           const PlannerParams& params, std::vector<float>* features,
                           std::vector<int>* colliding);
/// The same for any trajectories whose waypoint j lies on layer j (client trajectories to check).
void learnedScorerFeatures(const CostMaps& maps, const std::vector<const Trajectory*>& trajectories,
                           const EgoState& ego, std::optional<Command> command, const PlannerParams& params,
                           std::vector<float>* features, std::vector<int>* colliding);

/// `colliding` alone, exactly as learnedScorerFeatures counts it, at a fraction of the cost: the
/// planner tests every candidate's hard safety first and measures only those that can be chosen.
void learnedScorerCollisions(const CostMaps& maps, const std::vector<const Trajectory*>& trajectories,
                             const PlannerParams& params, std::vector<int>* colliding);

/// Whether the learned scorer can score plans on these layer times (1 to kSteps layers, kDt
/// apart), or why not (the planner then falls back to the cost and says so).
Status learnedScorerAccepts(const std::vector<double>& layer_times);

class LearnedScorer {
 public:
  /// Loads and checks the model (one pass on a zero row): a model of another layout fails here.
  static StatusOr<std::shared_ptr<const LearnedScorer>> create(const std::string& onnx);
  /// The model compiled into the library (model/learned_planner/planner.onnx), loaded once.
  static StatusOr<std::shared_ptr<const LearnedScorer>> builtin();

  ~LearnedScorer();
  LearnedScorer(const LearnedScorer&) = delete;
  LearnedScorer& operator=(const LearnedScorer&) = delete;

  /// One score per feature row (higher = preferred). Thread-safe: OpenCV nets are not, so each
  /// concurrent call takes its own network from a small pool (made on first need from the bytes).
  StatusOr<std::vector<float>> score(const std::vector<float>& features) const;
  /// The row count a pass over `rows` rows runs on (score pads with rows of zeros): a few buckets,
  /// so that the pool's networks keep their shapes. A caller with its rows already padded to it
  /// saves score the copy; the scores beyond its own rows are then the padding's.
  static size_t passRows(size_t rows);

 private:
  struct Pool;
  explicit LearnedScorer(std::unique_ptr<Pool> pool);
  std::unique_ptr<Pool> pool_;
};

}  // namespace occ4d::planner
