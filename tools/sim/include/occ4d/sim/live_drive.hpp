#pragma once
// A continuous drive for live publishing: one scene simulated over [0, duration], from which the
// frame at any step is rasterised in the ego frame of that step (as perception and a world model
// would produce it), not in one present frame like a file sequence.
//  - observed(k): what perception reports at t = k dt (observation model applied), ego frame at t;
//  - oracle(k, f): the ground truth of t .. t + f dt as a ForecastFrame issued at t.
// Same (seed, index), same frames.

#include <memory>
#include <string>

#include "occ4d/model/frame.hpp"
#include "occ4d/sim/scene.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::sim {

class LiveDrive {
 public:
  /// `duration` (s) of driving after the warm-up. Static objects and agents are spread over the
  /// whole stretch the ego can cover in that time.
  LiveDrive(const SequenceParams& params, uint64_t seed, uint64_t index, double duration);

  int steps() const { return steps_; }  ///< frames k = 0 .. steps() - 1
  double dt() const { return params_.dt; }
  const Scene& scene() const { return scene_; }

  ObservedFrame observed(int k) const;
  /// Steps j = 0..future; steps past the end of the drive are left out.
  ForecastFrame oracle(int k, int future, const std::string& source_id, uint64_t sequence_number) const;

 private:
  SequenceParams params_;
  uint64_t seed_, index_;
  Scene scene_;
  int steps_ = 0;
};

}  // namespace occ4d::sim
