#pragma once
// The sequence directory format (docs/SIMULATOR.md), one directory per sequence:
//   manifest.json        grid, dt, h, f, poses, actions, command, file names; per frame t, stamp
//                        (s from the present, increasing) and optionally timestamp_us (recorded)
//   frame_XX.npz         XX = 00..h+f (t = XX - h), Cam4DOcc layout, all in the present ego frame:
//                          semantics    (N,4) int32 [x, y, z, label]  fine-grained, 17 classes
//                          segmentation (M,4) int32 [x, y, z, label]  inflated movable (box-filled)
//                          instance     (M,4) int32 [x, y, z, id]     same voxels
//                          flow         (M,6) float32 [x, y, z, fx, fy, fz]  backward centripetal, m
//                          movable_probability (M,) float32           optional (predictions)
//   observed_XX.npz      t <= 0: what perception reports
//                          semantics (N,4) int32, probability (N,) float32,
//                          flow (K,6) float32 for the observed movable voxels,
//                          observed_mask (ceil(cells/8),) uint8, optional: cells the sensor saw,
//                            bit-packed by linear index, LSB first (OccupancyGrid::observed_mask);
//                            absent = the whole grid is covered (simulated sets)
// A prediction directory has the same layout; it needs frames t = 0..f, no instance arrays, and
// may give "planned_trajectory" in its manifest.

#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::sim {

Status writeSequence(const SequenceData& seq, const std::string& dir);

struct ReadOptions {
  bool load_observed = true;
  bool require_instances = true;  ///< ground truth must carry instance ids; predictions need not
};
StatusOr<SequenceData> readSequence(const std::string& dir, const ReadOptions& options = {});

/// Sub-directories of `root` holding a manifest.json, sorted by name; why not when `root` is not a
/// directory or holds none.
StatusOr<std::vector<std::string>> listSequences(const std::string& root);

}  // namespace occ4d::sim
