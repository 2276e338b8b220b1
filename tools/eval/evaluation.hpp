#pragma once
// The glue between the sequence format (occ4d::simio) and the metrics (occ4d::metrics): one
// MethodEvaluation per method accumulates every task of the paper's Tables 1, 2 and 4 over a set,
// and the built-in baselines give each metric its floor (static) and ceiling (oracle).

#include <string>
#include <vector>

#include "occ4d/metrics/occupancy.hpp"
#include "occ4d/metrics/planning.hpp"
#include "occ4d/metrics/vpq.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::eval {

enum class Baseline { kStatic, kOracle };

/// Static: the present ground-truth frame repeated into every future step (flow to each
/// instance's own present centre, i.e. nothing moves) and an ego that stands still.
/// Oracle: the ground truth itself, planned trajectory = the ground-truth one.
sim::SequenceData makeBaseline(const sim::SequenceData& gt, Baseline baseline);

struct EvalSettings {
  metrics::VpqParams vpq;
  metrics::EgoFootprint footprint;
};

/// Every number of one method over a set.
struct MethodReport {
  std::string name;
  int sequences = 0;
  int future_steps = 0;
  double dt = 0.5;
  metrics::OccupancyScores inflated;       ///< 2 classes: free, GMO (box-filled)
  metrics::OccupancyScores fine_gmo_gso;   ///< 3 classes: free, GMO, GSO (fine-grained)
  metrics::OccupancyScores fine_semantic;  ///< 17 classes
  double vpq = 0.0;
  int vpq_samples = 0;
  int vpq_skipped = 0;
  metrics::PanopticCounts vpq_totals;
  metrics::PlanningScores planning;
  metrics::ForecastConfusion fine_confusion{17, 1};
  metrics::ForecastConfusion inflated_confusion{2, 1};
};

class MethodEvaluation {
 public:
  MethodEvaluation(std::string name, EvalSettings settings = {});
  /// Adds one sequence; why not if the prediction does not fit the ground truth (other grid,
  /// missing frames, wrong trajectory length, ...).
  Status add(const sim::SequenceData& gt, const sim::SequenceData& pred);
  MethodReport report() const;

 private:
  std::string name_;
  EvalSettings settings_;
  int future_ = -1;
  double dt_ = 0.5;
  int sequences_ = 0;
  metrics::ForecastConfusion fine_{17, 1};
  metrics::ForecastConfusion inflated_{2, 1};
  metrics::VpqAccumulator vpq_;
  metrics::PlanningAccumulator planning_;
};

}  // namespace occ4d::eval
