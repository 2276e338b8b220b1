#pragma once
// What every planning-related part shares, defined once: the ego footprint (the planner's cost,
// the planning metrics, renders, the simulator's ego, the client's EgoInput "0 = default") and the
// cost weights with their reference values and names (the planner's, the server's, the client's,
// the CLI's and Python's).

#include <string>
#include <string_view>
#include <utility>

#include "occ4d/model/status.hpp"

namespace occ4d {

/// The ego footprint: the nuScenes ego, as in ST-P3 cfg.EGO (docs/DESIGN.md "Planner").
inline constexpr double kEgoLength = 4.084;  ///< m, along the heading
inline constexpr double kEgoWidth = 1.85;    ///< m

/// Reference weights of the planner's cost terms (docs/DESIGN.md; ST-P3 cfg.COST_FUNCTION), in the
/// order of the IDL's CostWeights.
struct ReferenceCostWeights {
  static constexpr double safety = 1.0;
  static constexpr double headway = 1.0;
  static constexpr double road = 5.0;
  static constexpr double volume = 100.0;
  static constexpr double comfort = 0.1;
  static constexpr double progress = 0.5;
};

/// Weights of the planner's cost terms, by default the reference weights. A request may replace
/// them; every weight must be finite and >= 0.
struct CostWeights {
  double safety = ReferenceCostWeights::safety;    ///< agent safety: footprint and speed-weighted margin over
                                                   ///< movable occupancy
  double headway = ReferenceCostWeights::headway;  ///< movable occupancy on driveable area ahead
  double road = ReferenceCostWeights::road;        ///< footprint cells off the driveable surface
  double volume = ReferenceCostWeights::volume;    ///< cost map of fused obstacle probability under the ego
  double comfort =
      ReferenceCostWeights::comfort;  ///< lateral / longitudinal acceleration and jerk above their limits
  double progress =
      ReferenceCostWeights::progress;  ///< reward for distance travelled forward (and towards a target)

  /// Every weight finite and >= 0; else the clauses of those that are not, joined by "; ".
  Status isValid() const;
};

/// The weights by name, in the planner's (and the IDL's) order: the names the CLI's --weights and
/// Python's plan(weights=...) take.
inline constexpr std::pair<std::string_view, double CostWeights::*> kCostWeightNames[] = {
    {"safety", &CostWeights::safety},   {"headway", &CostWeights::headway},
    {"road", &CostWeights::road},       {"volume", &CostWeights::volume},
    {"comfort", &CostWeights::comfort}, {"progress", &CostWeights::progress}};

/// Sets the weight called `name` (kCostWeightNames) to `value`; false, `w` untouched, for any other
/// name (each caller says so in its own error type, with costWeightNameList()).
[[nodiscard]] inline bool setCostWeight(CostWeights& w, std::string_view name, double value) {
  for (const auto& [n, field] : kCostWeightNames)
    if (n == name) {
      w.*field = value;
      return true;
    }
  return false;
}

/// "safety, headway, road, volume, comfort, progress", for error messages.
inline std::string costWeightNameList() {
  std::string s;
  for (const auto& [n, field] : kCostWeightNames) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

}  // namespace occ4d
