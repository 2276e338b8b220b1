#pragma once
// Defaults every planning-related part shares, defined once: the ego footprint (the planner's
// cost, the planning metrics, renders, the simulator's ego, the client's EgoInput "0 = default")
// and the reference cost weights (the planner's CostWeights and the client's).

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

}  // namespace occ4d
