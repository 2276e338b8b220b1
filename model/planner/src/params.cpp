#include "occ4d/planner/params.hpp"

#include <cmath>
#include <sstream>

namespace occ4d::planner {
namespace {

// Collects "name must ..." clauses and joins them with "; " (in the manner of Ceres' IsValid).
class Why {
 public:
  void need(bool ok, const std::string& clause) {
    if (!ok) out_ << (first_ ? "" : "; ") << clause, first_ = false;
  }
  void need(const Status& status) { need(status.ok(), status.message); }
  Status done() const { return first_ ? Status::success() : Status::error(out_.str()); }

 private:
  std::ostringstream out_;
  bool first_ = true;
};

bool finite(double v) { return std::isfinite(v); }
bool finiteNonNegative(double v) { return std::isfinite(v) && v >= 0.0; }
bool finitePositive(double v) { return std::isfinite(v) && v > 0.0; }
bool probability(double v) { return std::isfinite(v) && v >= 0.0 && v <= 1.0; }

}  // namespace

Status RasterParams::isValid() const {
  Why why;
  why.need(std::isfinite(z_min) && std::isfinite(z_max) && z_min < z_max,
           "raster z_min must be < z_max, both finite");
  return why.done();
}

Status PlannerParams::isValid() const {
  Why why;
  why.need(num_candidates >= 3 && num_candidates % 3 == 0 && num_candidates <= 100000,
           "num_candidates must be a multiple of 3 in [3, 100000]");
  why.need(probability(straight_fraction), "straight_fraction must be in [0, 1]");
  why.need(probability(circle_probability), "circle_probability must be in [0, 1]");
  why.need(probability(random_speed_probability), "random_speed_probability must be in [0, 1]");
  why.need(finitePositive(min_circle_curvature), "min_circle_curvature must be > 0");
  why.need(finitePositive(clothoid_alpha_min) && finite(clothoid_alpha_max) &&
               clothoid_alpha_max >= clothoid_alpha_min,
           "clothoid_alpha_min must be > 0 and <= clothoid_alpha_max");
  why.need(finite(accel_min) && finite(accel_max) && accel_min <= accel_max,
           "accel_min must be <= accel_max");
  why.need(finiteNonNegative(speed_max), "speed_max must be finite and >= 0");
  why.need(finitePositive(ego_length) && finitePositive(ego_width), "ego_length and ego_width must be > 0");
  why.need(finite(footprint_forward_offset), "footprint_forward_offset must be finite");
  why.need(weights.isValid());
  why.need(finiteNonNegative(safety_margin), "safety_margin must be finite and >= 0");
  why.need(finite(headway_distance), "headway_distance must be finite");
  why.need(probability(driveable_threshold), "driveable_threshold must be in [0, 1]");
  why.need(probability(unknown_road_cost), "unknown_road_cost must be in [0, 1]");
  why.need(probability(collision_threshold) && collision_threshold > 0.0,
           "collision_threshold must be in (0, 1]");
  why.need(finiteNonNegative(collision_penalty), "collision_penalty must be finite and >= 0");
  why.need(finiteNonNegative(safety_extend_ahead) && safety_extend_ahead <= 5.0,
           "safety_extend_ahead must be in [0, 5] m");
  why.need(finiteNonNegative(safety_extend_side) && safety_extend_side <= 2.0,
           "safety_extend_side must be in [0, 2] m");
  why.need(finiteNonNegative(safety_extend_length) && safety_extend_length <= 2.0,
           "safety_extend_length must be in [0, 2] m");
  why.need(finitePositive(term_clamp), "term_clamp must be > 0");
  why.need(finiteNonNegative(comfort_max_lat_acc) && finiteNonNegative(comfort_max_lon_acc) &&
               finiteNonNegative(comfort_max_jerk),
           "comfort limits must be finite and >= 0");
  why.need(max_top_k >= 0 && top_k >= 0 && top_k <= max_top_k, "top_k must be in [0, max_top_k]");
  why.need(finitePositive(max_clearance) && max_clearance <= 100.0, "max_clearance must be in (0, 100] m");
  why.need(finitePositive(time_tolerance), "time_tolerance must be > 0");
  why.need(grid.isValid());
  why.need(raster.isValid());
  why.need(max_layers >= 1, "max_layers must be >= 1");
  return why.done();
}

std::string_view samplerProfileName(SamplerProfile s) {
  switch (s) {
    case SamplerProfile::kReference:
      return "reference";
    case SamplerProfile::kEgoSpeed:
      return "ego-speed";
  }
  return "?";
}

std::optional<SamplerProfile> samplerProfileFromName(std::string_view name) {
  for (SamplerProfile s : {SamplerProfile::kReference, SamplerProfile::kEgoSpeed})
    if (name == samplerProfileName(s)) return s;
  return std::nullopt;
}

void applySamplerProfile(SamplerProfile s, PlannerParams* params) {
  const PlannerParams reference;
  switch (s) {
    case SamplerProfile::kReference:
      params->accel_min = reference.accel_min;
      params->accel_max = reference.accel_max;
      params->random_speed_probability = reference.random_speed_probability;
      break;
    case SamplerProfile::kEgoSpeed:
      params->accel_min = kEgoSpeedAccelMin;
      params->accel_max = kEgoSpeedAccelMax;
      params->random_speed_probability = 0.0;
      break;
  }
}

std::string_view plannerProfileName(PlannerProfile p) {
  switch (p) {
    case PlannerProfile::kReference:
      return "reference";
    case PlannerProfile::kEgoSpeed:
      return "ego-speed";
    case PlannerProfile::kLearned:
      return "learned";
  }
  return "?";
}

std::optional<PlannerProfile> plannerProfileFromName(std::string_view name) {
  for (PlannerProfile p : {PlannerProfile::kReference, PlannerProfile::kEgoSpeed, PlannerProfile::kLearned})
    if (name == plannerProfileName(p)) return p;
  return std::nullopt;
}

void applyPlannerProfile(PlannerProfile profile, PlannerParams* params) {
  switch (profile) {
    case PlannerProfile::kReference:
      applySamplerProfile(SamplerProfile::kReference, params);
      params->scorer = Scorer::kCost;
      break;
    case PlannerProfile::kEgoSpeed:
      applySamplerProfile(SamplerProfile::kEgoSpeed, params);
      params->scorer = Scorer::kCost;
      break;
    case PlannerProfile::kLearned:
      applySamplerProfile(SamplerProfile::kEgoSpeed, params);
      params->scorer = Scorer::kLearned;
      break;
  }
}

std::string_view scorerName(Scorer s) { return s == Scorer::kLearned ? "learned" : "cost"; }

}  // namespace occ4d::planner
