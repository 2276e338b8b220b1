#pragma once
// The fusion rule of docs/DESIGN.md "Time layers": per voxel and per forecast step j
//     L <- clamp(lambda * L + w_j * logit(p))
// with forgetting factor lambda and a horizon weight w_j that falls with j, so that the newest
// forecast for an absolute time dominates (it has the smallest j) and older ones fade.
// Covered voxels a forecast does not list get the same update with its free probability.
// Class and flow are fused with the same weights (see VoxelBelief).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>

#include "occ4d/model/status.hpp"

namespace occ4d {

struct FusionParams {
  double forgetting = 0.7;          ///< lambda in (0, 1]
  double horizon_weight = 1.0;      ///< w_0
  double horizon_decay = 0.8;       ///< w_j = w_0 * decay^j
  float clamp_min = -2.0f;          ///< log-odds floor (OctoMap's default 0.12)
  float clamp_max = 3.5f;           ///< log-odds ceiling (~0.97)
  float occupied_threshold = 0.5f;  ///< P above which a voxel answers "occupied"

  double weight(uint32_t j) const { return horizon_weight * std::pow(horizon_decay, double(j)); }
  Status isValid() const;
};

inline float logit(float p) {
  // Probabilities of exactly 0 or 1 are legal input; keep them finite.
  const float q = std::fmin(std::fmax(p, 1e-4f), 1.0f - 1e-4f);
  return std::log(q / (1.0f - q));
}
inline float sigmoid(float l) { return 1.0f / (1.0f + std::exp(-l)); }

/// Everything a map voxel knows about one time layer.
struct VoxelBelief {
  float log_odds = 0.0f;
  uint8_t cls = 0;                                 ///< leading class (0 until a report names one)
  float class_weight = 0.0f;                       ///< support of `cls`, decays like L
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();  ///< weighted mean backward flow (world frame)
  float flow_weight = 0.0f;
};

/// Occupied report with class `cls`, probability p, flow, at horizon weight w.
void fuseReport(VoxelBelief& b, uint8_t cls, float p, const Eigen::Vector3f& flow_world, float w,
                const FusionParams& params);
/// fuseReport with logit(p) already computed (bit-identical; fusion computes it once per value).
void fuseReportLogit(VoxelBelief& b, uint8_t cls, float p, float logit_p, const Eigen::Vector3f& flow_world,
                     float w, const FusionParams& params);
/// Covered but not listed: the occupancy update with the forecast's free probability;
/// class and flow support fade by lambda.
void fuseFree(VoxelBelief& b, float p_free, float w, const FusionParams& params);
/// Log-odds only (used for voxels that exist only implicitly, as covered free space).
inline float fuseLogOddsIncrement(float L, float increment, const FusionParams& params) {
  const float v = float(params.forgetting) * L + increment;
  return std::fmin(std::fmax(v, params.clamp_min), params.clamp_max);
}
inline float fuseLogOdds(float L, float p, float w, const FusionParams& params) {
  return fuseLogOddsIncrement(L, w * logit(p), params);
}
/// fuseFree with its increment w * logit(p_free) computed once per step (bit-identical).
inline void fuseFreeIncrement(VoxelBelief& b, float increment, const FusionParams& params) {
  const float lambda = float(params.forgetting);
  b.log_odds = fuseLogOddsIncrement(b.log_odds, increment, params);
  b.class_weight *= lambda;
  b.flow_weight *= lambda;
}

/// Layer key of absolute time t: k = round(t / dt).
inline int64_t layerKey(double t, double dt) { return int64_t(std::llround(t / dt)); }

}  // namespace occ4d
