#pragma once
// The embedded default world model (docs/DESIGN.md "World model"): instances from flow, per-instance
// CTRV motion from their centre history, rolled forward with an uncertainty that grows with the
// horizon; static classes stay in the world frame; the action condition fixes the ego's poses.

#include "occ4d/forecast/ego_motion.hpp"
#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/instances.hpp"
#include "occ4d/forecast/motion.hpp"

namespace occ4d::forecast {

struct KinematicParams {
  EgoMotionParams ego;
  InstanceParams instances;
  MotionFitParams fit;
  /// Association of instances across history frames: centre distance gate (m), grown by half per
  /// missed frame, and a penalty (m) for a class change (perception flickers between classes).
  double assoc_gate_m = 2.0;
  double class_mismatch_penalty_m = 1.0;
  /// A track not seen in the last frames is kept (an occlusion, not a disappearance) for this
  /// many history frames, its probability scaled by `occluded_factor` per missed frame.
  int max_missed_frames = 2;
  float occluded_factor = 0.7f;
  /// Instances with no motion evidence (one frame, no flow) stay put; their probability decays
  /// by this factor per step because they may well be moving.
  float unknown_motion_decay = 0.85f;
  /// Motion comes from flow votes: a voxel's backward flow points at its instance's centre one
  /// frame earlier (at the instance's first frame, at its own centre), so the votes of a frame are
  /// an exact centre, where the mean of the seen voxels is not (a one-sided LiDAR view, an object
  /// cut off by the grid's edge). The first vote of a track that lies within this distance (m) of
  /// the next frame's vote is the same centre (a first sighting, or no motion), not an earlier one.
  double same_centre_tolerance_m = 0.3;
  /// A track with fewer than two exact centres takes its velocity from the mean of its voxels in
  /// its last two frames only when that mean is comparable: the instance touches neither frame's
  /// grid edge, its voxel count changes by at most this factor and its xy extent by at most
  /// `extent_change_voxels` voxels. Otherwise its motion is unknown (no phantom motion from a
  /// view that changes).
  double comparable_count_ratio = 1.5;
  double extent_change_voxels = 1.5;
  /// Emit carried-forward (occluded) instances at step 0 only in cells the present frame did not
  /// observe: step 0 is the present, and where the present was observed it says what is there.
  bool carried_forward_at_present_only_unobserved = true;
  /// Along-track position uncertainty after tau seconds at speed s:
  ///   sigma = hypot(speed_rel_sigma * s * tau, 0.5 * accel_sigma * tau^2).
  double speed_rel_sigma = 0.05;
  double accel_sigma = 0.5;  ///< m/s^2
  /// The probability of an instance is spread over `spread_samples` positions within
  /// +- spread_extent * sigma along its path (Gaussian weights); 1 disables the spread.
  int max_spread_samples = 5;
  double spread_extent = 2.0;
  /// The most likely (nominal) position keeps at least this probability to the power j (times the
  /// voxel's own), so that small objects under a wide spread are not lost below a threshold.
  float nominal_confidence = 0.9f;
  /// Per-class motion limits; defaults from defaultLimitsForClass().
  MotionLimits limits(int cls) const { return defaultLimitsForClass(cls); }
};

class KinematicForecaster final : public Forecaster {
 public:
  explicit KinematicForecaster(KinematicParams params = {}) : params_(params) {}
  std::string_view name() const override { return "kinematic"; }
  Status forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                  const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const override;
  const KinematicParams& params() const { return params_; }

 private:
  KinematicParams params_;
};

/// The baseline: the present frame repeated for every step (no motion at all), on the output grid.
/// The ego poses still follow the action, so ego-centric windows can be compared.
class StaticForecaster final : public Forecaster {
 public:
  explicit StaticForecaster(EgoMotionParams ego = {}) : ego_(ego) {}
  std::string_view name() const override { return "static"; }
  Status forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                  const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const override;

 private:
  EgoMotionParams ego_;
};

}  // namespace occ4d::forecast
