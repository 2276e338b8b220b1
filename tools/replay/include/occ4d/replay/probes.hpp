#pragma once
// Points whose answers a replayed set knows, picked from the data (never hard-coded), for the
// demo and the tests: after a replay the newest frame is the last sequence's newest observation
// (its present, or its last future frame in a set imported with --observe-all), so the cars are
// picked there and asked at t = 0 relative to the newest stamp (the moving car also 1 s later).
//  - parked car: a car instance of the last sequence that moves less than 0.5 m over the
//    history before that frame; its voxel that the newest and the previous observation both
//    report as car;
//  - moving car: the fastest car instance (over 2 m/s) that the newest observation reports,
//    with where the voxel's instance is 1 s later in the ground truth (when the set has it);
//  - unobserved: the cell nearest the ego, 0.5 m above the road or higher, that no observation
//    of the set observed (its mask) or reported, nor any of its 26 neighbours (so resampling
//    onto the map's voxels cannot reach an observed cell). Needs a set with masks.

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/sim/sequence.hpp"

namespace occ4d::replay {

struct Probe {
  Eigen::Vector3d world = Eigen::Vector3d::Zero();
  uint32_t instance = 0;
  double speed_mps = 0.0;
  std::optional<Eigen::Vector3d> world_in_1s;  ///< moving car: the same voxel of its instance 1 s later
  std::string why;
};

struct Probes {
  std::string sequence;  ///< the last sequence, whose present the probes refer to
  std::optional<Probe> parked_car, moving_car, unobserved;
  std::vector<std::string> missing;  ///< why a probe could not be picked
  bool complete() const { return parked_car && moving_car && unobserved; }
};

/// `set` in replay order; the probes refer to the last sequence's present.
Probes pickProbes(const std::vector<sim::SequenceData>& set);
nlohmann::json probesJson(const Probes& p);

}  // namespace occ4d::replay
