#include "occ4d/model/fusion.hpp"

#include <sstream>

namespace occ4d {

Status FusionParams::isValid() const {
  std::ostringstream why;
  if (!(forgetting > 0.0 && forgetting <= 1.0)) why << "fusion.forgetting must be in (0, 1]; ";
  if (!(horizon_weight > 0.0)) why << "fusion.horizon_weight must be > 0; ";
  if (!(horizon_decay > 0.0 && horizon_decay <= 1.0)) why << "fusion.horizon_decay must be in (0, 1]; ";
  if (!(clamp_min < 0.0f && clamp_max > 0.0f)) why << "fusion.clamp_min must be < 0 < fusion.clamp_max; ";
  if (!(occupied_threshold > 0.0f && occupied_threshold < 1.0f))
    why << "fusion.occupied_threshold must be in (0, 1); ";
  const std::string s = why.str();
  if (s.empty()) return Status::success();
  return Status::error(s.substr(0, s.size() - 2));
}

void fuseReport(VoxelBelief& b, uint8_t cls, float p, const Eigen::Vector3f& flow_world, float w,
                const FusionParams& params) {
  fuseReportLogit(b, cls, p, logit(p), flow_world, w, params);
}

void fuseReportLogit(VoxelBelief& b, uint8_t cls, float p, float logit_p, const Eigen::Vector3f& flow_world,
                     float w, const FusionParams& params) {
  const float lambda = float(params.forgetting);
  b.log_odds = fuseLogOddsIncrement(b.log_odds, w * logit_p, params);

  // Class: a weighted majority vote with forgetting. The support of the leading class decays by
  // lambda; a report for it adds w*p, a report for another class subtracts it and takes over
  // when support goes negative. The newest report with the larger weight wins, as for L.
  const float vote = w * p;
  b.class_weight *= lambda;
  if (b.cls == cls || b.cls == 0) {
    b.cls = cls;
    b.class_weight += vote;
  } else {
    b.class_weight -= vote;
    if (b.class_weight < 0.0f) {
      b.cls = cls;
      b.class_weight = -b.class_weight;
    }
  }

  // Flow: exponentially weighted mean with the same weights.
  const float old_w = lambda * b.flow_weight;
  const float new_w = old_w + vote;
  if (new_w > 0.0f) b.flow = (b.flow * old_w + flow_world * vote) / new_w;
  b.flow_weight = new_w;
}

void fuseFree(VoxelBelief& b, float p_free, float w, const FusionParams& params) {
  fuseFreeIncrement(b, w * logit(p_free), params);
}

}  // namespace occ4d
